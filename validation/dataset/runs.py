"""Reducing a DEM run folder (`harness run`'s ``<root>/<engine>/<scenario>/<fidelity>/``) to what an
entry keeps: the coarse-grained profiles of its averaging window (of its snapshots, or of its
partial averages and the snapshots after them), the partial averages themselves
(`reduce_to_chunk`, `harness.dem.chunks`), its layering history and slab series.

Units d = ρ_p = g = 1.
"""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd


from .. import compare
from .files import WIDTHS, _combine_widths, read_profiles, write_profiles
from .identity import cg_code, combined_cg_code


def snapshots(run_dir: str | Path) -> list[Path]:
    return sorted((Path(run_dir) / "snapshots").glob("*.npz"))


def layering_history(run_dir: str | Path, engine: str) -> pd.DataFrame:
    """ψ_z (`harness.dem.order`) of every kept checkpoint and every snapshot of a run, by time.

    Checkpoints are read back by the engine when it can (LAMMPS: ``checkpoint_heights``), so a
    run checked only from some time on (or never, before the check existed) still shows when it
    crystallized. Columns: source (checkpoint | snapshot), t, psi, spacing, n_core, ordered."""
    import tempfile as _tmp

    from harness.dem import order
    from harness.snapshot import load_snapshot

    run_dir = Path(run_dir)
    rows = []
    eng = None
    try:
        n_base = int((json.loads((run_dir / "provenance.json").read_text()).get("effective_scenario") or {})
                     .get("n_base", 1))
    except (OSError, ValueError):
        n_base = 1
    top = order.base_top(n_base)
    if engine == "lammps":
        from harness.dem.lammps import LammpsEngine

        eng = LammpsEngine()
    if eng is not None and eng.available():
        with _tmp.TemporaryDirectory() as w:
            for ck in sorted((run_dir / "checkpoints").glob("ckpt_*")):
                try:
                    t, z = eng.checkpoint_heights(ck, Path(w))
                except (ValueError, OSError, subprocess.SubprocessError):
                    continue  # an unreadable checkpoint is one missing point of the history
                rows.append(dict(source="checkpoint", t=t, **_lay_row(order.layering(z, top))))
    parts, snaps = window(run_dir)
    for c in parts:  # snapshots kept as partial averages carry their layering
        rows += [dict(source="snapshot", **r) for r in c.meta().get("layering", [])]
    for sp in snaps:
        try:
            s = load_snapshot(sp)
        except ValueError:
            continue
        rows.append(dict(source="snapshot", t=float(s.time), **_lay_row(order.layering(s.pos[~s.fixed, 2], top))))
    cols = ["source", "t", "psi", "spacing", "n_core", "ordered"]
    return pd.DataFrame(rows, columns=cols).sort_values("t", kind="stable").reset_index(drop=True)


def _lay_row(lay) -> dict:
    d = lay.to_dict()
    return {k: d[k] for k in ("psi", "spacing", "n_core", "ordered")}


def coarse_grain_run(run_dir: str | Path, sidewalls: bool, lz: float, stride: int = 1) -> dict[str, pd.DataFrame]:
    """CG profiles of a run's averaging window at the widths of `WIDTHS` (paper Sec. 2.2), as
    DataFrames: of its snapshots, or, where they were not kept, of its partial averages
    (`harness.dem.chunks`, written by `reduce_to_chunk`) and the snapshots after them, combined
    (`harness.cg.combine.combine_frames`). Each frame's ``attrs`` carry the CG summary (base
    scalars included). ``stride``: every stride-th snapshot of the window (sidewall runs: a yz CG
    of 10⁴ spheres costs ~25 s a snapshot)."""
    parts, snaps = window(run_dir)
    snaps = snaps[::max(1, int(stride))]
    if not parts and not snaps:
        raise RuntimeError(f"no snapshots in {run_dir}")
    axis = "yz" if sidewalls else "z"
    frames = _chunk_frames(parts)
    if snaps:
        frames.append(_coarse_grain(snaps, axis, lz, parts[0].meta()["grids"] if parts else None)[0])
    return _combine_widths(frames)


#: Widths computed for a spanwise-averaged (yz, sidewall) run: the ladder's w = 0.5 and 0.25 d
#: serve the sharp base values handed to EKT, which only the no-sidewall scenes have.
YZ_WIDTHS = ("w1", "w1_raw", "w01")


def _chunk_frames(parts) -> list[dict[str, pd.DataFrame]]:
    """The profiles of partial averages (`harness.dem.chunks`) on the exact grids of the window's
    first one (a CSV keeps 8 digits of a grid)."""
    frames = [read_profiles(c.path) for c in parts]
    for f in frames:
        for k, (lo, hi, n) in parts[0].meta()["grids"].items():
            f[k]["z"] = np.linspace(lo, hi, int(n))
    return frames


def _coarse_grain(snaps: list[Path], axis: str, lz: float, grids: dict | None = None):
    """(frames, grids) of snapshot files at the `WIDTHS`. Without ``grids``: w = 1 d on 400
    points over the CG's default grid (it covers every kernel's support, so the energy flux
    vanishes at its ends, as the energy budget needs); w = 0.1 d resolves the layering, so its
    grid spacing is w/2 and it covers only the flow (z from 0 to 3 d above the w = 1 free
    surface). ``grids`` ({name: [lo, hi, points]}) fixes them (a later part of one window)."""
    from harness import coarse_grain as cg

    def at(name: str, lo_hi_n) -> pd.DataFrame:
        w, correct, _ = WIDTHS[name]
        z_range, points = (None, 400) if lo_hi_n is None else ((lo_hi_n[0], lo_hi_n[1]), int(lo_hi_n[2]))
        return cg.coarse_grain_series(snaps, axis=axis, w=w, points=points, correct_scale=correct, z_range=z_range)

    g = grids or {}
    w1 = at("w1", g.get("w1"))
    if "w01" not in g:
        h = compare.free_surface(w1["z"].to_numpy(), w1["nu"].to_numpy())
        top = min(lz, (h if math.isfinite(h) else lz) + 3.0)
        g = dict(g, w01=[0.0, top, int(top / 0.05) + 1])
    frames = {"w1": w1, "w1_raw": at("w1_raw", g.get("w1_raw")), "w01": at("w01", g["w01"])}
    if axis != "yz":
        frames.update(w05=at("w05", g.get("w05", g["w01"])), w025=at("w025", g.get("w025", g["w01"])))
    used = {k: [float(f.attrs["zmin"]), float(f.attrs["zmax"]), len(f)] for k, f in frames.items()}
    return frames, used


def _state(run_dir: Path) -> dict:
    try:
        return json.loads((Path(run_dir) / "state.json").read_text())
    except (OSError, ValueError):
        return {}


def window(run_dir: str | Path) -> tuple[list, list[Path]]:
    """(chunks, snapshot files) of the run's averaging window (`harness.dem.chunks.window` of its
    state; every snapshot file for a run without one)."""
    from harness.dem import chunks

    return chunks.window(Path(run_dir), _state(Path(run_dir)))


def _scene_of(run_dir: Path) -> dict:
    """sidewalls, lz, n_base of a run's effective scene: its ``scene.json`` (written when the run
    starts), the ``effective_scenario`` of an earlier provenance.json, or the scene of the LAMMPS
    input sidecar (runs started before scene.json was written)."""
    from harness.dem.lammps.engine import SCENE_SIDECAR
    from harness.dem.run import SCENE_FILE

    for name, key in ((SCENE_FILE, None), ("provenance.json", "effective_scenario"), (SCENE_SIDECAR, "scenario")):
        try:
            d = json.loads((run_dir / name).read_text())
        except (OSError, ValueError):
            continue
        d = d.get(key) if key else d
        if d:
            return {"sidewalls": bool(d.get("sidewalls", False)), "lz": float(d.get("lz", 60.0)),
                    "n_base": int(d.get("n_base", 1))}
    raise ValueError(f"{run_dir}: neither {SCENE_FILE} nor provenance.json names the effective scene")


#: Fewest snapshots a partial average is made of (the blocking estimator needs 4 blocks).
MIN_CHUNK_SNAPSHOTS = 4


def reduce_to_chunk(run_dir: str | Path, upto: int | None = None, log: Callable[[str], None] = print):
    """Reduce the averaging window's snapshots not yet in a chunk, up to index ``upto`` (default:
    the state's ``snapshot_index``), to one partial average (`harness.dem.chunks`): the CG
    profiles at the `WIDTHS` (grids fixed by the window's first chunk), the stopping rule's slab
    statistics and the snapshots' layering. Returns the chunk, or None (not averaging, or fewer
    than `MIN_CHUNK_SNAPSHOTS` new snapshots). Raises ValueError when a snapshot of the range is
    missing."""
    import time

    from harness.dem import chunks, order
    from harness.dem import profiles as slab
    from harness.snapshot import load_snapshot

    run_dir = Path(run_dir)
    st = _state(run_dir)
    if st.get("phase") != "average":
        log(f"{run_dir}: not averaging (phase {st.get('phase')!r}): nothing to reduce")
        return None
    i0 = chunks.window_start(st, run_dir)
    i1 = int(st["snapshot_index"] if upto is None else upto)
    parts = chunks.contiguous(run_dir, i0, i1)
    at = parts[-1].i1 if parts else i0
    files = chunks.snapshot_files(run_dir, at, i1)
    if len(files) < i1 - at:
        missing = sorted(set(range(at, i1)) - set(files))
        raise ValueError(f"{run_dir}: snapshots {missing[:5]}{'...' if len(missing) > 5 else ''} of the window "
                         f"[{at}, {i1}) are missing: cannot reduce them")
    if i1 - at < MIN_CHUNK_SNAPSHOTS:
        log(f"{run_dir}: {i1 - at} new snapshot(s) since the last chunk (fewer than {MIN_CHUNK_SNAPSHOTS}): "
            "no chunk written")
        return None
    paths = [files[i] for i in range(at, i1)]
    sc = _scene_of(run_dir)
    frames, grids = _coarse_grain(paths, "yz" if sc["sidewalls"] else "z", sc["lz"],
                                  parts[0].meta()["grids"] if parts else None)
    top = order.base_top(sc["n_base"])
    lay = []
    for p in paths:
        s = load_snapshot(p)
        lay.append(dict(t=float(s.time), **_lay_row(order.layering(s.pos[~s.fixed, 2], top))))
    meta = {"n_snapshots": len(paths), "t_first": frames["w1"].attrs["t_first"],
            "t_last": frames["w1"].attrs["t_last"], "grids": grids, "cg_code": cg_code(), "layering": lay,
            "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}

    def files_of(stage: Path) -> None:
        write_profiles(stage, frames)
        (stage / chunks.SLAB).write_text(json.dumps(slab.slab_stats(paths)) + "\n")
        np.savez_compressed(stage / chunks.SERIES, **slab.slab_series(paths))

    c = chunks.write_chunk(run_dir, at, i1, meta, files_of)
    log(f"{run_dir}: snapshots [{at}, {i1}) (t {meta['t_first']:.1f}-{meta['t_last']:.1f}) kept as {c.path.name}")
    return c


def window_series(run_dir: str | Path) -> dict[str, np.ndarray] | None:
    """The slab series (`harness.dem.profiles.slab_series`) of a run's whole averaging window: of its
    partial averages (each keeps its own) and the snapshots after them; None when a partial
    average written before series were kept leaves a gap (a partial series would pass for the window)."""
    from harness.dem import profiles as slab

    parts, snaps = window(run_dir)
    got = [c.series() for c in parts]
    if any(g is None for g in got) or not (got or snaps):
        return None
    if snaps:
        got.append(slab.slab_series(snaps))
    return slab.join_series(got)


def partial_profiles(run_dir: str | Path, state: dict[str, Any]) -> dict[str, pd.DataFrame] | None:
    """CG profiles (`WIDTHS`) of a run still averaging, combined from the partial averages of its
    window kept so far (`harness.dem.chunks`; a bundled run keeps no snapshots, and no snapshot is
    coarse-grained here), or None when it is not averaging or keeps no partial average from the
    window's start. ``attrs``: ``n_snapshots``, ``t_first``, ``t_last`` of what they hold and
    ``cg_code`` (`combined_cg_code`)."""
    from harness.dem import chunks

    run_dir = Path(run_dir)
    if state.get("phase") != "average":
        return None
    parts = chunks.contiguous(run_dir, chunks.window_start(state, run_dir), state.get("snapshot_index", 0))
    if not parts:
        return None
    frames = _chunk_frames(parts)
    out = _combine_widths(frames)
    for f in out.values():
        f.attrs["cg_code"] = combined_cg_code(parts, False)
    return out


def _avg_cap(level: str, field: str = "avg_t_max") -> float | None:
    """The averaging cap (or tolerance) of a fidelity level, None for an unknown level."""
    from harness.dem import fidelity

    try:
        return float(getattr(fidelity.get(level), field))
    except (KeyError, ValueError):
        return None
