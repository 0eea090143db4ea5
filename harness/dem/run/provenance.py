"""What a run leaves behind when it stops: ``provenance.json`` (how the result was made: the
scene, level, contacts, code and engine versions, the segments with their threads, the verdicts,
the averaging window's parts, the cost of the chain of runs it continues) and ``status.json``
(its `RunResult`).

Units d = ρ_p = g = 1 (times in (d/g)^½, lengths in d). Written at every stop — finished, failed
or timed out — so a stopped run always says where it is.
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

from continuum.fileio import git_revision

from .. import chunks, cost
from ..engine import logged_threads
from . import rundir, stats
from .result import RunResult
from .spec import RunSpec
from .state import RunState


def code_version() -> str:
    """``<harness version>+<git revision>`` (the version alone outside a checkout)."""
    from harness import __version__

    rev = git_revision()
    return f"{__version__}+{rev}" if rev else __version__


def segments_with_threads(run_dir: Path, st: RunState) -> list[dict]:
    """The state's segment records, each with the threads (YADE) or ranks (LAMMPS) it ran with:
    recorded since that field existed, read back from the run log's commands before."""
    logged = logged_threads(Path(run_dir) / rundir.LOG_FILE) if any("threads" not in s for s in st.segments) else {}
    return [s if "threads" in s else {**s, "threads": logged.get(s["name"])} for s in st.segments]


def last_layering(st: RunState) -> dict:
    """The last layering check, with ``t_ordered`` when the run is ordered ({} without checks)."""
    if not st.order:
        return {}
    d = dict(st.order[-1])
    if st.t_ordered is not None:
        d["t_ordered"] = st.t_ordered
    return d


def record(spec: RunSpec, run_dir: Path, st: RunState, status: str, message: str, failure: str | None = None,
           *, notes: list[str] = (), script_sha: str | None = None) -> RunResult:
    """Write ``provenance.json`` and ``status.json`` of the run stopping now with ``status`` and
    ``message`` (the run's ``notes`` appended in brackets), and return its `RunResult`.
    ``script_sha``: sha256 of the engine script written for the run (None if it stopped before)."""
    sc, eff, fid, contact, engine = spec.sc, spec.eff, spec.fid, spec.contact, spec.engine
    d = Path(run_dir)
    parts, snaps = chunks.window(d, st)
    n_snap = sum(c.n for c in parts) + len(snaps)
    if notes:
        message = message + " [" + "; ".join(notes) + "]"
    t_avg = (st.t - st.t_avg0) if st.t_avg0 is not None else None
    res = RunResult(status=status, result_dir=str(d), steps=int(st.steps),
                    wall_s=float(st.wall_s), steps_per_s=st.steps / st.wall_s if st.wall_s else 0.0,
                    t_steady=st.t_steady, t_averaged=t_avg, message=message, scenario=sc.id,
                    fidelity=fid.name, failure=failure, n_snapshots=n_snap, core=stats.slab_labelled(st.core or {}),
                    layering=last_layering(st), converged=st.converged)
    prov = {
        "scenario": sc.id,
        "scenario_file": sc.source,
        "scenario_sha256": sc.digest(),
        "effective_scenario": eff.to_dict(),
        "effective_scenario_sha256": eff.digest(),
        "effects": eff.effects(),
        "fidelity": fid.to_dict(),
        "contact": contact.to_dict(),
        "code_version": code_version(),
        "script_sha256": script_sha,
        "engine": engine.name,
        "engine_version": st.engine_version or "",
        "engine_threads": engine.threads,
        "seeds": {"scenario": eff.seed},
        "steps": st.steps, "wall_s": st.wall_s, "t_end": st.t, "iter_end": st.iter,
        "t_tilt": st.t_tilt,
        "t_steady": st.t_steady, "t_averaged": t_avg,
        "steady_state": st.verdict,
        "core": stats.slab_labelled(st.core or {}),
        "layering": st.order or [], "t_ordered": st.t_ordered,
        "past_ordering": spec.past_ordering, "t_first_ordered": st.t_first_ordered,
        "intermittency": st.intermittency,
        "segments": segments_with_threads(d, st), "resumes": st.resumes, "avg_restarts": st.avg_restarts or [],
        "avg_window": st.avg_window, "segment_retries": st.retries or [],
        "recovered_from_corrupt": st.recovered, "start_from": st.start_from,
        "status": status, "message": message, "failure": failure,
        "finish_request": st.finish_request,
        "host": platform.node(), "python": sys.version.split()[0],
        "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    prov["chain_steps"], prov["chain_wall_s"] = cost.chain_cost(st.steps, st.wall_s, st.start_from,
                                                                sc.id, fid.name, engine.name)
    prov["averaging_parts"] = {"chunks": [[c.i0, c.i1] for c in parts], "snapshots": len(snaps)}
    prov["base_mean_edge_gap_delaunay"] = st.base_gap if st.base_gap is not None else stats.base_gap(snaps, eff.n_base)
    prov["base_edge_gap_scenario"] = eff.edge_gap
    rundir.write_json(d / "provenance.json", prov)
    rundir.write_json(d / "status.json", res.to_dict())
    return res
