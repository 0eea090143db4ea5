"""Run lifecycle of one DEM scenario at one fidelity: settle → tilt → steady → average.

Units d = ρ_p = g = 1 (times in (d/g)^½). Engine-neutral: the engine (a `harness.dem.engine.Engine`)
runs *segments* (a checkpoint in, a checkpoint out); this module decides what each segment does,
tests for steady state between segments, keeps the persistent state, and classifies failures.

Persistent state ``state.json`` (written atomically after every segment) names the latest
checkpoint and its sha256; the two previous states are kept as fall-backs. A killed run resumes
from its last checkpoint with the same call; a checkpoint whose hash does not match (corrupted)
is discarded and the run falls back to the previous one, or starts cleanly from scratch.
A run may start from another run's end state (``start_from``): a longer fidelity with the same
particles, or a neighbouring angle (as the paper did by raising θ).

Result directory ``<root>/<engine>/<scenario_id>/<fidelity>/``: ``provenance.json``,
``status.json``, ``energy.csv`` (t, KE, h, u_mean, steps), ``snapshots/snap_*.npz``, ``run.log``,
``checkpoints/``, ``script.py``, ``segments/``.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from continuum.fileio import atomic_write_json, atomic_write_text, git_revision, json_clean

from . import fidelity as fid_mod
from . import chunks, cost, order, profiles, steady
from .contact import ContactParameters
from .engine import Engine, logged_threads

#: ``ordered``: the flow crystallized into sliding layers (`harness.dem.order`); the run stops there,
#: since the state is outside what a disordered-flow theory describes.
STATUSES = ("ok", "not_steady", "failed", "invalid_input", "ordered")
STATE_VERSION = 1
#: A segment that fails before its first step for a reason outside the input (failure "startup",
#: e.g. an MPI start-up error) is run again from the same checkpoint at most this many times.
MAX_STARTUP_RETRIES = 2
#: Averaging starts again at most this often because its window drifted (`_Run.restart_average_if_drifting`).
MAX_DRIFT_RESTARTS = 1
#: Statuses of a run whose end state may start another run (a flow state, steady or not).
START_STATUSES = ("ok", "not_steady")
#: Fidelity fields that change the simulated physics (and so invalidate a checkpoint).
PHYSICAL_FIDELITY_FIELDS = ("name", "tile", "kn")


@dataclass
class RunResult:
    """Outcome of `run_scenario` (the object ``harness run --json`` prints)."""

    status: str
    result_dir: str
    steps: int = 0
    wall_s: float = 0.0
    steps_per_s: float = 0.0
    t_steady: float | None = None
    t_averaged: float | None = None
    message: str = ""
    scenario: str = ""
    fidelity: str = ""
    failure: str | None = None
    n_snapshots: int = 0
    core: dict = field(default_factory=dict)
    #: the last layering check (`harness.dem.order.Layering.to_dict`, plus ``t``) and, when the
    #: run is ordered, ``t_ordered``: from when its checks stayed above the threshold
    layering: dict = field(default_factory=dict)
    #: whether the averaging reached the level's tolerance on the core's relative s.e.; False
    #: for a run that stopped at its time cap short of it (status "ok" all the same: a steady
    #: flow, averaged as long as the level allows), None where the run did not average
    converged: bool | None = None

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}; got {self.status!r}")

    def to_dict(self) -> dict[str, Any]:
        return _clean(asdict(self))


_clean = json_clean


#: What the run's ``core`` values are: the stopping rule's slab estimates, not the CG profiles'.
SLAB_ESTIMATOR = ("slab: time mean of per-snapshot 1 d slab values (harness.dem.profiles), the stopping rule's "
                  "estimate; the report's CG values at w = 1 d carry the plain names there")


def slab_labelled(core: dict) -> dict:
    """``core`` with each value also under a ``slab_`` name and the estimator stated (keys are
    added, none renamed: the run's JSON is a contract)."""
    if not core:
        return {}
    out = dict(core)
    out.update({f"slab_{k}": v for k, v in core.items() if not k.startswith("slab_") and k != "estimator"})
    out["estimator"] = SLAB_ESTIMATOR
    return out


#: The run's effective scene (`Scenario.to_dict`), written when it starts: what a partial
#: average of a run still going (`harness.dem.chunks`) is coarse-grained with.
SCENE_FILE = "scene.json"
#: An operator's request to end the averaging (`request_finish`): honoured at the next segment boundary
#: once the flow passed its steady test and averaged the level's minimum ``avg_t_min``.
FINISH_FILE = "finish_request.json"


def result_dir(scenario_id: str, fidelity: str, root: str | os.PathLike, engine: str) -> Path:
    """``<root>/<engine>/<scenario_id>/<fidelity>/``."""
    return Path(root) / engine / scenario_id / fidelity


def committed_state(entry: Path, prov: dict, suffix: str) -> dict:
    """The end state of a committed data-set entry (``validation.dem_dataset``: provenance.json,
    ``checkpoint<suffix>`` and manifest.json, no state.json) in the form of a run's state: t,
    checkpoint and the sha256 its manifest records (so a corrupted checkpoint is caught)."""
    ck = Path(entry) / f"checkpoint{suffix}"
    if not ck.is_file():
        raise ValueError(f"no checkpoint{suffix}")
    if prov.get("t_end") is None:
        raise ValueError("provenance.json names no t_end")
    try:
        sha = json.loads((Path(entry) / "manifest.json").read_text())["files"][ck.name]
    except (OSError, ValueError, KeyError, TypeError):
        raise ValueError(f"no manifest.json listing {ck.name}") from None
    return {"t": float(prov["t_end"]), "iter": int(prov.get("iter_end") or 0), "checkpoint": ck.name,
            "checkpoint_sha256": sha}


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _write_json(path: Path, obj: dict) -> None:
    atomic_write_json(path, obj)


def code_version() -> str:
    from harness import __version__

    rev = git_revision()
    return f"{__version__}+{rev}" if rev else __version__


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
        st = json.loads((d / "state.json").read_text())
    except (OSError, ValueError):
        raise ValueError(f"run_dir: {d} holds no run (no readable state.json)") from None
    if st.get("phase") == "done":
        return f"{d}: the run has already finished; nothing to end"
    atomic_write_json(d / FINISH_FILE, {"requested": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                                        "reason": reason, "t_at_request": st.get("t")})
    if st.get("phase") != "average":
        return (f"{d}: phase {st.get('phase')}: the request waits until the flow has passed its steady test "
                "and averaged the level's minimum time")
    return f"{d}: averaging ends at the next segment boundary once the level's minimum averaging has run " \
           f"(averaged so far: {st['t'] - st['t_avg0']:.4g} (d/g)^1/2)"


class _Progress:
    """One line per progress report: time, steps/s, KE, ETA to the phase's time cap."""

    def __init__(self, enabled: bool, label: str, dt: float):
        self.enabled = enabled
        self.label = label
        self.dt = dt
        self.phase = ""
        self.t_cap = None
        self.t_wall0 = time.monotonic()

    def __call__(self, p: dict) -> None:
        if not self.enabled:
            return
        eta = ""
        if self.t_cap is not None and p.get("sps", 0) > 0:
            rate = p["sps"] * self.dt  # simulated time per wall second
            eta = f"  ETA <= {max(0.0, self.t_cap - p['t']) / rate:.0f} s (phase cap)"
        print(f"[{self.label}] {self.phase:8s} t={p['t']:.2f} (d/g)^1/2  {p['sps']:.0f} steps/s  KE={p['KE']:.4g}"
              f"  h={p['h']:.2f}  u={p['u']:.3f}{eta}", file=sys.stderr, flush=True)


def run_scenario(scenario, fidelity="smoke", *, root: str | os.PathLike = "runs", resume: bool = True,
                 timeout_s: float | None = None, progress: bool = True, start_from=None,
                 engine: Engine, start_engine: Engine | None = None, past_ordering: float = 0.0) -> RunResult:
    """Run (or resume) one scenario at one fidelity; never raises for a failed simulation.

    ``scenario``: a `harness.scenarios.Scenario` or its id. ``fidelity``: a level name or a
    `Fidelity`. ``timeout_s``: wall-clock limit of this call (a timeout is a classified failure;
    the run can be resumed later). ``start_from``: ``(scenario_id, fidelity_name)`` of a finished
    run whose end state this run starts from (same particle numbers and tile required), or the
    directory of one: a run directory or a committed data-set entry (provenance.json +
    ``checkpoint<suffix>``, see `committed_state`).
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
        return _Run(sc, eff, fid, contact, rdir, engine, resume, timeout_s, progress, start_from, root,
                    start_engine, past_ordering).execute()
    finally:
        fcntl.flock(lock, fcntl.LOCK_UN)
        lock.close()


class _Run:
    def __init__(self, sc, eff, fid, contact, rdir: Path, engine, resume, timeout_s, progress, start_from, root,
                 start_engine=None, past_ordering: float = 0.0):
        self.sc, self.eff, self.fid, self.contact = sc, eff, fid, contact
        self.past_ordering = float(past_ordering)
        self.start_engine = start_engine if start_engine is not None else engine  # engine of the start_from run
        # Engines stop a segment within half a time step of its target time.
        self.t_eps = 0.5 * contact.dt + 1e-9
        self.dir, self.engine, self.timeout_s = rdir, engine, timeout_s
        self.resume, self.start_from, self.root = resume, start_from, root
        self.progress = _Progress(progress, f"{sc.id}/{fid.name}", contact.dt)
        self.ckdir = rdir / "checkpoints"
        self.segdir = rdir / "segments"
        self.snapdir = rdir / "snapshots"
        self.log = rdir / "run.log"
        self.state_path = rdir / "state.json"
        self.t_call0 = time.monotonic()
        self.notes: list[str] = []

    # ------------------------------------------------------------ state handling
    def fingerprint(self) -> str:
        """What a checkpoint's physics depends on: the effective scene, the contacts, and the
        level's physical settings (tile, k_n). Lifecycle settings (windows, tolerances, caps) are
        re-read on resume, so a better steady-state test never discards a long run."""
        fd = self.fid.to_dict()
        d = {"scenario": self.eff.digest(), "contact": self.contact.to_dict(),
             "fidelity": {k: fd[k] for k in PHYSICAL_FIDELITY_FIELDS}}
        return hashlib.sha256(json.dumps(_clean(d), sort_keys=True).encode()).hexdigest()

    def fresh_state(self) -> dict:
        return {"version": STATE_VERSION, "fingerprint": self.fingerprint(), "phase": "settle", "segment": 0,
                "checkpoint": None, "checkpoint_sha256": None, "t": 0.0, "iter": 0, "t_tilt": None,
                "t_steady": None, "t_avg0": None, "snapshot_index": 0, "segments": [], "steps": 0,
                "wall_s": 0.0, "verdict": None, "history": [], "reset_contacts": False, "start_from": None,
                "resumes": 0, "recovered": []}

    def clean_dir(self) -> None:
        for sub in (self.ckdir, self.segdir, self.snapdir):
            shutil.rmtree(sub, ignore_errors=True)
        for f in ("state.json", "energy.csv", "status.json", "provenance.json", FINISH_FILE):
            (self.dir / f).unlink(missing_ok=True)

    def load_state(self) -> dict:
        if not self.resume or not self.state_path.exists():
            self.clean_dir()
            return self.fresh_state()
        try:
            st = json.loads(self.state_path.read_text())
        except (json.JSONDecodeError, OSError):
            self.notes.append("state.json unreadable: restarted from scratch")
            self.clean_dir()
            return self.fresh_state()
        if st.get("fingerprint") != self.fingerprint() or st.get("version") != STATE_VERSION:
            self.notes.append("scenario, contact or fidelity parameters changed: restarted from scratch")
            self.clean_dir()
            return self.fresh_state()
        if st.get("checkpoint") is None and st.get("import_state"):
            # a cross-engine start killed in its first segment: the exported state is the start
            p = self.dir / st["import_state"]
            if p.exists() and _sha256(p) == st.get("import_sha256"):
                st["resumes"] = st.get("resumes", 0) + 1
                self.rollback(st)
                return st
            self.notes.append(f"{st['import_state']} missing or failed its sha256 check: restarted from scratch")
        if st.get("checkpoint") is None:
            self.clean_dir()
            return self.fresh_state()
        # Verify the checkpoint; fall back through the history on corruption.
        for cand in [st] + list(reversed(st.get("history", []))):
            p = self.dir / cand["checkpoint"]
            if p.exists() and _sha256(p) == cand["checkpoint_sha256"]:
                break
            self.notes.append(f"checkpoint {cand['checkpoint']} missing or failed its sha256 check")
        else:
            self.notes.append("no valid checkpoint left: restarted cleanly from scratch")
            rec = st.get("recovered", []) + [st["checkpoint"]]
            self.clean_dir()
            fresh = self.fresh_state()
            fresh["recovered"] = rec
            return fresh
        if cand is not st:
            self.notes.append(f"fell back to {cand['checkpoint']}")
            back = dict(st)
            back.update(cand)
            back["history"] = [h for h in st["history"] if h["segment"] < cand["segment"]]
            back["recovered"] = st.get("recovered", []) + [st["checkpoint"]]
            back.pop("final_status", None)
            back.pop("final_message", None)
            back.pop("t_ordered", None)
            st = back
        if st["phase"] != "done":
            st["resumes"] = st.get("resumes", 0) + 1
        self.rollback(st)
        self.restart_average_if_snapshots_lost(st)
        return st

    def restart_average_if_snapshots_lost(self, st: dict) -> None:
        """A run resumed in its averaging phase whose window ``[avg_i0, snapshot_index)`` is
        neither on disk as snapshots nor kept as partial averages (`harness.dem.chunks`; a resume
        bundle keeps checkpoints and chunks, never snapshots) starts its averaging window again
        here: averages and the time averaged then describe the same snapshots. Recorded in the
        state and the message."""
        i0, i1 = chunks.window_start(st, self.dir), st.get("snapshot_index", 0)
        if st["phase"] != "average" or i1 <= i0:
            return
        have = chunks.covered(self.dir, i0, i1)
        if have >= i1 - i0:
            return
        for f in chunks.snapshot_files(self.dir).values():
            f.unlink()
        chunks.drop(self.dir, lambda c: False)
        st.setdefault("avg_restarts", []).append({"t": st["t"], "snapshots_lost": i1 - i0 - have,
                                                  "t_avg0_was": st["t_avg0"]})
        self.notes.append(f"averaging restarted at t = {st['t']:.1f} on resume: {i1 - i0 - have} "
                          f"of {i1 - i0} snapshots of the earlier window were not kept")
        st["t_avg0"], st["avg_i0"] = st["t"], i1

    def rollback(self, st: dict) -> None:
        """Delete outputs newer than the state (snapshots beyond its index, later segments)."""
        keep = {s["name"] for s in st["segments"]}
        if self.segdir.exists():
            for f in self.segdir.iterdir():
                if f.name.split(".")[0] not in keep:
                    shutil.rmtree(f) if f.is_dir() else f.unlink()
        if self.snapdir.exists():
            for f in self.snapdir.glob("snap_*.npz*"):
                try:
                    idx = int(f.name[5:11])
                except ValueError:
                    idx = 10**9
                if idx >= st["snapshot_index"] or not f.name.endswith(".npz"):
                    f.unlink()
        chunks.drop(self.dir, lambda c: c.i1 <= st["snapshot_index"])
        if self.ckdir.exists():
            used = {st.get("checkpoint"), st.get("import_state")} | {h.get("checkpoint") for h in st.get("history", [])}
            for f in self.ckdir.iterdir():
                if f"checkpoints/{f.name}" not in used:
                    f.unlink()
        self.write_energy(st)

    def save_state(self, st: dict) -> None:
        _write_json(self.state_path, st)

    def write_energy(self, st: dict) -> None:
        rows = ["t,KE,h,u_mean,steps"]
        for s in st["segments"]:
            p = self.segdir / f"{s['name']}.energy.csv"
            if p.exists():
                rows += p.read_text().strip().splitlines()[1:]
        atomic_write_text(self.dir / "energy.csv", "\n".join(rows) + "\n")

    def energy(self, st: dict) -> dict[str, np.ndarray]:
        arrs = {k: [] for k in ("t", "KE", "h", "u_mean")}
        for s in st["segments"]:
            p = self.segdir / f"{s['name']}.energy.csv"
            if p.exists() and p.stat().st_size > 0:
                a = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
                if a.size:
                    for j, k in enumerate(arrs):
                        arrs[k].append(a[:, j])
        return {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in arrs.items()}

    # ------------------------------------------------------------ start from another run
    def adopt_start(self, st: dict) -> str | None:
        src_engine = self.start_engine
        if isinstance(self.start_from, (str, os.PathLike)):
            src = Path(self.start_from)
        else:
            src = result_dir(*self.start_from, self.root, src_engine.name)
        if src_engine.name != self.engine.name and not self.engine.imports_state:
            return f"start_from {src_engine.name} {src}: the {self.engine.name} engine cannot import a state"
        try:
            prov = json.loads((src / "provenance.json").read_text())
        except (OSError, json.JSONDecodeError):
            return f"start_from {src}: no finished run there (no readable provenance.json)"
        sid, fname = prov.get("scenario"), (prov.get("fidelity") or {}).get("name")
        if prov.get("engine", src_engine.name) != src_engine.name:
            return (f"start_from {src}: a {prov.get('engine')} run, not {src_engine.name} (name its engine: "
                    f"--from-engine {prov.get('engine')})")
        if prov.get("status") == "ordered" and not self.past_ordering > 0:
            return (f"start_from {sid}/{fname}: that run crystallized into sliding layers (status ordered); a "
                    "continuation would start from its layered state: start from rest or from a disordered run")
        if prov.get("status") not in START_STATUSES + (("ordered",) if self.past_ordering > 0 else ()):
            return (f"start_from {sid}/{fname}: its status is {prov.get('status')!r}; only a finished run "
                    f"({' or '.join(START_STATUSES)}) is a start")
        try:
            sst = json.loads((src / "state.json").read_text()) if (src / "state.json").exists() else \
                committed_state(src, prov, src_engine.checkpoint_suffix)
        except (OSError, ValueError) as exc:
            return f"start_from {sid}/{fname}: no end state at {src} ({exc})"
        o = prov.get("effective_scenario", {})
        for k in ("n_flowing", "n_base", "lx", "ly", "sidewalls", "mu"):
            if o.get(k) != getattr(self.eff, k):
                return f"start_from {sid}/{fname}: incompatible ({k} = {o.get(k)} here {getattr(self.eff, k)})"
        ck = src / sst["checkpoint"]
        if not ck.exists() or _sha256(ck) != sst["checkpoint_sha256"]:
            return f"start_from {sid}/{fname}: its checkpoint is missing or corrupted"
        self.ckdir.mkdir(parents=True, exist_ok=True)
        origin = {"scenario": sid, "fidelity": fname, "t": sst["t"], **cost.start_cost(prov)}
        if src_engine.name != self.engine.name:
            dst = self.ckdir / "import_state.npz"
            try:
                clock = src_engine.export_state(ck, dst, self.dir / "export_work")
            except (NotImplementedError, ValueError, OSError, subprocess.SubprocessError) as exc:
                return f"start_from {src_engine.name} {sid}/{fname}: {exc}"
            finally:
                shutil.rmtree(self.dir / "export_work", ignore_errors=True)
            st.update(phase="flow", import_state=f"checkpoints/{dst.name}", import_sha256=_sha256(dst),
                      t=clock["t"], iter=clock["step"], t_tilt=clock["t"],
                      start_from=dict(origin, engine=src_engine.name))
            return None
        dst = self.ckdir / f"ckpt_0000{self.engine.checkpoint_suffix}"
        shutil.copyfile(ck, dst)
        st.update(phase="flow", checkpoint=f"checkpoints/{dst.name}", checkpoint_sha256=_sha256(dst),
                  t=sst["t"], iter=sst["iter"], t_tilt=sst["t"],
                  reset_contacts=prov.get("contact") != _clean(self.contact.to_dict()),
                  start_from=origin)
        return None

    # ------------------------------------------------------------ segments
    def control(self, st: dict, name: str) -> dict:
        fid = self.fid
        c: dict[str, Any] = {
            "segment": name, "log_dt": fid.log_dt, "progress_s": 5.0,
            "energy_csv": str((self.segdir / f"{name}.energy.csv").resolve()),
            "status_json": str((self.segdir / f"{name}.status.json").resolve()),
            "save": str((self.ckdir / f"ckpt_{st['segment'] + 1:04d}{self.engine.checkpoint_suffix}").resolve()),
        }
        if st["checkpoint"] is None and st.get("import_state"):
            c.update(action="import", state=str((self.dir / st["import_state"]).resolve()), state_t=st["t"],
                     state_iter=st["iter"])
        elif st["checkpoint"] is None:
            c["action"] = "build"
        else:
            c["action"] = "continue"
            c["load"] = str((self.dir / st["checkpoint"]).resolve())
            c["reset_contacts"] = bool(st.get("reset_contacts"))
        t = st["t"]
        if st["phase"] != "settle":
            c["end_z"] = str((self.segdir / f"{name}.end_z.npy").resolve())
        if st["phase"] == "settle":
            c.update(theta_deg=0.0, t_end=min(fid.settle_t_max, t + fid.segment_t), stop_ke=fid.settle_ke,
                     min_t=min(1.0, fid.settle_t_max))
            self.progress.t_cap = fid.settle_t_max
        elif st["phase"] == "flow":
            c.update(theta_deg=self.eff.theta, t_end=min(st["t_tilt"] + fid.flow_t_max, t + fid.segment_t))
            self.progress.t_cap = st["t_tilt"] + fid.flow_t_max
        elif st["phase"] == "watch":  # past the first ordering: tilted flow, layering checked, no snapshots
            t_stop = st["t_first_ordered"] + self.past_ordering
            c.update(theta_deg=self.eff.theta, t_end=min(t_stop, t + fid.segment_t))
            self.progress.t_cap = t_stop
        else:  # average
            c.update(theta_deg=self.eff.theta, t_end=min(st["t_avg0"] + self.avg_cap(st), t + fid.segment_t),
                     snapshot_dir=str(self.snapdir.resolve()), snapshot_dt=fid.snapshot_dt,
                     snapshot_index=st["snapshot_index"])
            self.progress.t_cap = st["t_avg0"] + self.avg_cap(st)
        self.progress.phase = st["phase"]
        return c

    def avg_cap(self, st: dict) -> float:
        return self.fid.avg_t_max if st.get("verdict", {}) and st["verdict"].get("steady") else self.fid.avg_t_min

    def remaining_timeout(self) -> float | None:
        if self.timeout_s is None:
            return self.fid.timeout_s
        return self.timeout_s - (time.monotonic() - self.t_call0)

    def execute(self) -> RunResult:
        st = self.load_state()
        if st["phase"] == "done" and (self.dir / "status.json").exists():
            d = json.loads((self.dir / "status.json").read_text())
            return RunResult(**{k: d.get(k) for k in RunResult.__dataclass_fields__ if k in d})
        if st["checkpoint"] is None and not st.get("import_state") and self.start_from is not None:
            err = self.adopt_start(st)
            if err:
                return self.finish(st, "invalid_input", err)
        for d in (self.ckdir, self.segdir, self.snapdir):
            d.mkdir(parents=True, exist_ok=True)
        _write_json(self.dir / SCENE_FILE, self.eff.to_dict())
        script = self.dir / self.engine.script_name
        self.script_sha = self.engine.write_script(script, self.eff, self.fid.name, self.contact)
        self.save_state(st)
        while st["phase"] != "done":
            if self.end_on_request(st):
                self.save_state(st)
                break
            rem = self.remaining_timeout()
            if rem is not None and rem <= 0:
                return self.finish(st, "failed", "timeout: the run stopped at its wall-clock limit; "
                                   "run again to resume", failure="timeout")
            name = f"seg_{st['segment'] + 1:04d}"
            ctl = self.control(st, name)
            res = self.engine.run_segment(script, ctl, self.dir, self.log, rem, self.progress)
            if not res.ok and res.failure == "startup":
                tries = [r for r in st.get("retries", []) if r["segment"] == name]
                if len(tries) < MAX_STARTUP_RETRIES:
                    # Not the input's fault (e.g. MPI start-up): the same segment again, same checkpoint.
                    st.setdefault("retries", []).append({"segment": name, "t": st["t"], "message": res.message})
                    self.save_state(st)
                    continue
                res.message += f" (tried {len(tries) + 1} times)"
            if not res.ok:
                return self.finish(st, "failed", f"{res.failure}: {res.message} (log: {self.log})",
                                   failure=res.failure)
            s = res.status
            if int(s.get("steps", 0)) == 0:
                # A segment that advances nothing would loop forever; classify it instead.
                return self.finish(st, "failed", f"the engine made no progress in segment {name} at t = {st['t']:.4g} "
                                   f"(log: {self.log})", failure="crash")
            prev = {k: st[k] for k in ("segment", "checkpoint", "checkpoint_sha256", "t", "iter", "phase",
                                       "snapshot_index", "t_tilt", "t_steady", "t_avg0", "verdict")}
            prev["avg_i0"] = chunks.window_start(st, self.dir)
            prev["order"] = list(st.get("order", []))  # a fall-back must not keep later checks
            prev["segments"] = list(st["segments"])
            st["history"] = (st["history"] + [prev])[-2:] if st["checkpoint"] else st["history"]
            st["segment"] += 1
            st["segments"].append({"name": name, "phase": st["phase"], "t_end": s["t"], "steps": s["steps"],
                                   "wall_s": s["wall_s"], "steps_per_s": s["steps_per_s"],
                                   "threads": self.engine.threads})
            st["checkpoint"] = f"checkpoints/{Path(ctl['save']).name}"
            st["checkpoint_sha256"] = _sha256(Path(ctl["save"]))
            st.update(t=s["t"], iter=s["iter"], steps=st["steps"] + s["steps"], wall_s=st["wall_s"] + s["wall_s"],
                      snapshot_index=s.get("snapshot_index", st["snapshot_index"]), reset_contacts=False,
                      engine_version=s.get("engine_version") or s.get("yade_version", ""))
            self.write_energy(st)
            if not self.check_order(st, ctl):
                self.advance(st, s)
            self.save_state(st)
        return self.finish(st, st["final_status"], st["final_message"])

    def advance(self, st: dict, s: dict) -> None:
        fid = self.fid
        if st["phase"] == "settle":
            if s.get("stop") == "ke_below" or st["t"] >= fid.settle_t_max - self.t_eps:
                st["phase"], st["t_tilt"] = "flow", st["t"]
        elif st["phase"] == "flow":
            tf = st["t"] - st["t_tilt"]
            if tf >= max(fid.flow_t_min, fid.steady_window) - self.t_eps:
                e = self.energy(st)
                sel = e["t"] > st["t_tilt"]
                v = steady.steady_verdict(e["t"][sel], {"KE": e["KE"][sel], "h": e["h"][sel]},
                                          fid.steady_window, fid.steady_tol)
                st["verdict"] = dict(v.to_dict(), t=st["t"])
                if v.steady:
                    st.update(phase="average", t_steady=tf, t_avg0=st["t"], avg_i0=st["snapshot_index"])
                elif tf >= fid.flow_t_max - self.t_eps:
                    st.update(phase="average", t_steady=None, t_avg0=st["t"], avg_i0=st["snapshot_index"])
        elif st["phase"] == "average":
            ta = st["t"] - st["t_avg0"]
            steady_ok = bool(st["verdict"] and st["verdict"].get("steady"))
            stats = self.core_stats(st)
            st["core"] = stats
            if st.get("base_gap") is None:
                st["base_gap"] = self.base_gap(st)
            if ta >= fid.avg_t_min - self.t_eps:
                conv = stats.get("max_core_relse", math.inf) <= fid.avg_tol
                if not steady_ok:
                    st.update(phase="done", final_status="not_steady",
                              final_message=f"no steady state within {fid.flow_t_max:g} (d/g)^1/2 of flow "
                              f"({st['verdict']['reason'] if st['verdict'] else ''}); recorded {ta:.3g} "
                              "(d/g)^1/2 of snapshots anyway")
                elif (conv or ta >= fid.avg_t_max - self.t_eps) and not self.restart_average_if_drifting(st):
                    why = (f"core profiles converged (max relative SE {stats['max_core_relse']:.3g} <= {fid.avg_tol:g})"
                           if conv else f"capped, not converged: averaging stopped at the time cap {fid.avg_t_max:g} "
                           f"with max relative SE {stats.get('max_core_relse', math.inf):.3g} > {fid.avg_tol:g}")
                    st.update(phase="done", final_status="ok", converged=bool(conv),
                              final_message=f"steady after {st['t_steady']:.3g} (d/g)^1/2 ({st['verdict']['reason']}); "
                              f"{why}; {self.window_summary(st)}")

    def check_window(self, st: dict) -> dict:
        """`harness.dem.steady.window_verdict` of KE and h over the averaging window [t_avg0, t]
        at the level's ``steady_tol``; kept in the state (``avg_window``) and the provenance."""
        e = self.energy(st)
        sel = e["t"] >= st["t_avg0"] - self.t_eps
        st["avg_window"] = steady.window_verdict(e["t"][sel], {"KE": e["KE"][sel], "h": e["h"][sel]},
                                                 self.fid.steady_tol)
        return st["avg_window"]

    def restart_average_if_drifting(self, st: dict) -> bool:
        """The averaging window is tested as a whole before the run ends (`check_window`): a flow
        that passed its steady test while still relaxing slowly drifts through its average. The
        first time the window is ``drifting``, averaging starts again here (its snapshots and
        partial averages are deleted; recorded in ``avg_restarts`` with the window's verdict) and
        True is returned; a second drifting window ends the run with the verdict in its message
        (at most `MAX_DRIFT_RESTARTS`: a flow that keeps drifting is reported, not averaged forever)."""
        w = self.check_window(st)
        n = sum(1 for r in st.get("avg_restarts", []) if r.get("reason") == "drift")
        if w["verdict"] != "drifting" or n >= MAX_DRIFT_RESTARTS:
            return False
        for f in chunks.snapshot_files(self.dir).values():
            f.unlink()
        chunks.drop(self.dir, lambda c: False)
        st.setdefault("avg_restarts", []).append({"t": st["t"], "reason": "drift", "t_avg0_was": st["t_avg0"],
                                                  "window": w})
        st.update(t_avg0=st["t"], avg_i0=st["snapshot_index"], core={})
        return True

    def window_summary(self, st: dict) -> str:
        """The averaging window's verdict for the final message, with any drift restart before it."""
        w = st.get("avg_window") or self.check_window(st)
        out = f"averaging window {w['verdict'] or 'not tested'} ({w['reason']})"
        for r in st.get("avg_restarts", []):
            if r.get("reason") == "drift":
                out += (f"; averaging restarted at t = {r['t']:.1f} (the window from t = {r['t_avg0_was']:.1f} "
                        f"drifted: {r['window']['reason']})")
        return out

    def end_on_request(self, st: dict) -> bool:
        """End the averaging now, as ``ok``, when `request_finish` asked for it and the run may stop: the
        flow passed its steady test and averaged at least ``avg_t_min``. The message says it ended on
        request and what it reached (max core relative s.e. against the level's tolerance); the request
        is kept in the provenance. Otherwise the request waits (a flow not yet steady is never cut short)."""
        req = read_finish_request(self.dir)
        if req is None or st["phase"] != "average" or not (st.get("verdict") or {}).get("steady"):
            return False
        fid = self.fid
        ta = st["t"] - st["t_avg0"]
        if ta < fid.avg_t_min - self.t_eps:
            return False
        stats = st.get("core") or self.core_stats(st)
        st["core"] = stats
        self.check_window(st)
        why = f" (reason given: {req['reason']})" if req.get("reason") else ""
        st.update(phase="done", final_status="ok", finish_request=req,
                  converged=bool(stats.get("max_core_relse", math.inf) <= fid.avg_tol),
                  final_message=f"steady after {st['t_steady']:.3g} (d/g)^1/2 ({st['verdict']['reason']}); "
                  f"averaging ended on request after {ta:.4g} of its cap {fid.avg_t_max:g} (d/g)^1/2, with max "
                  f"relative SE {stats.get('max_core_relse', math.inf):.3g} (tolerance {fid.avg_tol:g}){why}; "
                  f"{self.window_summary(st)}")
        return True

    def check_order(self, st: dict, ctl: dict) -> bool:
        """Record the layering of the segment's end state; end the run as ``ordered`` (and return
        True) once `order.ordered_since` says so (consecutive ordered checks over a time span)."""
        path = Path(ctl["end_z"]) if ctl.get("end_z") else None
        if path is None or not path.exists():
            return False
        try:
            lay = order.layering(np.load(path), base_top=order.base_top(self.eff.n_base))
        except (ValueError, OSError):
            return False
        finally:
            path.unlink(missing_ok=True)
        st.setdefault("order", []).append(dict(lay.to_dict(), t=st["t"]))
        t_ord = order.ordered_since(st["order"])
        if self.past_ordering > 0:
            return self.watch_past_ordering(st, t_ord)
        if t_ord is None:
            return False
        last = st["order"][-1]
        st.update(phase="done", final_status="ordered", t_ordered=t_ord,
                  final_message=f"the flow crystallized into sliding layers: layering order psi_z = {last['psi']:.2f} "
                  f">= {order.ORDERED_PSI} (layer spacing {last['spacing']:.3f} d) at every check since t = {t_ord:.4g} "
                  f"(d/g)^1/2; stopped, not averaged (a disordered-flow theory does not describe this state)")
        return True

    def watch_past_ordering(self, st: dict, t_ord: float | None) -> bool:
        """With ``past_ordering``: at the first ordering switch to the ``watch`` phase (no steady
        test, no averaging) and keep flowing until ``past_ordering`` after it; then end the run
        ``ordered`` with the episodes since the first ordering (`order.intermittency`). Returns
        whether the lifecycle's usual advance is to be skipped."""
        if st.get("t_first_ordered") is None:
            if t_ord is None:
                return False
            st.update(phase="watch", t_first_ordered=t_ord)
            self.notes.append(f"ordered from t = {t_ord:.4g} (d/g)^1/2; watched for {self.past_ordering:g} more")
        if st["t"] < st["t_first_ordered"] + self.past_ordering - self.t_eps:
            return True
        stats = order.intermittency(st["order"], since=st["t_first_ordered"])
        frac = stats["fraction_ordered"]
        st.update(phase="done", final_status="ordered", t_ordered=st["t_first_ordered"], intermittency=stats,
                  final_message=(f"the flow crystallized into sliding layers from t = {st['t_first_ordered']:.4g} "
                                 f"(d/g)^1/2 and was watched for {self.past_ordering:g} (d/g)^1/2 more: ordered "
                                 f"{100 * frac:.0f} % of that time, {len(stats['ordered_episodes'])} ordered and "
                                 f"{len(stats['disordered_episodes'])} disordered episode(s); "
                                 + ("it melted again" if stats["melted_again"] else "it did not melt again")
                                 + "; not averaged"))
        return True

    def window(self, st: dict) -> tuple[list, list[Path]]:
        """(chunks, snapshot files) of the averaging window (`harness.dem.chunks.window`)."""
        return chunks.window(self.dir, st)

    def core_stats(self, st: dict) -> dict:
        parts, snaps = self.window(st)
        n = sum(c.n for c in parts) + len(snaps)
        if n < 4:
            return {"n_snapshots": n, "max_core_relse": math.inf}
        stats = [c.slab() for c in parts] + ([profiles.slab_stats(snaps)] if snaps else [])
        a = profiles.summarize(profiles.combine(stats))
        return {k: a[k] for k in ("n_snapshots", "h", "nu_core", "u_core", "T_core", "u_b", "nu_core_relse",
                                  "u_core_relse", "T_core_relse", "max_core_relse", "T_about") if k in a}

    def base_gap(self, st: dict) -> float | None:
        """Measured mean edge gap of the generated glued layer (first snapshot), for the report."""
        snaps = self.window(st)[1]
        if not snaps or self.eff.n_base < 3:
            return None
        try:
            return profiles.base_edge_gap(profiles.load_snapshot(snaps[0]))
        except Exception:  # noqa: BLE001 - a diagnostic must not sink a run
            return None

    # ------------------------------------------------------------ results
    def segments_with_threads(self, st: dict) -> list[dict]:
        """The state's segment records, each with the threads (YADE) or ranks (LAMMPS) it ran with:
        recorded since that field existed, read back from the run log's commands before."""
        logged = logged_threads(self.log) if any("threads" not in s for s in st["segments"]) else {}
        return [s if "threads" in s else {**s, "threads": logged.get(s["name"])} for s in st["segments"]]

    @staticmethod
    def last_layering(st: dict) -> dict:
        if not st.get("order"):
            return {}
        d = dict(st["order"][-1])
        if st.get("t_ordered") is not None:
            d["t_ordered"] = st["t_ordered"]
        return d

    def finish(self, st: dict, status: str, message: str, failure: str | None = None) -> RunResult:
        parts, snaps = self.window(st)
        n_snap = sum(c.n for c in parts) + len(snaps)
        if self.notes:
            message = message + " [" + "; ".join(self.notes) + "]"
        t_avg = (st["t"] - st["t_avg0"]) if st.get("t_avg0") is not None else None
        res = RunResult(status=status, result_dir=str(self.dir), steps=int(st["steps"]),
                        wall_s=float(st["wall_s"]), steps_per_s=st["steps"] / st["wall_s"] if st["wall_s"] else 0.0,
                        t_steady=st.get("t_steady"), t_averaged=t_avg, message=message, scenario=self.sc.id,
                        fidelity=self.fid.name, failure=failure, n_snapshots=n_snap, core=slab_labelled(st.get("core", {})),
                        layering=self.last_layering(st), converged=st.get("converged"))
        prov = {
            "scenario": self.sc.id,
            "scenario_file": self.sc.source,
            "scenario_sha256": self.sc.digest(),
            "effective_scenario": self.eff.to_dict(),
            "effective_scenario_sha256": self.eff.digest(),
            "effects": self.eff.effects(),
            "fidelity": self.fid.to_dict(),
            "contact": self.contact.to_dict(),
            "code_version": code_version(),
            "script_sha256": getattr(self, "script_sha", None),
            "engine": self.engine.name,
            "engine_version": st.get("engine_version") or "",
            "engine_threads": self.engine.threads,
            "seeds": {"scenario": self.eff.seed},
            "steps": st["steps"], "wall_s": st["wall_s"], "t_end": st["t"], "iter_end": st.get("iter"),
            "t_tilt": st.get("t_tilt"),
            "t_steady": st.get("t_steady"), "t_averaged": t_avg,
            "steady_state": st.get("verdict"),
            "core": slab_labelled(st.get("core") or {}),
            "layering": st.get("order", []), "t_ordered": st.get("t_ordered"),
            "past_ordering": self.past_ordering, "t_first_ordered": st.get("t_first_ordered"),
            "intermittency": st.get("intermittency"),
            "segments": self.segments_with_threads(st), "resumes": st.get("resumes", 0), "avg_restarts": st.get("avg_restarts", []),
            "avg_window": st.get("avg_window"), "segment_retries": st.get("retries", []),
            "recovered_from_corrupt": st.get("recovered", []), "start_from": st.get("start_from"),
            "status": status, "message": message, "failure": failure,
            "finish_request": st.get("finish_request"),
            "host": platform.node(), "python": sys.version.split()[0],
            "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        }
        prov["chain_steps"], prov["chain_wall_s"] = cost.chain_cost(st["steps"], st["wall_s"], st.get("start_from"),
                                                                    self.sc.id, self.fid.name, self.engine.name)
        prov["averaging_parts"] = {"chunks": [[c.i0, c.i1] for c in parts], "snapshots": len(snaps)}
        prov["base_mean_edge_gap_delaunay"] = st.get("base_gap") if st.get("base_gap") is not None \
            else self.base_gap(st)
        prov["base_edge_gap_scenario"] = self.eff.edge_gap
        _write_json(self.dir / "provenance.json", prov)
        _write_json(self.dir / "status.json", res.to_dict())
        return res
