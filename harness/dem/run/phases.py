"""The phase machine of one DEM run at one level: settle → tilt → steady → average, one engine
segment at a time, and its entry point `run_scenario`.

Units d = ρ_p = g = 1 (times in (d/g)^½, angles in degrees). Engine-neutral: the engine (a
`harness.dem.engine.Engine`) runs *segments* (a checkpoint in, a checkpoint out); this module
decides what each segment does (`Run.control`), moves the run between phases after each one
(`Run.advance`), and classifies failures (timeout, start-up failures retried, no progress).

Phases: ``settle`` (untilted, until the kinetic energy falls below the level's threshold or its
time cap), ``flow`` (tilted to θ, until `harness.dem.steady.steady_verdict` says steady or the
flow cap), ``average`` (snapshots for the profiles, until the core's relative standard error
reaches the level's tolerance or the averaging cap; `harness.dem.run.window`), ``done``; and
``watch`` past a first ordering (`harness.dem.run.ordering`). After every segment the state is
saved (`harness.dem.run.rundir`), so a killed run resumes from its last checkpoint with the same
call.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import time
from pathlib import Path
from typing import Any

from .. import chunks, steady
from .. import fidelity as fid_mod
from ..contact import ContactParameters
from ..engine import Engine
from . import ordering, provenance, rundir, start, stats, window
from .progress import Progress
from .result import RunResult
from .rundir import SCENE_FILE, result_dir
from .spec import RunSpec
from .state import RunState

#: A segment that fails before its first step for a reason outside the input (failure "startup",
#: e.g. an MPI start-up error) is run again from the same checkpoint at most this many times.
MAX_STARTUP_RETRIES = 2


def run_scenario(scenario, fidelity="smoke", *, root: str | os.PathLike = "runs", resume: bool = True,
                 timeout_s: float | None = None, progress: bool = True, start_from=None,
                 engine: Engine, start_engine: Engine | None = None, past_ordering: float = 0.0) -> RunResult:
    """Run (or resume) one scenario at one fidelity; never raises for a failed simulation.

    ``scenario``: a `harness.scenarios.Scenario` or its id. ``fidelity``: a level name or a
    `Fidelity`. ``timeout_s``: wall-clock limit of this call (a timeout is a classified failure;
    the run can be resumed later). ``start_from``: ``(scenario_id, fidelity_name)`` of a finished
    run whose end state this run starts from (same particle numbers and tile required), or the
    directory of one: a run directory or a committed data-set entry (provenance.json +
    ``checkpoint<suffix>``, see `harness.dem.run.start.committed_state`), or a prepared state
    (`harness.dem.run.start.StateStart`, e.g. a packing built from a continuum solution).
    ``engine``: the DEM engine (a `harness.dem.engine.Engine`, e.g. from
    `harness.dem.executor.make_engine`); results go to ``<root>/<engine.name>/…``.
    ``start_engine``: the engine of the ``start_from`` run when it is another one (its end state
    is exported and imported: the same particles, the contacts' shear history starts afresh).
    ``past_ordering``: (d/g)^½ of tilted flow to keep watching once the flow has ordered
    (`harness.dem.order.ordered_since`) instead of stopping there; the run then ends ``ordered``
    with the layering's episodes (`harness.dem.order.intermittency`) in its provenance, so an
    ordering that melts again (the paper's intermittency) is seen. A start from an ordered run is
    allowed with it. Recorded in the provenance; 0 (the default) stops at the first ordering.
    """
    from harness import scenarios as sc_mod

    try:
        if not (math.isfinite(past_ordering) and past_ordering >= 0):
            raise ValueError(f"past_ordering must be a finite time >= 0 (d/g)^1/2; got {past_ordering!r}")
        sc = scenario if isinstance(scenario, sc_mod.Scenario) else sc_mod.get(scenario)
        fid = fid_mod.get(fidelity)
        eff = fid.apply(sc)
        contact = ContactParameters.from_restitution(eff.en, eff.kn, eff.mu if "friction" in eff.effects() else 0.0,
                                                     eff.mu_wall)
    except (ValueError, FileNotFoundError) as exc:
        sid = getattr(scenario, "id", str(scenario))
        fname = getattr(fidelity, "name", str(fidelity))
        return RunResult("invalid_input", str(result_dir(sid, fname, root, engine.name)), message=str(exc),
                         scenario=sid, fidelity=fname)
    rdir = result_dir(sc.id, fid.name, root, engine.name)
    if not engine.available():
        return RunResult("failed", str(rdir), message=engine.install_hint,
                         scenario=sc.id, fidelity=fid.name,
                         failure="no_engine")
    rdir.mkdir(parents=True, exist_ok=True)
    lock = open(rdir / "run.lock", "w")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.close()
        return RunResult("failed", str(rdir), message=f"another process is running {rdir}", scenario=sc.id,
                         fidelity=fid.name, failure="locked")
    try:
        spec = RunSpec(sc, eff, fid, contact, engine, float(past_ordering))
        return Run(spec, rdir, resume=resume, timeout_s=timeout_s, progress=progress, start_from=start_from,
                   root=root, start_engine=start_engine).execute()
    finally:
        fcntl.flock(lock, fcntl.LOCK_UN)
        lock.close()


class Run:
    """One call of `run_scenario` on its locked run directory: loads or starts the state, runs
    segments until the run is done or stops, and writes the provenance."""

    def __init__(self, spec: RunSpec, rdir: Path, *, resume: bool = True, timeout_s: float | None = None,
                 progress: bool = True, start_from=None, root: str | os.PathLike = "runs",
                 start_engine: Engine | None = None):
        self.spec = spec
        self.dir, self.timeout_s = rdir, timeout_s
        self.resume, self.start_from, self.root = resume, start_from, root
        # the engine of the start_from run
        self.start_engine = start_engine if start_engine is not None else spec.engine
        self.progress = Progress(progress, spec.label, spec.contact.dt)
        self.ckdir = rdir / rundir.CHECKPOINTS
        self.segdir = rdir / rundir.SEGMENTS
        self.snapdir = rdir / rundir.SNAPSHOTS
        self.log = rdir / rundir.LOG_FILE
        self.t_call0 = time.monotonic()
        self.script_sha: str | None = None
        #: what happened on the way (fall-backs, restarts), appended to the final message
        self.notes: list[str] = []

    # ------------------------------------------------------------ state and run directory
    def load_state(self) -> RunState:
        """The state to continue (`rundir.load`); a resumed one with its newer outputs rolled
        back and its averaging window restarted if its snapshots were lost."""
        st, resumed = rundir.load(self.dir, self.spec.fingerprint(), self.resume, self.notes)
        if resumed:
            self.rollback(st)
            self.restart_average_if_snapshots_lost(st)
        return st

    def rollback(self, st) -> None:
        """`rundir.rollback`, then ``energy.csv`` rewritten from the segments the state keeps."""
        rundir.rollback(self.dir, st)
        self.write_energy(st)

    def write_energy(self, st) -> None:
        rundir.write_energy(self.dir, st)

    def save_state(self, st: RunState) -> None:
        rundir.save(self.dir, st)

    def restart_average_if_snapshots_lost(self, st) -> None:
        """`window.restart_if_snapshots_lost`, its note kept for the run's message."""
        note = window.restart_if_snapshots_lost(self.dir, st)
        if note:
            self.notes.append(note)

    def window(self, st) -> tuple[list, list[Path]]:
        """(chunks, snapshot files) of the averaging window (`harness.dem.chunks.window`)."""
        return chunks.window(self.dir, st)

    def core_stats(self, st) -> dict:
        """`stats.core_stats` of the averaging window."""
        return stats.core_stats(*self.window(st))

    def base_gap(self, st) -> float | None:
        """`stats.base_gap` of the averaging window's first snapshot."""
        return stats.base_gap(self.window(st)[1], self.spec.eff.n_base)

    # ------------------------------------------------------------ segments
    def control(self, st: RunState, name: str) -> dict:
        """The engine's control of segment ``name``: how it starts (build, continue a checkpoint,
        import a state), what it writes, its tilt and target time in the current phase."""
        fid, eff, engine = self.spec.fid, self.spec.eff, self.spec.engine
        c: dict[str, Any] = {
            "segment": name, "log_dt": fid.log_dt, "progress_s": 5.0,
            "energy_csv": str((self.segdir / f"{name}.energy.csv").resolve()),
            "status_json": str((self.segdir / f"{name}.status.json").resolve()),
            "save": str((self.ckdir / f"ckpt_{st.segment + 1:04d}{engine.checkpoint_suffix}").resolve()),
        }
        if st.checkpoint is None and st.import_state:
            c.update(action="import", state=str((self.dir / st.import_state).resolve()), state_t=st.t,
                     state_iter=st.iter)
        elif st.checkpoint is None:
            c["action"] = "build"
        else:
            c["action"] = "continue"
            c["load"] = str((self.dir / st.checkpoint).resolve())
            c["reset_contacts"] = bool(st.reset_contacts)
        t = st.t
        if st.phase != "settle":
            c["end_z"] = str((self.segdir / f"{name}.end_z.npy").resolve())
        if st.phase == "settle":
            c.update(theta_deg=0.0, t_end=min(fid.settle_t_max, t + fid.segment_t), stop_ke=fid.settle_ke,
                     min_t=min(1.0, fid.settle_t_max))
            self.progress.t_cap = fid.settle_t_max
        elif st.phase == "flow":
            c.update(theta_deg=eff.theta, t_end=min(st.t_tilt + fid.flow_t_max, t + fid.segment_t))
            self.progress.t_cap = st.t_tilt + fid.flow_t_max
        elif st.phase == "watch":  # past the first ordering: tilted flow, layering checked, no snapshots
            t_stop = st.t_first_ordered + self.spec.past_ordering
            c.update(theta_deg=eff.theta, t_end=min(t_stop, t + fid.segment_t))
            self.progress.t_cap = t_stop
        else:  # average
            c.update(theta_deg=eff.theta, t_end=min(st.t_avg0 + window.cap(self.spec, st), t + fid.segment_t),
                     snapshot_dir=str(self.snapdir.resolve()), snapshot_dt=fid.snapshot_dt,
                     snapshot_index=st.snapshot_index)
            self.progress.t_cap = st.t_avg0 + window.cap(self.spec, st)
        self.progress.phase = st.phase
        return c

    def remaining_timeout(self) -> float | None:
        """Wall-clock seconds left of this call's limit (the level's own limit if none was given)."""
        if self.timeout_s is None:
            return self.spec.fid.timeout_s
        return self.timeout_s - (time.monotonic() - self.t_call0)

    def execute(self) -> RunResult:
        """Run segments until the run is done, fails or times out; the result of a run already
        done is read back from its status.json."""
        spec, engine = self.spec, self.spec.engine
        st = self.load_state()
        if st.phase == "done" and (self.dir / "status.json").exists():
            d = json.loads((self.dir / "status.json").read_text())
            return RunResult(**{k: d.get(k) for k in RunResult.__dataclass_fields__ if k in d})
        if st.checkpoint is None and not st.import_state and isinstance(self.start_from, start.StateStart):
            err = start.adopt_state(spec, self.dir, st, self.start_from)
            if err:
                return self.finish(st, "invalid_input", err)
        elif st.checkpoint is None and not st.import_state and self.start_from is not None:
            err = start.adopt_start(spec, self.dir, st, self.start_from, root=self.root,
                                    start_engine=self.start_engine)
            if err:
                return self.finish(st, "invalid_input", err)
        for d in (self.ckdir, self.segdir, self.snapdir):
            d.mkdir(parents=True, exist_ok=True)
        rundir.write_json(self.dir / SCENE_FILE, spec.eff.to_dict())
        script = self.dir / engine.script_name
        self.script_sha = engine.write_script(script, spec.eff, spec.fid.name, spec.contact)
        self.save_state(st)
        while st.phase != "done":
            if window.end_on_request(spec, self.dir, st):
                self.save_state(st)
                break
            rem = self.remaining_timeout()
            if rem is not None and rem <= 0:
                return self.finish(st, "failed", "timeout: the run stopped at its wall-clock limit; "
                                   "run again to resume", failure="timeout")
            name = f"seg_{st.segment + 1:04d}"
            ctl = self.control(st, name)
            res = engine.run_segment(script, ctl, self.dir, self.log, rem, self.progress)
            if not res.ok and res.failure == "startup":
                tries = [r for r in st.retries or [] if r["segment"] == name]
                if len(tries) < MAX_STARTUP_RETRIES:
                    # Not the input's fault (e.g. MPI start-up): the same segment again, same checkpoint.
                    st.setdefault("retries", []).append({"segment": name, "t": st.t, "message": res.message})
                    self.save_state(st)
                    continue
                res.message += f" (tried {len(tries) + 1} times)"
            if not res.ok:
                return self.finish(st, "failed", f"{res.failure}: {res.message} (log: {self.log})",
                                   failure=res.failure)
            s = res.status
            if int(s.get("steps", 0)) == 0:
                # A segment that advances nothing would loop forever; classify it instead.
                return self.finish(st, "failed", f"the engine made no progress in segment {name} at t = {st.t:.4g} "
                                   f"(log: {self.log})", failure="crash")
            rundir.commit_segment(self.dir, st, name, Path(ctl["save"]), s, engine.threads)
            self.write_energy(st)
            if not ordering.check(spec, st, ctl.get("end_z"), self.notes):
                self.advance(st, s)
            self.save_state(st)
        return self.finish(st, st.final_status, st.final_message)

    def advance(self, st: RunState, s: dict) -> None:
        """The phase transition after a segment (engine status ``s``): settle → flow when the
        kinetic energy fell below the level's threshold or at the settle cap; flow → average at a
        steady verdict, or at the flow cap (then recorded for the minimum only, as not steady);
        average → done when the core converged or at the cap, unless the window drifted."""
        fid, t_eps = self.spec.fid, self.spec.t_eps
        if st.phase == "settle":
            if s.get("stop") == "ke_below" or st.t >= fid.settle_t_max - t_eps:
                st.update(phase="flow", t_tilt=st.t)
        elif st.phase == "flow":
            tf = st.t - st.t_tilt
            if tf >= max(fid.flow_t_min, fid.steady_window) - t_eps:
                e = rundir.energy(self.dir, st)
                sel = e["t"] > st.t_tilt
                v = steady.steady_verdict(e["t"][sel], {"KE": e["KE"][sel], "h": e["h"][sel]},
                                          fid.steady_window, fid.steady_tol)
                st.verdict = dict(v.to_dict(), t=st.t)
                if v.steady:
                    st.update(phase="average", t_steady=tf, t_avg0=st.t, avg_i0=st.snapshot_index)
                elif tf >= fid.flow_t_max - t_eps:
                    st.update(phase="average", t_steady=None, t_avg0=st.t, avg_i0=st.snapshot_index)
        elif st.phase == "average":
            ta = st.t - st.t_avg0
            steady_ok = bool(st.verdict and st.verdict.get("steady"))
            core = self.core_stats(st)
            st.core = core
            if st.base_gap is None:
                st.base_gap = self.base_gap(st)
            if ta >= fid.avg_t_min - t_eps:
                conv = core.get("max_core_relse", math.inf) <= fid.avg_tol
                if not steady_ok:
                    st.update(phase="done", final_status="not_steady",
                              final_message=f"no steady state within {fid.flow_t_max:g} (d/g)^1/2 of flow "
                              f"({st.verdict['reason'] if st.verdict else ''}); recorded {ta:.3g} "
                              "(d/g)^1/2 of snapshots anyway")
                elif (conv or ta >= fid.avg_t_max - t_eps) and not window.restart_if_drifting(self.spec, self.dir, st):
                    why = (f"core profiles converged (max relative SE {core['max_core_relse']:.3g} <= {fid.avg_tol:g})"
                           if conv else f"capped, not converged: averaging stopped at the time cap {fid.avg_t_max:g} "
                           f"with max relative SE {core.get('max_core_relse', math.inf):.3g} > {fid.avg_tol:g}")
                    st.update(phase="done", final_status="ok", converged=bool(conv),
                              final_message=f"steady after {st.t_steady:.3g} (d/g)^1/2 ({st.verdict['reason']}); "
                              f"{why}; {window.summary(self.spec, self.dir, st)}")

    def finish(self, st: RunState, status: str, message: str, failure: str | None = None) -> RunResult:
        """Write the provenance and status of the run stopping now (`provenance.record`)."""
        return provenance.record(self.spec, self.dir, st, status, message, failure, notes=self.notes,
                                 script_sha=self.script_sha)
