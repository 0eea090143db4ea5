"""The averaging-window policy: where a run's averaging window ``[t_avg0, t]`` (snapshots
``[avg_i0, snapshot_index)``) starts again, how long it may run, whether it is stationary as a
whole, and when an operator's request ends it.

Units d = ρ_p = g = 1 (times in (d/g)^½). The window starts again

- on resume, when its snapshots are neither on disk nor kept as chunks (`restart_if_snapshots_lost`:
  a resume bundle keeps checkpoints and chunks, never snapshots), so the averages and the time
  averaged describe the same snapshots;
- once, when the whole window drifts (`restart_if_drifting`): a flow that passed its steady test
  while still relaxing slowly drifts through its average.

It runs to the level's ``avg_t_max`` after a steady verdict, to ``avg_t_min`` otherwise (`cap`).
An operator may ask to end it early (`request_finish`, ``harness dem-finish``); the request is
honoured (`end_on_request`) once the flow passed its steady test and averaged ``avg_t_min``.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

from .. import chunks, steady
from . import rundir, stats
from .rundir import FINISH_FILE
from .spec import RunSpec
from .state import RunState

#: Averaging starts again at most this often because its window drifted (`restart_if_drifting`).
MAX_DRIFT_RESTARTS = 1


def cap(spec: RunSpec, st: RunState) -> float:
    """The window's time cap: the level's ``avg_t_max`` after a steady verdict, else ``avg_t_min``
    (a flow not found steady is recorded for the minimum only)."""
    return spec.fid.avg_t_max if st.verdict and st.verdict.get("steady") else spec.fid.avg_t_min


def restart_if_snapshots_lost(run_dir: Path, st) -> str | None:
    """A run resumed in its averaging phase whose window ``[avg_i0, snapshot_index)`` is neither on
    disk as snapshots nor kept as partial averages (`harness.dem.chunks`) starts its window again
    at the resume time; recorded in ``avg_restarts``. Returns the note for the run's message, or
    None when the window is intact (or the run is not averaging). ``st``: a state or its dict."""
    i0, i1 = chunks.window_start(st, run_dir), st.get("snapshot_index", 0)
    if st["phase"] != "average" or i1 <= i0:
        return None
    have = chunks.covered(run_dir, i0, i1)
    if have >= i1 - i0:
        return None
    for f in chunks.snapshot_files(run_dir).values():
        f.unlink()
    chunks.drop(run_dir, lambda c: False)
    st.setdefault("avg_restarts", []).append({"t": st["t"], "snapshots_lost": i1 - i0 - have,
                                              "t_avg0_was": st["t_avg0"]})
    note = (f"averaging restarted at t = {st['t']:.1f} on resume: {i1 - i0 - have} "
            f"of {i1 - i0} snapshots of the earlier window were not kept")
    st["t_avg0"], st["avg_i0"] = st["t"], i1
    return note


def check(spec: RunSpec, run_dir: Path, st: RunState) -> dict:
    """`harness.dem.steady.window_verdict` of KE and h over the averaging window [t_avg0, t]
    at the level's ``steady_tol``; kept in the state (``avg_window``) and the provenance."""
    e = rundir.energy(run_dir, st)
    sel = e["t"] >= st.t_avg0 - spec.t_eps
    st.avg_window = steady.window_verdict(e["t"][sel], {"KE": e["KE"][sel], "h": e["h"][sel]},
                                          spec.fid.steady_tol)
    return st.avg_window


def restart_if_drifting(spec: RunSpec, run_dir: Path, st: RunState) -> bool:
    """The averaging window is tested as a whole before the run ends (`check`). The first time
    it is ``drifting``, averaging starts again here (its snapshots and partial averages are
    deleted; recorded in ``avg_restarts`` with the window's verdict) and True is returned; a
    second drifting window ends the run with the verdict in its message (at most
    `MAX_DRIFT_RESTARTS`: a flow that keeps drifting is reported, not averaged forever)."""
    w = check(spec, run_dir, st)
    n = sum(1 for r in st.avg_restarts or [] if r.get("reason") == "drift")
    if w["verdict"] != "drifting" or n >= MAX_DRIFT_RESTARTS:
        return False
    for f in chunks.snapshot_files(run_dir).values():
        f.unlink()
    chunks.drop(run_dir, lambda c: False)
    st.setdefault("avg_restarts", []).append({"t": st.t, "reason": "drift", "t_avg0_was": st.t_avg0,
                                              "window": w})
    st.update(t_avg0=st.t, avg_i0=st.snapshot_index, core={})
    return True


def summary(spec: RunSpec, run_dir: Path, st: RunState) -> str:
    """The averaging window's verdict for the final message, with any drift restart before it."""
    w = st.avg_window or check(spec, run_dir, st)
    out = f"averaging window {w['verdict'] or 'not tested'} ({w['reason']})"
    for r in st.avg_restarts or []:
        if r.get("reason") == "drift":
            out += (f"; averaging restarted at t = {r['t']:.1f} (the window from t = {r['t_avg0_was']:.1f} "
                    f"drifted: {r['window']['reason']})")
    return out


def read_finish_request(run_dir: str | os.PathLike) -> dict | None:
    """The pending `request_finish` of a run directory, or None."""
    try:
        d = json.loads((Path(run_dir) / FINISH_FILE).read_text())
    except (OSError, ValueError):
        return None
    return d if isinstance(d, dict) else None


def request_finish(run_dir: str | os.PathLike, reason: str = "") -> str:
    """Ask the run in ``run_dir`` to end its averaging with what it has reached (an operator's choice,
    e.g. before the machine stops; the tolerance and cap of the level are not changed): a running
    run ends at its next segment boundary, a stopped one when it is run again (without a segment, if
    it may stop already). Returns what will happen, from the run's state. Raises ValueError for a
    directory that holds no run."""
    d = Path(run_dir)
    try:
        st = RunState.read(d / rundir.STATE_FILE)
    except (OSError, ValueError):
        raise ValueError(f"run_dir: {d} holds no run (no readable state.json)") from None
    if st.phase == "done":
        return f"{d}: the run has already finished; nothing to end"
    rundir.write_json(d / FINISH_FILE, {"requested": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                                        "reason": reason, "t_at_request": st.t})
    if st.phase != "average":
        return (f"{d}: phase {st.phase}: the request waits until the flow has passed its steady test "
                "and averaged the level's minimum time")
    return f"{d}: averaging ends at the next segment boundary once the level's minimum averaging has run " \
           f"(averaged so far: {st.t - st.t_avg0:.4g} (d/g)^1/2)"


def end_on_request(spec: RunSpec, run_dir: Path, st: RunState) -> bool:
    """End the averaging now, as ``ok``, when `request_finish` asked for it and the run may stop: the
    flow passed its steady test and averaged at least ``avg_t_min``. The message says it ended on
    request and what it reached (max core relative s.e. against the level's tolerance); the request
    is kept in the provenance. Otherwise the request waits (a flow not yet steady is never cut short)."""
    req = read_finish_request(run_dir)
    if req is None or st.phase != "average" or not (st.verdict or {}).get("steady"):
        return False
    fid = spec.fid
    ta = st.t - st.t_avg0
    if ta < fid.avg_t_min - spec.t_eps:
        return False
    core = st.core or stats.window_core_stats(run_dir, st)
    st.core = core
    check(spec, run_dir, st)
    why = f" (reason given: {req['reason']})" if req.get("reason") else ""
    st.update(phase="done", final_status="ok", finish_request=req,
              converged=bool(core.get("max_core_relse", math.inf) <= fid.avg_tol),
              final_message=f"steady after {st.t_steady:.3g} (d/g)^1/2 ({st.verdict['reason']}); "
              f"averaging ended on request after {ta:.4g} of its cap {fid.avg_t_max:g} (d/g)^1/2, with max "
              f"relative SE {core.get('max_core_relse', math.inf):.3g} (tolerance {fid.avg_tol:g}){why}; "
              f"{summary(spec, run_dir, st)}")
    return True
