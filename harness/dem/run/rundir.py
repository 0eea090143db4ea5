"""The run directory on disk: its layout, the state a run resumes from, and keeping the files in
step with that state.

Units d = ρ_p = g = 1 (times in (d/g)^½). Directory ``<root>/<engine>/<scenario_id>/<fidelity>/``
(`result_dir`): ``state.json`` (`harness.dem.run.state.RunState`), ``checkpoints/``,
``segments/`` (each segment's energy CSV and status), ``snapshots/snap_*.npz``, ``energy.csv``
(t, KE, h, u_mean, steps of every segment), ``run.log``, the engine's script, ``scene.json``,
``provenance.json`` and ``status.json`` (`harness.dem.run.provenance`), and an operator's
``finish_request.json`` (`harness.dem.run.window.request_finish`).

A state names its checkpoint and the checkpoint's sha256, and keeps the two states before its
last segment as fall-backs (`commit_segment`). `load` resumes from the latest checkpoint that
matches its hash (a corrupted one is discarded, the run falls back to the previous one) or
starts cleanly from scratch; `rollback` then deletes what was written after the chosen state.

Functions taking a state ``st`` read it as a mapping: a `RunState`, or the dict of a state.json
as `harness.dem.chunks` and the tests use it.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numpy as np

from continuum.fileio import atomic_write_json, atomic_write_text

from .. import chunks
from .state import STATE_VERSION, RunState

STATE_FILE = "state.json"
#: The run's effective scene (`Scenario.to_dict`), written when it starts: what a partial
#: average of a run still going (`harness.dem.chunks`) is coarse-grained with.
SCENE_FILE = "scene.json"
#: An operator's request to end the averaging (`harness.dem.run.window.request_finish`): honoured at
#: the next segment boundary once the flow passed its steady test and averaged the level's minimum.
FINISH_FILE = "finish_request.json"
CHECKPOINTS = "checkpoints"
SEGMENTS = "segments"
SNAPSHOTS = "snapshots"
LOG_FILE = "run.log"


def result_dir(scenario_id: str, fidelity: str, root: str | os.PathLike, engine: str) -> Path:
    """``<root>/<engine>/<scenario_id>/<fidelity>/``."""
    return Path(root) / engine / scenario_id / fidelity


def sha256(path: Path) -> str:
    """Hex sha256 of a file, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_json(path: Path, obj: dict) -> None:
    atomic_write_json(path, obj)


def save(run_dir: Path, st: RunState) -> None:
    """Write the state (atomically: a killed run never leaves half a state)."""
    st.write(Path(run_dir) / STATE_FILE)


def clean(run_dir: Path) -> None:
    """Delete every output of an earlier run in ``run_dir`` (a run starting from scratch)."""
    d = Path(run_dir)
    for sub in (CHECKPOINTS, SEGMENTS, SNAPSHOTS):
        shutil.rmtree(d / sub, ignore_errors=True)
    for f in (STATE_FILE, "energy.csv", "status.json", "provenance.json", FINISH_FILE):
        (d / f).unlink(missing_ok=True)


def load(run_dir: Path, fingerprint: str, resume: bool, notes: list[str]) -> tuple[RunState, bool]:
    """The state the run continues from, and whether it is a saved one (then its newer outputs are
    to be rolled back, `rollback`); a fresh state, with the directory cleaned, when there is none to
    resume (``resume`` False, no or an unreadable state.json, another fingerprint or version, no
    checkpoint) or none of its checkpoints matches its sha256. What happened is appended to ``notes``
    (the run's message)."""
    d = Path(run_dir)
    path = d / STATE_FILE
    if not resume or not path.exists():
        clean(d)
        return RunState.fresh(fingerprint), False
    try:
        st = RunState.read(path)
    except (ValueError, OSError):
        notes.append("state.json unreadable: restarted from scratch")
        clean(d)
        return RunState.fresh(fingerprint), False
    if st.fingerprint != fingerprint or st.version != STATE_VERSION:
        notes.append("scenario, contact or fidelity parameters changed: restarted from scratch")
        clean(d)
        return RunState.fresh(fingerprint), False
    if st.checkpoint is None and st.import_state:
        # a cross-engine start killed in its first segment: the exported state is the start
        p = d / st.import_state
        if p.exists() and sha256(p) == st.import_sha256:
            st.resumes += 1
            return st, True
        notes.append(f"{st.import_state} missing or failed its sha256 check: restarted from scratch")
    if st.checkpoint is None:
        clean(d)
        return RunState.fresh(fingerprint), False
    # Verify the checkpoint; fall back through the history on corruption.
    for cand in [st] + list(reversed(st.history)):
        p = d / cand["checkpoint"]
        if p.exists() and sha256(p) == cand["checkpoint_sha256"]:
            break
        notes.append(f"checkpoint {cand['checkpoint']} missing or failed its sha256 check")
    else:
        notes.append("no valid checkpoint left: restarted cleanly from scratch")
        rec = st.recovered + [st.checkpoint]
        clean(d)
        fresh = RunState.fresh(fingerprint)
        fresh.recovered = rec
        return fresh, False
    if cand is not st:
        notes.append(f"fell back to {cand['checkpoint']}")
        back = st.copy()
        back.update(cand)
        back.history = [h for h in st.history if h["segment"] < cand["segment"]]
        back.recovered = st.recovered + [st.checkpoint]
        for k in ("final_status", "final_message", "t_ordered"):
            back.pop(k, None)
        st = back
    if st.phase != "done":
        st.resumes += 1
    return st, True


def rollback(run_dir: Path, st) -> None:
    """Delete outputs newer than the state: segments it does not list, snapshots from its
    ``snapshot_index`` on, chunks reaching past it, checkpoints it does not name."""
    d = Path(run_dir)
    segdir, snapdir, ckdir = d / SEGMENTS, d / SNAPSHOTS, d / CHECKPOINTS
    keep = {s["name"] for s in st["segments"]}
    if segdir.exists():
        for f in segdir.iterdir():
            if f.name.split(".")[0] not in keep:
                shutil.rmtree(f) if f.is_dir() else f.unlink()
    if snapdir.exists():
        for f in snapdir.glob("snap_*.npz*"):
            try:
                idx = int(f.name[5:11])
            except ValueError:
                idx = 10**9
            if idx >= st["snapshot_index"] or not f.name.endswith(".npz"):
                f.unlink()
    chunks.drop(d, lambda c: c.i1 <= st["snapshot_index"])
    if ckdir.exists():
        used = {st.get("checkpoint"), st.get("import_state")} | {h.get("checkpoint") for h in st.get("history", [])}
        for f in ckdir.iterdir():
            if f"{CHECKPOINTS}/{f.name}" not in used:
                f.unlink()


def commit_segment(run_dir: Path, st: RunState, name: str, save_path: Path, s: dict, threads) -> None:
    """Record the finished segment ``name`` (engine status ``s``, checkpoint written to ``save_path``):
    the state before it becomes a fall-back (the last two are kept), the segment is listed with the
    threads or ranks it ran with, and its checkpoint, clock and cost become the state's."""
    prev = {k: st[k] for k in ("segment", "checkpoint", "checkpoint_sha256", "t", "iter", "phase",
                               "snapshot_index", "t_tilt", "t_steady", "t_avg0", "verdict")}
    prev["avg_i0"] = chunks.window_start(st, Path(run_dir))
    prev["order"] = list(st.order or [])  # a fall-back must not keep later checks
    prev["segments"] = list(st.segments)
    st.history = (st.history + [prev])[-2:] if st.checkpoint else st.history
    st.segment += 1
    st.segments.append({"name": name, "phase": st.phase, "t_end": s["t"], "steps": s["steps"],
                        "wall_s": s["wall_s"], "steps_per_s": s["steps_per_s"], "threads": threads})
    st.checkpoint = f"{CHECKPOINTS}/{Path(save_path).name}"
    st.checkpoint_sha256 = sha256(Path(save_path))
    st.update(t=s["t"], iter=s["iter"], steps=st.steps + s["steps"], wall_s=st.wall_s + s["wall_s"],
              snapshot_index=s.get("snapshot_index", st.snapshot_index), reset_contacts=False,
              engine_version=s.get("engine_version") or s.get("yade_version", ""))


def write_energy(run_dir: Path, st) -> None:
    """``energy.csv``: the energy rows of the state's segments, in order."""
    d = Path(run_dir)
    rows = ["t,KE,h,u_mean,steps"]
    for s in st["segments"]:
        p = d / SEGMENTS / f"{s['name']}.energy.csv"
        if p.exists():
            rows += p.read_text().strip().splitlines()[1:]
    atomic_write_text(d / "energy.csv", "\n".join(rows) + "\n")


def energy(run_dir: Path, st) -> dict[str, np.ndarray]:
    """The series t, KE, h, u_mean of the state's segments (empty arrays if none were logged)."""
    d = Path(run_dir)
    arrs = {k: [] for k in ("t", "KE", "h", "u_mean")}
    for s in st["segments"]:
        p = d / SEGMENTS / f"{s['name']}.energy.csv"
        if p.exists() and p.stat().st_size > 0:
            a = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
            if a.size:
                for j, k in enumerate(arrs):
                    arrs[k].append(a[:, j])
    return {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in arrs.items()}
