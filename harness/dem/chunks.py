"""Partial averages ("chunks"): a run's averaging window kept as reduced time averages, so a window
can span work sessions whose snapshots do not survive.

Units d = ρ_p = g = 1. A paper-level YADE run averages ~500 (d/g)^½ (≈ 7 h of one core) and work
is stopped every three hours; a resume bundle keeps checkpoints, never snapshot series (0.46 MB
each). Before a stop, the snapshots the saved state has written are reduced to one chunk
``<run>/avg_chunks/chunk_<i0>_<i1>/`` (snapshot indices ``i0 <= i < i1``): ``slab.json`` (the
stopping rule's slab statistics, `harness.dem.profiles.slab_stats`), the coarse-grained
profiles written by `validation.dataset.reduce_to_chunk`, and ``chunk.json`` last (its presence marks the
chunk complete; a chunk is written in a staging folder and moved into place in one rename).

The averaging window is ``[avg_i0, snapshot_index)`` of the run's state. `sources` says what
stands for it: every snapshot file when all are there (the exact estimate, chunks unused), else
the chunks from ``avg_i0`` on, contiguous, plus the snapshot files after the last chunk; None
when that does not cover the window (then the lifecycle restarts the window). Chunks are
combined as independent partial means (`harness.dem.profiles.combine`,
`harness.cg.combine.combine_frames`): a chunk spans tens of correlation times, so the
correlation across a chunk boundary is negligible.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

CHUNK_DIR = "avg_chunks"
META = "chunk.json"
SLAB = "slab.json"
#: Per-snapshot slab profiles of a chunk (`harness.dem.profiles.slab_series`; chunks written since
#: it was added), so that a window's errors can be estimated again after its snapshots are gone.
SERIES = "slab_series.npz"


@dataclass(frozen=True)
class Chunk:
    path: Path
    i0: int
    i1: int

    @property
    def n(self) -> int:
        return self.i1 - self.i0

    def meta(self) -> dict:
        return json.loads((self.path / META).read_text())

    def slab(self) -> dict:
        return json.loads((self.path / SLAB).read_text())

    def series(self) -> dict | None:
        """The chunk's slab series (`SERIES`), or None for a chunk written before it was kept."""
        import numpy as np

        p = self.path / SERIES
        if not p.exists():
            return None
        with np.load(p) as f:
            return {k: f[k] for k in f.files}


def snapshot_index(path: Path) -> int | None:
    """Index of ``snap_NNNNNN.npz`` (None for another name)."""
    name = Path(path).name
    if not (name.startswith("snap_") and name.endswith(".npz")):
        return None
    try:
        return int(name[5:-4])
    except ValueError:
        return None


def snapshot_files(run_dir: Path, i0: int = 0, i1: int | None = None) -> dict[int, Path]:
    """Snapshot files of the run with ``i0 <= index < i1``, by index."""
    d = Path(run_dir) / "snapshots"
    out = {}
    for p in sorted(d.glob("snap_*.npz")) if d.exists() else []:
        i = snapshot_index(p)
        if i is not None and i >= i0 and (i1 is None or i < i1):
            out[i] = p
    return out


def window_start(st: dict, run_dir: Path) -> int:
    """First snapshot index of the averaging window: the state's ``avg_i0``; for a state written
    before it was recorded, 0, or, after an averaging restart, the first snapshot on disk (the
    restart deleted the earlier ones; the chunks' first index if there are no files; 0, so that
    nothing covers the window, if there is neither)."""
    if st.get("avg_i0") is not None:
        return int(st["avg_i0"])
    if not st.get("avg_restarts"):
        return 0
    first = [*snapshot_files(run_dir)][:1] or [c.i0 for c in list_chunks(run_dir)][:1]
    return int(first[0]) if first else 0


def list_chunks(run_dir: Path) -> list[Chunk]:
    """Complete chunks (``chunk.json`` present), by first index."""
    d = Path(run_dir) / CHUNK_DIR
    out = []
    for p in sorted(d.glob("chunk_*_*")) if d.exists() else []:
        parts = p.name.split("_")
        if len(parts) == 3 and (p / META).is_file():
            try:
                out.append(Chunk(p, int(parts[1]), int(parts[2])))
            except ValueError:
                continue
    return sorted(out, key=lambda c: c.i0)


def contiguous(run_dir: Path, i0: int, i1: int) -> list[Chunk]:
    """The chunks that tile ``[i0, i1)`` from ``i0`` on without a gap (the first one at i0, each
    next one where the last ended)."""
    used, at = [], i0
    for c in list_chunks(run_dir):
        if c.i0 == at and c.i1 <= i1:
            used.append(c)
            at = c.i1
    return used


def sources(run_dir: Path, i0: int, i1: int) -> tuple[list[Chunk], list[Path]] | None:
    """(chunks, snapshot files) standing for the window ``[i0, i1)`` (module docstring), or None."""
    files = snapshot_files(run_dir, i0, i1)
    if len(files) == i1 - i0:
        return [], [files[i] for i in range(i0, i1)]
    used = contiguous(run_dir, i0, i1)
    at = used[-1].i1 if used else i0
    rest = [files.get(i) for i in range(at, i1)]
    if any(p is None for p in rest):
        return None
    return used, rest


def window(run_dir: Path, st: dict) -> tuple[list[Chunk], list[Path]]:
    """(chunks, snapshot files) of the run's averaging window ``[window_start, snapshot_index)``
    (`sources`); every snapshot file from the window's start on when that does not cover it (a
    run not averaging, or an older run without a state)."""
    i0, i1 = window_start(st, run_dir), st.get("snapshot_index")
    src = sources(run_dir, i0, i1) if i1 is not None and i1 > i0 else None
    return src if src is not None else ([], list(snapshot_files(run_dir, i0).values()))


def covered(run_dir: Path, i0: int, i1: int) -> int:
    """How many of the window's snapshots the files or contiguous chunks account for."""
    src = sources(run_dir, i0, i1)
    if src is not None:
        return i1 - i0
    files = snapshot_files(run_dir, i0, i1)
    return len(files)


def drop(run_dir: Path, keep: Callable[[Chunk], bool]) -> list[str]:
    """Delete the chunks ``keep`` rejects (stale: beyond a rolled-back state, before a restarted
    window); returns their names."""
    gone = []
    for c in list_chunks(run_dir):
        if not keep(c):
            shutil.rmtree(c.path, ignore_errors=True)
            gone.append(c.path.name)
    return gone


def write_chunk(run_dir: Path, i0: int, i1: int, meta: dict, write_files: Callable[[Path], None]) -> Chunk:
    """Write chunk ``[i0, i1)``: ``write_files(staging_dir)`` writes its files, then ``chunk.json``
    (``meta`` plus i0, i1) is written last and the folder is moved into place in one rename."""
    if not (0 <= i0 < i1):
        raise ValueError(f"chunk range must satisfy 0 <= i0 < i1; got [{i0}, {i1})")
    base = Path(run_dir) / CHUNK_DIR
    base.mkdir(parents=True, exist_ok=True)
    final = base / f"chunk_{i0:06d}_{i1:06d}"
    stage = Path(tempfile.mkdtemp(dir=base, prefix=".staging."))
    try:
        write_files(stage)
        (stage / META).write_text(json.dumps(dict(meta, i0=i0, i1=i1), indent=1, default=str) + "\n")
        os.chmod(stage, 0o755)
        if final.exists():
            shutil.rmtree(final)
        stage.rename(final)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return Chunk(final, i0, i1)
