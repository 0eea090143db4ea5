"""DEM stage of ``harness validate``: the coarse-grained profiles of one scenario's DEM run.

Where the profiles come from, in order (units d = ρ_p = g = 1):

1. a run just made or found under ``--dem-root`` (``<root>/<engine>/<scenario>/<fidelity>/``),
   coarse-grained once and cached in the stage cache, keyed by the run's provenance and the CG
   code (`validation.dataset.entry_key`);
2. the committed data set ``validation/results/dem_<fidelity>/<engine>/<scenario>/``
   (`validation.dataset`), verified by its manifest — no engine is started;
3. otherwise the scene is "not yet computed": DEM is run only when asked (``--simulate-missing``
   for scenes without data, ``--resimulate``/``--force`` for every selected scene), after
   printing the predicted cost; the runs print their own live progress (phase, t, steps/s, ETA).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from harness.dem import regions
from harness.dem.cost import format_seconds

from . import compare, dataset
from .cache import Cache, write_manifest
from .config import ValidateConfig

#: Height of the base values u_b, Q_b (top of the base spheres, eqs. 39–40).
Z_B = regions.Z_B


def stage_name(cfg: ValidateConfig) -> str:
    return f"dem_{cfg.engine}_{cfg.fidelity}"


def local_run_dir(sc, cfg: ValidateConfig) -> Path:
    from harness.dem import result_dir

    return Path(result_dir(sc.id, cfg.fidelity, cfg.dem_root, cfg.engine))


def _local_provenance(sc, cfg: ValidateConfig) -> dict[str, Any] | None:
    try:
        return json.loads((local_run_dir(sc, cfg) / "provenance.json").read_text())
    except (OSError, ValueError):
        return None


def _core(p: pd.DataFrame, col: str, h: float) -> tuple[float, float]:
    """Core mean of ``col`` and its standard error (the largest s.e. in the core: neighbouring
    points are correlated through the kernel, so this is the conservative choice)."""
    z = p["z"].to_numpy()
    m = compare.region_masks(z, Z_B, h)["core"]
    if col not in p or not m.any():
        return float("nan"), float("nan")
    v = p[col].to_numpy()[m]
    se = p[f"{col}_se"].to_numpy()[m] if f"{col}_se" in p else np.full_like(v, np.nan)
    return float(np.nanmean(v)), float(np.nanmax(se)) if np.isfinite(se).any() else float("nan")


def _at(p: pd.DataFrame, col: str, z0: float) -> tuple[float, float]:
    if col not in p:
        return float("nan"), float("nan")
    z = p["z"].to_numpy()
    se = float(np.interp(z0, z, p[f"{col}_se"])) if f"{col}_se" in p else float("nan")
    return float(np.interp(z0, z, p[col])), se


def dem_numbers(profiles: dict[str, pd.DataFrame], theta_deg: float | None = None) -> dict[str, Any]:
    """Scalars the report needs from the CG profiles, each with its standard error (``*_se``):
    u_b, Q_b of the w = 1 profile at z = 1.5 d; h; core ν, T, u; core T at each CG width; u at
    the surface; with ``theta_deg``, the sharp-interface base values (``*_sharp`` and
    ``base_sharp``, `harness.boundary_values`)."""
    p = profiles["w1"]
    h = compare.free_surface(p["z"].to_numpy(), p["nu"].to_numpy())
    out: dict[str, Any] = {"h": h}
    out["u_b"], out["u_b_se"] = _at(p, "vx", Z_B)
    out["Q_b"], out["Q_b_se"] = _at(p, "Qz", Z_B)
    for name, col in (("nu_core", "nu"), ("T_core", "T"), ("u_core", "vx")):
        out[name], out[f"{name}_se"] = _core(p, col, h)
    out["u_top"] = float(np.interp(h, p["z"], p["vx"])) if math.isfinite(h) else float("nan")
    out["T_core_w1_corrected"] = out["T_core"]
    if "w1_raw" in profiles:
        out["T_core_w1"] = _core(profiles["w1_raw"], "T", h)[0]
    if "w01" in profiles:
        out["T_core_w01"] = _core(profiles["w01"], "T", h)[0]
    if theta_deg is not None:  # the sharp-interface base values (harness.boundary_values)
        from harness.boundary_values import base_values as sharp

        b = sharp(profiles, theta_deg, Z_B)
        out["base_sharp"] = b
        for k in ("u_b", "Q_b", "T_b", "s_b", "szz_b", "D_b", "slip_work", "u_b_work", "Q_b_base"):
            out[f"{k}_sharp"], out[f"{k}_sharp_se"] = b.get(k, float("nan")), b.get(f"{k}_se", float("nan"))
    return out


RUN_FIELDS = ("status", "message", "result_dir", "steps", "wall_s", "steps_per_s", "t_steady", "t_averaged")


def _from_status(status: dict[str, Any], prov: dict[str, Any]) -> dict[str, Any]:
    out = {k: status.get(k) for k in RUN_FIELDS}
    eff = prov.get("effective_scenario") or {}
    out["n_flowing"] = eff.get("n_flowing")
    out["t_end"] = prov.get("t_end")
    if out["n_flowing"] and out["steps"]:
        out["particle_steps"] = float(out["n_flowing"]) * float(out["steps"])
    # with the runs it continues (same scenario, level, engine: `harness.dem.cost.chain_cost`)
    out["wall_s_chain"] = prov.get("chain_wall_s", out["wall_s"])
    chain = prov.get("chain_steps", out["steps"])
    out["particle_steps_chain"] = float(out["n_flowing"]) * float(chain) if out["n_flowing"] and chain else None
    return out


def _with_profiles(out: dict[str, Any], profiles: dict[str, pd.DataFrame]) -> dict[str, Any]:
    out["profiles"] = profiles
    out["profile"] = profiles.get("w1")
    return out


def committed(sc, cfg: ValidateConfig) -> dict[str, Any] | None:
    """The committed entry of ``sc`` at the sweep's fidelity and engine, as a DEM stage result."""
    e, why = dataset.entry_of(cfg.results_root, cfg.fidelity, cfg.engine, sc)
    if e is None:
        return None if why is None else {"status": "not_run", "profile": None, "profiles": {}, "message": why}
    out = {**_from_status(e.status, e.provenance), "source": "committed", "entry": str(e.path),
           "cg_code": e.cg_code, "cached": True}
    if e.cg_code and e.cg_code != dataset.cg_code():  # profiles stay valid evidence; say which CG made them
        out["source"] = "committed (coarse-grained by an earlier CG version)"
    if e.legacy or "w1" not in e.profiles:
        out["profile_note"] = ("committed entry without profiles: the flow crystallized, not averaged"
                               if e.status.get("status") == "ordered" else
                               "committed entry without profiles (legacy layout)")
        return _with_profiles(out, {})
    out.update(dem_numbers(e.profiles, float(sc.theta) if hasattr(sc, "theta") else None))
    plane = e.path / dataset.BASE_PLANE_FILE
    if plane.exists():  # glued and trapped spheres of the base plane (`harness.dem.base_plane`)
        out["base_plane"] = json.loads(plane.read_text())
    out["energy_csv"] = str(e.path / "energy.csv") if (e.path / "energy.csv").exists() else None
    return _with_profiles(out, e.profiles)


def has_data(cache: Cache, sc, cfg: ValidateConfig) -> bool:
    """Whether the DEM of ``sc`` needs no engine: a cached local CG, a local run, or a committed entry."""
    prov = _local_provenance(sc, cfg)
    if prov is not None:
        return True
    return dataset.entry_of(cfg.results_root, cfg.fidelity, cfg.engine, sc)[0] is not None


def dem_stage(cache: Cache, sc, cfg: ValidateConfig, run: dict[str, Any] | None = None,
              cache_only: bool = False) -> dict[str, Any]:
    """Cached DEM result of a scenario: run status, cost, CG profiles and derived numbers."""
    stage = stage_name(cfg)
    prov = _local_provenance(sc, cfg)
    if prov is not None:
        rdir = local_run_dir(sc, cfg)
        parts, snaps = dataset.window(rdir)
        cg = dataset.combined_cg_code(parts, bool(snaps))  # partial averages keep the CG that made them
        key = dataset.entry_key(prov, cg)
        hit = None if (cfg.force and run is not None) else cache.get(sc.id, stage, key)
        if hit is not None:
            profiles = dataset.read_profiles(cache.dir(sc.id, stage))
            return _with_profiles({**hit["payload"], "cached": True}, profiles)
        if not cache_only:
            status = run or json.loads((local_run_dir(sc, cfg) / "status.json").read_text())
            out = {**_from_status(status, prov), "source": "local run", "result_dir": str(rdir), "cg_code": cg}
            if cg != dataset.cg_code():
                out["source"] = "local run (partly coarse-grained by an earlier CG version)"
            profiles = {}
            if out["status"] in ("ok", "not_steady"):
                eff = prov.get("effective_scenario") or {}
                profiles = dataset.coarse_grain_run(rdir, bool(sc.sidewalls),
                                                        float(eff.get("lz", getattr(sc, "lz", 60.0))))
                out.update(dem_numbers(profiles, float(sc.theta)))
            d = cache.dir(sc.id, stage)
            (d / "manifest.json").unlink(missing_ok=True)  # invalidate first, as Cache.put does
            d.mkdir(parents=True, exist_ok=True)
            names = dataset.write_profiles(d, profiles) if profiles else []
            write_manifest(d, key, out, names)
            return _with_profiles({**out, "cached": False}, profiles)
    if run is not None and run.get("status") in ("skipped", "failed", "not_run", "invalid_input"):
        return {**{k: run.get(k) for k in RUN_FIELDS}, "profile": None, "profiles": {}}
    c = committed(sc, cfg)
    if c is not None:
        return c
    return {"status": "not_run", "profile": None, "profiles": {},
            "message": f"not yet computed: no DEM data at {cfg.fidelity}/{cfg.engine} (committed or local)"}


# ---------------------------------------------------------------- cost prediction and runs
def particles_at_level(sc, fidelity: str) -> int | None:
    """Flowing spheres the DEM runs for ``sc`` at ``fidelity``."""
    from harness.dem import fidelity as fid

    return int(fid.get(fidelity).apply(sc).n_flowing)


def predicted_cost(sc, cfg: ValidateConfig) -> dict[str, Any]:
    """Predicted cost of one DEM run (`harness.dem.predict_cost`, from committed measured rates)."""
    from harness.dem import predict_cost

    try:
        return dict(predict_cost(sc, cfg.fidelity, cfg.engine))
    except Exception as exc:  # noqa: BLE001 - a prediction must never stop a sweep
        return {"seconds": None, "basis": f"predict_cost failed: {exc}"}


def run_dem_all(scenarios: list, cfg: ValidateConfig, cache: Cache) -> dict[str, dict[str, Any]]:
    """Run the DEM of the scenes that need it and are asked for; returns {id: run result}.

    A scene needs a run when it has no data (`has_data`) and ``simulate_missing`` is set, or
    always with ``resimulate``/``force``. Scenes over ``max_particles`` are skipped (a machine
    limit, not a result). The predicted cost of each run and the total are printed first.
    """
    runs: dict[str, dict[str, Any]] = {}
    rerun = cfg.resimulate or cfg.force
    todo, missing = [], []
    for sc in scenarios:
        if rerun or (not has_data(cache, sc, cfg) and cfg.simulate_missing):
            todo.append(sc)
        elif not has_data(cache, sc, cfg):
            missing.append(sc)
    if missing:
        tot = [predicted_cost(sc, cfg).get("seconds") for sc in missing]
        known = [t for t in tot if t]
        cfg.log(f"DEM ({cfg.engine}, {cfg.fidelity}): {len(missing)} scene(s) without data are left 'not yet computed' "
                f"(predicted {format_seconds(sum(known)) if known else 'unknown'} of one core in all); "
                "--simulate-missing runs them")
    fits = []
    for sc in todo:
        n = particles_at_level(sc, cfg.fidelity)
        if n is not None and n > cfg.max_particles:
            runs[sc.id] = {"status": "skipped", "message": (
                f"{n} flowing spheres at fidelity {cfg.fidelity!r} exceed --max-particles {cfg.max_particles} on this "
                "machine; run it at a level that fits, or on a cluster with --scheduler")}
            cfg.log(f"  {sc.id} DEM: skipped ({n} spheres)")
        else:
            fits.append(sc)
    if not fits:
        return runs
    preds = {sc.id: predicted_cost(sc, cfg) for sc in fits}
    for sc in fits:
        p = preds[sc.id]
        cfg.log(f"  {sc.id} DEM predicted: {format_seconds(p.get('seconds'))} ({p.get('basis')})")
    secs = [p.get("seconds") for p in preds.values()]
    total = sum(s for s in secs if s) / max(1, min(cfg.jobs, len(fits)))
    cfg.log(f"DEM ({cfg.engine}, {cfg.fidelity}): {len(fits)} scenario(s) to run, jobs={cfg.jobs}, predicted wall "
            f"{format_seconds(total) if any(secs) else 'unknown'}; progress lines follow")
    from harness.dem import executor

    tasks = [executor.RunTask(sc, cfg.fidelity, root=str(cfg.dem_root), engine=cfg.engine, progress=True) for sc in fits]
    try:
        results = executor.map_scenarios(tasks, jobs=cfg.jobs, scheduler=cfg.scheduler)
    except Exception as exc:  # the executor itself failing is one classified failure per task
        results = [{"status": "failed", "message": f"executor: {exc}"} for _ in tasks]
    for sc, r in zip(fits, results):
        runs[sc.id] = r if isinstance(r, dict) else dict(r.to_dict() if hasattr(r, "to_dict") else vars(r))
        cfg.log(f"  {sc.id} DEM: {runs[sc.id].get('status')} {str(runs[sc.id].get('message', ''))[:100]}")
    return runs
