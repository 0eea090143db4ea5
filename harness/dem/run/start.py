"""Adopting a start: a run that begins from another run's end state instead of from rest.

Units d = ρ_p = g = 1 (times in (d/g)^½). The start (``start_from``) is a finished run of the
same particles and tile — a longer level, or a neighbouring angle (as the paper did by raising
θ) — named as ``(scenario_id, fidelity)`` under the same root, or a directory: a run directory
or a committed data-set entry (`committed_state`). Its checkpoint is copied (same engine) or its
end state exported and imported (another engine: the same particles, the contacts' shear history
starts afresh); the run then starts in the flow phase at the start's time, with the start's
cost recorded for the chain's total (`harness.dem.cost.start_cost`).

A start may also be a prepared state (`StateStart`: an ``.npz`` as `Engine.export_state`
writes it), e.g. a packing built from a continuum solution (`harness.dem.continuum_start`); the
engine imports it and the run starts in the flow phase at the state's time.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from continuum.fileio import json_clean

from .. import cost
from .rundir import CHECKPOINTS, result_dir, sha256
from .spec import RunSpec
from .state import RunState

#: Statuses of a run whose end state may start another run (a flow state, steady or not).
START_STATUSES = ("ok", "not_steady")


def committed_state(entry: Path, prov: dict, suffix: str) -> dict:
    """The end state of a committed data-set entry (``validation.dataset``: provenance.json,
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


def adopt_start(spec: RunSpec, run_dir: Path, st: RunState, start_from, *, root: str | os.PathLike,
                start_engine) -> str | None:
    """Make the fresh state ``st`` start from ``start_from`` (the run of engine ``start_engine``):
    its checkpoint copied, or its end state exported and imported, the phase set to flow at the
    start's time. Returns why the start was refused (not finished, ordered without
    ``past_ordering``, other particles or walls, a corrupted checkpoint, ...), or None."""
    engine, eff = spec.engine, spec.eff
    ckdir = Path(run_dir) / CHECKPOINTS
    if isinstance(start_from, (str, os.PathLike)):
        src = Path(start_from)
    else:
        src = result_dir(*start_from, root, start_engine.name)
    if start_engine.name != engine.name and not engine.imports_state:
        return f"start_from {start_engine.name} {src}: the {engine.name} engine cannot import a state"
    try:
        prov = json.loads((src / "provenance.json").read_text())
    except (OSError, json.JSONDecodeError):
        return f"start_from {src}: no finished run there (no readable provenance.json)"
    sid, fname = prov.get("scenario"), (prov.get("fidelity") or {}).get("name")
    if prov.get("engine", start_engine.name) != start_engine.name:
        return (f"start_from {src}: a {prov.get('engine')} run, not {start_engine.name} (name its engine: "
                f"--from-engine {prov.get('engine')})")
    if prov.get("status") == "ordered" and not spec.past_ordering > 0:
        return (f"start_from {sid}/{fname}: that run crystallized into sliding layers (status ordered); a "
                "continuation would start from its layered state: start from rest or from a disordered run")
    if prov.get("status") not in START_STATUSES + (("ordered",) if spec.past_ordering > 0 else ()):
        return (f"start_from {sid}/{fname}: its status is {prov.get('status')!r}; only a finished run "
                f"({' or '.join(START_STATUSES)}) is a start")
    try:
        sst = json.loads((src / "state.json").read_text()) if (src / "state.json").exists() else \
            committed_state(src, prov, start_engine.checkpoint_suffix)
    except (OSError, ValueError) as exc:
        return f"start_from {sid}/{fname}: no end state at {src} ({exc})"
    o = prov.get("effective_scenario", {})
    for k in ("n_flowing", "n_base", "lx", "ly", "sidewalls", "mu"):
        if o.get(k) != getattr(eff, k):
            return f"start_from {sid}/{fname}: incompatible ({k} = {o.get(k)} here {getattr(eff, k)})"
    ck = src / sst["checkpoint"]
    if not ck.exists() or sha256(ck) != sst["checkpoint_sha256"]:
        return f"start_from {sid}/{fname}: its checkpoint is missing or corrupted"
    ckdir.mkdir(parents=True, exist_ok=True)
    origin = {"scenario": sid, "fidelity": fname, "t": sst["t"], **cost.start_cost(prov)}
    if start_engine.name != engine.name:
        dst = ckdir / "import_state.npz"
        try:
            clock = start_engine.export_state(ck, dst, Path(run_dir) / "export_work")
        except (NotImplementedError, ValueError, OSError, subprocess.SubprocessError) as exc:
            return f"start_from {start_engine.name} {sid}/{fname}: {exc}"
        finally:
            shutil.rmtree(Path(run_dir) / "export_work", ignore_errors=True)
        st.update(phase="flow", import_state=f"{CHECKPOINTS}/{dst.name}", import_sha256=sha256(dst),
                  t=clock["t"], iter=clock["step"], t_tilt=clock["t"],
                  start_from=dict(origin, engine=start_engine.name))
        return None
    dst = ckdir / f"ckpt_0000{engine.checkpoint_suffix}"
    shutil.copyfile(ck, dst)
    st.update(phase="flow", checkpoint=f"{CHECKPOINTS}/{dst.name}", checkpoint_sha256=sha256(dst),
              t=sst["t"], iter=sst["iter"], t_tilt=sst["t"],
              reset_contacts=prov.get("contact") != json_clean(spec.contact.to_dict()),
              start_from=origin)
    return None


@dataclass(frozen=True)
class StateStart:
    """A start from a prepared state: ``path`` to an ``.npz`` (``pos``, ``vel``, ``omega``,
    ``fixed``, base first, snapshot frame; optional ``time``, ``step``) and ``origin``, what it is
    (recorded as the provenance's ``start_from``, e.g. ``{"continuum": "bvp", "top": ...}``)."""

    path: str
    origin: dict = field(default_factory=dict)


def adopt_state(spec: RunSpec, run_dir: Path, st: RunState, start: StateStart) -> str | None:
    """Make the fresh state ``st`` start from the prepared state ``start``: copied into the run's
    checkpoints, to be imported by the engine's first segment, the phase set to flow at the
    state's time. Returns why it was refused (an engine that cannot import, other particle
    numbers, an unreadable file), or None."""
    engine, eff = spec.engine, spec.eff
    if not engine.imports_state:
        return f"the {engine.name} engine cannot import a prepared state"
    try:
        with np.load(start.path) as d:
            fixed = np.asarray(d["fixed"]).astype(bool)
            t0 = float(d["time"]) if "time" in d else 0.0
            step0 = int(d["step"]) if "step" in d else 0
            shapes_ok = d["pos"].shape == d["vel"].shape == (fixed.size, 3)
    except (OSError, KeyError, ValueError) as exc:
        return f"start state {start.path}: unreadable ({exc})"
    if not shapes_ok or int(fixed.sum()) != eff.n_base or int((~fixed).sum()) != eff.n_flowing:
        return (f"start state {start.path}: {int(fixed.sum())} glued and {int((~fixed).sum())} flowing spheres; "
                f"this scene has {eff.n_base} and {eff.n_flowing}")
    ckdir = Path(run_dir) / CHECKPOINTS
    ckdir.mkdir(parents=True, exist_ok=True)
    dst = ckdir / "import_state.npz"
    shutil.copyfile(start.path, dst)
    st.update(phase="flow", import_state=f"{CHECKPOINTS}/{dst.name}", import_sha256=sha256(dst), t=t0, iter=step0,
              t_tilt=t0, start_from=json_clean(dict(start.origin, t=t0)))
    return None
