"""The resume bundle (``<results>/resume_bundle/<engine>/<scenario>/<level>/``, `harness.layout.RESUME_DIR`):
runs still going when a work session stopped, as copies to continue from — records, not
measurements; `in_progress` lists them for the report.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from harness.dem.starts import start_kind

from .files import RESULTS_DIR, RESUME_DIR
from .runs import _avg_cap


def bundled_runs(results_root: str | Path = RESULTS_DIR) -> list[tuple[str, str, str, Path, dict[str, Any]]]:
    """(engine, scenario, level, run directory, saved state) of every run in the resume bundle."""
    out = []
    for st_path in sorted((Path(results_root) / RESUME_DIR).glob("*/*/*/state.json")):
        try:
            st = json.loads(st_path.read_text())
        except (OSError, ValueError):
            continue
        eng, sid, fid = st_path.parent.relative_to(Path(results_root) / RESUME_DIR).parts
        out.append((eng, sid, fid, st_path.parent, st))
    return out


def in_progress(results_root: str | Path = RESULTS_DIR) -> list[dict[str, Any]]:
    """Runs kept in the resume bundle (not finished yet), one row each, from their saved state:
    phase, time, time since tilt and averaged so far, the averaging window's snapshots and how
    many of them are kept as partial averages, cost so far, the core's worst relative s.e., and
    the level's averaging cap and tolerance (``avg_t_max``, ``avg_tol``: averaging stops at the
    first of the two)."""
    from harness.dem import chunks

    rows = []
    for eng, sid, fid, run, st in bundled_runs(results_root):
        t = float(st.get("t") or 0.0)
        avg = st.get("phase") == "average" and st.get("t_avg0") is not None
        i0 = chunks.window_start(st, run)
        rows.append({"level": fid, "engine": eng, "scenario": sid, "phase": st.get("phase"), "t": t,
                     "t_flow": t - st["t_tilt"] if st.get("t_tilt") is not None else None,
                     "t_averaged": t - st["t_avg0"] if avg else None,
                     "window_snapshots": st.get("snapshot_index", 0) - i0 if avg else None,
                     "kept_as_chunks": sum(c.n for c in chunks.contiguous(run, i0, st.get("snapshot_index", 0)))
                     if avg else None,
                     "t_steady": st.get("t_steady"), "start": _start_label(st.get("start_from") or {}, eng),
                     "start_kind": start_kind(st.get("start_from"), sid, fid, eng),
                     "averaging_restarts": len(st.get("avg_restarts", [])), "steps": st.get("steps"),
                     "wall_s": st.get("wall_s"), "max_core_relse": (st.get("core") or {}).get("max_core_relse"),
                     "avg_t_max": _avg_cap(fid), "avg_tol": _avg_cap(fid, "avg_tol")})
    return rows


def _start_label(src: dict, engine: str) -> str:
    """How an entry's run started, in words: rest, another run's end state, or a continuum solution."""
    if not src:
        return "rest"
    if src.get("continuum"):
        laws = "" if src.get("laws", "printed") == "printed" else f", {src['laws']} laws"
        return f"continuum {src['continuum']} ({src.get('top')} top{laws}, h = {float(src.get('h') or 0):.1f})"
    return f"{src.get('engine', engine)} {src.get('scenario')}/{src.get('fidelity')} at t = {float(src.get('t', 0)):.0f}"
