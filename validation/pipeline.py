"""`harness validate`: every route on every scenario, cached stage by stage, then the report.

Data flow (one way): scenario → DEM run (engine script, snapshots) → coarse-grained profiles →
continuum routes (algebraic, BVP, FiPy) → comparisons → figures, claims table → report.

Every stage result is stored in a `validation.cache.Cache` entry keyed by its inputs and by
a hash of the code that produced it, written atomically with its manifest last: a killed sweep
resumes where it stopped, a finished stage is never redone, a corrupted or stale entry is
recomputed. A stage that raises is recorded as "failed" with its message; the others go on.
"""

from __future__ import annotations

import json
import math
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
import pandas as pd

from continuum import routes as route_registry
from continuum.model import EKTModel
from continuum.result import PROFILE_COLUMNS, SolveResult

from . import compare
from .cache import Cache, code_hash, stage_key

CONTINUUM_CODE = ("continuum",)
CG_CODE = ("harness/coarse_grain.py", "harness/cg", "harness/snapshot.py")
#: The paper's DEM-measured base values for e_n = 0.7, θ = 26° (Fig. 8).
PAPER_MEASURED_BASE = {"u_b": 2.26, "Q_b": -0.13}


@dataclass
class ValidateConfig:
    """Options of one ``harness validate`` sweep."""

    fidelity: str = "quick"
    routes: tuple[str, ...] = ("algebraic", "bvp", "fipy")
    jobs: int = 2
    scheduler: str | None = None
    force: bool = False
    dem: bool = True
    engine: str = "yade"
    existence: bool = True
    cost: bool = True
    out: Path = Path("report")
    cache_root: Path = Path("runs/validate")
    dem_root: Path = Path("runs")
    max_particles: int = 4000
    existence_time_limit_s: float = 900.0
    route_options: dict[str, dict[str, Any]] = field(default_factory=lambda: {"bvp": {}, "fipy": {}, "algebraic": {}})
    existence_en: tuple[float, ...] = (0.5, 0.6, 0.7)
    log: Callable[[str], None] = lambda msg: print(msg, file=sys.stderr, flush=True)

    @property
    def engines(self) -> tuple[str, ...]:
        """DEM engines of this sweep: ``engine``, or YADE and LAMMPS for "both" (YADE first: the default)."""
        return ("yade", "lammps") if self.engine == "both" else (self.engine,)

    def for_engine(self, engine: str) -> "ValidateConfig":
        return ValidateConfig(**{**self.__dict__, "engine": engine})


# ---------------------------------------------------------------- helpers
def _profile_csv(profile: dict[str, np.ndarray]) -> str:
    return pd.DataFrame({k: np.asarray(profile[k], float) for k in PROFILE_COLUMNS}).to_csv(index=False)


def _read_profile(d: Path, name: str = "profile.csv") -> dict[str, np.ndarray] | None:
    p = d / name
    if not p.exists():
        return None
    df = pd.read_csv(p)
    return {k: df[k].to_numpy() for k in df.columns}


def _guard(stage: str, sid: str, fn: Callable[[], dict[str, Any]], log) -> dict[str, Any]:
    """Run one stage; an exception becomes a "failed" payload with its message, never a raise."""
    t0 = time.perf_counter()
    try:
        out = fn()
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # one failing stage must not sink the sweep
        tb = traceback.format_exc(limit=6)
        log(f"  {sid} {stage}: FAILED {type(exc).__name__}: {exc}")
        return {"status": "failed", "message": f"{type(exc).__name__}: {exc}", "traceback": tb,
                "wall_s": time.perf_counter() - t0}
    return out


# ---------------------------------------------------------------- continuum stages
def solve_route(cache: Cache, sid: str, stage: str, route: str, model: EKTModel, options: dict[str, Any],
                force: bool, log, cache_only: bool = False) -> dict[str, Any]:
    """One continuum solve, cached; payload = the result's JSON summary, plus its profile.

    ``cache_only``: never solve; a missing entry is reported as "not_run".
    """
    key = stage_key(route=route, model=model.to_dict(), options=options, code=code_hash(*CONTINUUM_CODE))
    if not force or cache_only:
        hit = cache.get(sid, stage, key)
        if hit is not None:
            out = dict(hit["payload"])
            out["profile"] = _read_profile(cache.dir(sid, stage))
            out["cached"] = True
            return out
    if cache_only:
        return {"status": "not_run", "message": "no cached result (run `harness validate` for this scenario)", "profile": None}
    t0 = time.perf_counter()
    res: SolveResult = route_registry.solve(route, model, **options)
    summ = res.summary()
    summ["wall_s"] = time.perf_counter() - t0
    files = {"profile.csv": _profile_csv(res.profile)} if res.profile and len(res.profile.get("z", ())) else {}
    cache.put(sid, stage, key, summ, files)
    log(f"  {sid} {stage}: {res.status} ({summ['wall_s']:.1f} s) {res.message[:100]}")
    out = dict(summ)
    out["profile"] = {k: np.asarray(v) for k, v in res.profile.items()} if files else None
    out["cached"] = False
    return out


def continuum_for_scenario(cache: Cache, sid: str, model: EKTModel, cfg: ValidateConfig,
                           cache_only: bool = False) -> dict[str, dict[str, Any]]:
    out = {}
    for route in cfg.routes:
        opts = dict(cfg.route_options.get(route, {}))
        out[route] = _guard(route, sid, lambda: solve_route(cache, sid, route, route, model, opts, cfg.force, cfg.log,
                                                            cache_only), cfg.log)
    return out


def measured_base(cache: Cache, template: EKTModel, cfg: ValidateConfig, u_b: float, Q_b: float,
                  cache_only: bool = False) -> dict[str, Any]:
    """Paper Fig. 8: the BVP with DEM-measured base values at e_n = 0.7, θ = 26° (and 28°).

    ``cache_only``: read what is cached; an angle without an entry is left out.
    """
    out: dict[str, Any] = {"u_b": u_b, "Q_b": Q_b}
    if "bvp" not in cfg.routes:
        return out
    for th in (26.0, 28.0):
        m = template.with_(theta_deg=th, base="measured", u_b_measured=u_b, Q_b_measured=Q_b)
        stage = f"bvp_measured_base_th{th:g}"
        r = _guard(stage, "measured-base", lambda: solve_route(
            cache, "measured-base", stage, "bvp", m, dict(cfg.route_options.get("bvp", {})), cfg.force, cfg.log,
            cache_only), cfg.log)
        if r.get("status") != "not_run":
            out[f"{th:g}"] = r
    return out


def existence_map(cache: Cache, cfg: ValidateConfig, sidewalls: bool = False,
                  cache_only: bool = False) -> list[dict[str, Any]]:
    """θ_max(e_n) per route by continuation in θ (`continuum.continuation.theta_max`), cached.

    ``cache_only``: the cached rows only (a missing (route, e_n) is left out).
    """
    rows = []
    try:
        from continuum import continuation
    except ImportError as exc:
        return [{"route": r, "en": en, "theta_max": None, "limit": f"not available: {exc}"}
                for r in cfg.routes for en in cfg.existence_en]
    for route in cfg.routes:
        for en in cfg.existence_en:
            model = EKTModel(en=en, theta_deg=24.0, sidewalls=sidewalls)  # θ_start: the paper's lowest angle
            key = stage_key(route=route, model=model.to_dict(), code=code_hash(*CONTINUUM_CODE), kind="theta_max")
            stage = f"theta_max_{route}_en{en:g}" + ("_walls" if sidewalls else "")
            hit = None if cfg.force and not cache_only else cache.get("existence", stage, key)
            if hit is not None:
                rows.append(dict(hit["payload"]))
                continue
            if cache_only:
                continue

            def run() -> dict[str, Any]:
                t0 = time.perf_counter()
                if route == "algebraic":
                    r = _theta_max_algebraic(model)
                else:
                    r = continuation.theta_max(model, route=route, time_limit_s=cfg.existence_time_limit_s,
                                               solve_opts=dict(cfg.route_options.get(route, {})) or None)
                    r = r if isinstance(r, dict) else dict(vars(r))
                r.update(route=route, en=en, wall_s=time.perf_counter() - t0)
                return r

            row = _guard(stage, "existence", run, cfg.log)
            row.setdefault("route", route)
            row.setdefault("en", en)
            row.setdefault("theta_max", None)
            if row.get("status") != "failed":
                cache.put("existence", stage, key, row)
                cfg.log(f"  existence {route} e_n={en}: theta_max={row.get('theta_max')} ({row.get('limit')})")
            rows.append(row)
    return rows


def _theta_max_algebraic(model: EKTModel) -> dict[str, Any]:
    """Largest θ with a root of the dense s/p relation (eq. 44 at ν = 0.49): closed form."""
    from continuum import algebraic

    sp_max = float(algebraic.stress_ratio_dense(model, 0.49))
    return {"theta_max": math.degrees(math.atan(sp_max)), "limit": "nu -> 0.49 (edge of eq. 44's validity)"}


# ---------------------------------------------------------------- DEM stage
#: Provenance fields that identify a DEM run (not ``code_version``: it changes with every commit).
RUN_IDENTITY = ("effective_scenario_sha256", "script_sha256", "contact", "engine", "engine_version", "seeds",
                "steps", "t_end", "status")


def _run_identity(sc, cfg: ValidateConfig) -> dict[str, Any] | None:
    """What identifies the finished run of ``sc`` behind a DEM stage entry (None before it exists)."""
    try:
        from harness.dem import result_dir
    except ImportError:
        return None
    try:
        prov = json.loads((result_dir(sc.id, cfg.fidelity, cfg.dem_root, cfg.engine) / "provenance.json").read_text())
    except (OSError, ValueError):
        return None
    return {k: prov.get(k) for k in RUN_IDENTITY}


def _dem_key(sc, cfg: ValidateConfig) -> str:
    """Key of a DEM stage: the run it coarse-grains (from its provenance) and the CG code.

    Keyed on the run rather than on the DEM package's source, so a change in how an engine is
    launched does not discard profiles of runs that are still what they were.
    """
    return stage_key(scenario=sc.digest(), fidelity=cfg.fidelity, engine=cfg.engine, run=_run_identity(sc, cfg),
                     cg_code=code_hash(*CG_CODE))


def _particles_at_level(sc, fidelity: str) -> int | None:
    """Flowing spheres the DEM runs for ``sc`` at ``fidelity`` (None if the ladder is unavailable)."""
    try:
        from harness.dem import fidelity as fid
    except ImportError:
        return None
    return int(fid.get(fidelity).apply(sc).n_flowing)


def _snapshots(result_dir: Path) -> list[Path]:
    return sorted((Path(result_dir) / "snapshots").glob("*.npz"))


def coarse_grain_run(sc, run: dict[str, Any]) -> dict[str, Any]:
    """CG profiles of a finished run: w = 1 d with and without eq. 17, and w = 0.1 d (paper Sec. 2.2)."""
    from harness import coarse_grain as cg

    snaps = _snapshots(run["result_dir"])
    if not snaps:
        raise RuntimeError(f"no snapshots in {run['result_dir']}")
    axis = "yz" if sc.sidewalls else "z"
    zmax = float(getattr(sc, "lz", 60.0))

    def cg_at(w: float, correct: bool, z_range: tuple[float, float], points: int) -> pd.DataFrame:
        df = cg.coarse_grain_series(snaps, axis=axis, w=w, points=points, correct_scale=correct, z_range=z_range)
        # EKT's shear stress s is −σ_xz of the CG (compression-positive σ = Σ F b, paper eq. 14).
        df["s"] = -df["sxz"]
        if "sxz_se" in df:
            df["s_se"] = df["sxz_se"]
        return df

    w1 = cg_at(1.0, True, (0.0, zmax), 400)
    h = compare.free_surface(w1["z"].to_numpy(), w1["nu"].to_numpy())
    top = min(zmax, (h if math.isfinite(h) else zmax) + 3.0)
    # w = 0.1 d resolves layering: grid spacing w/2 over the flow only (not the empty cell above).
    profiles = {
        "w1": w1,
        "w1_raw": cg_at(1.0, False, (0.0, zmax), 400),
        "w01": cg_at(0.1, False, (0.0, top), int(top / 0.05) + 1),
    }
    return profiles


def dem_numbers(profiles: dict[str, pd.DataFrame], z_b: float = 1.5) -> dict[str, Any]:
    """Scalars the report needs from the CG profiles: u_b, Q_b at z = 1.5 d, core T at each width."""
    p = profiles["w1"]
    out = {
        "u_b": float(np.interp(z_b, p["z"], p["vx"])),
        "Q_b": float(np.interp(z_b, p["z"], p["Qz"])) if "Qz" in p else float("nan"),
        "h": compare.free_surface(p["z"].to_numpy(), p["nu"].to_numpy()),
        "nu_core": compare.core_mean(p, "nu"),
        "u_top": float("nan"),
        "T_core_w1": compare.core_mean(profiles["w1_raw"], "T"),
        "T_core_w1_corrected": compare.core_mean(p, "T"),
        "T_core_w01": compare.core_mean(profiles["w01"], "T"),
    }
    if math.isfinite(out["h"]):
        out["u_top"] = float(np.interp(out["h"], p["z"], p["vx"]))
    return out


def dem_stage(cache: Cache, sc, cfg: ValidateConfig, run: dict[str, Any] | None, cache_only: bool = False) -> dict[str, Any]:
    """Cached DEM result of a scenario: run status, cost, CG profiles and derived numbers."""
    key = _dem_key(sc, cfg)
    stage = f"dem_{cfg.engine}_{cfg.fidelity}"
    hit = None if cfg.force and not cache_only else cache.get(sc.id, stage, key)
    if hit is not None:
        out = dict(hit["payload"])
        d = cache.dir(sc.id, stage)
        out["profiles"] = {k: pd.read_csv(d / f"{k}.csv") for k in ("w1", "w1_raw", "w01") if (d / f"{k}.csv").exists()}
        out["profile"] = out["profiles"].get("w1")
        out["cached"] = True
        return out
    if cache_only or run is None:
        return {"status": "not_run", "message": "no cached DEM result", "profile": None}
    out = {k: run.get(k) for k in ("status", "message", "result_dir", "steps", "wall_s", "steps_per_s",
                                   "t_steady", "t_averaged")}
    if run.get("status") == "skipped":  # a machine limit, not a result: never cached
        out["profile"] = None
        return out
    files = {}
    if run.get("status") in ("ok", "not_steady") and run.get("result_dir"):
        profiles = coarse_grain_run(sc, run)
        out.update(dem_numbers(profiles))
        files = {f"{k}.csv": v.to_csv(index=False) for k, v in profiles.items()}
    else:
        profiles = {}
    cache.put(sc.id, stage, key, out, files)
    out["profiles"] = profiles
    out["profile"] = profiles.get("w1")
    return out


def run_dem_all(scenarios: list, cfg: ValidateConfig) -> dict[str, dict[str, Any]]:
    """Run the DEM of every scenario lacking a cached result, in parallel (``--jobs``/``--scheduler``)."""
    cache = Cache(cfg.cache_root)
    todo = [sc for sc in scenarios if cfg.force or cache.get(sc.id, f"dem_{cfg.engine}_{cfg.fidelity}", _dem_key(sc, cfg)) is None]
    runs: dict[str, dict[str, Any]] = {}
    fits, too_big = [], []
    for sc in todo:
        n = _particles_at_level(sc, cfg.fidelity)
        (fits if n is None or n <= cfg.max_particles else too_big).append(sc)
    for sc in too_big:
        n = _particles_at_level(sc, cfg.fidelity)
        runs[sc.id] = {"status": "skipped", "message": (
            f"{n} flowing spheres at fidelity {cfg.fidelity!r} exceed --max-particles {cfg.max_particles} on this "
            "machine; run it at a level that fits, or on a cluster with --scheduler")}
        cfg.log(f"  {sc.id} DEM: skipped ({n} spheres)")
    todo = fits
    if not todo:
        return runs
    cfg.log(f"DEM ({cfg.engine}, {cfg.fidelity}): {len(todo)} scenario(s) to run, jobs={cfg.jobs}")
    try:
        from harness.dem import executor
    except ImportError as exc:
        for sc in todo:
            runs[sc.id] = {"status": "failed", "message": f"DEM route unavailable: {exc}"}
        return runs
    tasks = [executor.RunTask(sc, cfg.fidelity, root=str(cfg.dem_root), engine=cfg.engine) for sc in todo]
    try:
        results = executor.map_scenarios(tasks, jobs=cfg.jobs, scheduler=cfg.scheduler)
    except Exception as exc:  # the executor itself failing is one classified failure per task
        results = [{"status": "failed", "message": f"executor: {exc}"} for _ in tasks]
    for sc, r in zip(todo, results):
        runs[sc.id] = r if isinstance(r, dict) else dict(vars(r))
        cfg.log(f"  {sc.id} DEM: {runs[sc.id].get('status')} {str(runs[sc.id].get('message', ''))[:100]}")
    return runs


# ---------------------------------------------------------------- accuracy vs cost
BVP_TOLS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)  # coarse → fine
FIPY_CELLS = (25, 50, 100, 200, 400)


def _max_err(a: dict[str, Any] | None, b: dict[str, Any] | None) -> float:
    if not a or not b or a.get("profile") is None or b.get("profile") is None:
        return float("nan")
    d = compare.profile_difference(a["profile"], b["profile"])
    return max(d["nu"], d["T"], d["u"])


def _knob_sweep(cache: Cache, model: EKTModel, case: str, cfg: ValidateConfig, route: str, knob: str,
                option: str, values: tuple, cache_only: bool = False) -> list[dict[str, Any]]:
    """Solve ``model`` at each value of one fidelity knob; error against the finest converged value.

    ``values`` run from coarse to fine; the reference is the finest value whose solve is "ok" (a
    failed finest solve — e.g. the BVP at tol 1e-8, max nodes — must not blank the whole sweep).
    """
    sols = {}
    for v in values:
        stage = f"cost_{route}_{knob}{v:g}"
        sols[v] = _guard(stage, case, lambda: solve_route(cache, case, stage, route, model, {option: v}, cfg.force,
                                                          cfg.log, cache_only=cache_only), cfg.log)
    ok = [v for v in values if sols[v].get("status") == "ok"]
    ref = ok[-1] if ok else values[-1]
    return [dict(route=route, knob=knob, value=v, wall_s=sols[v].get("wall_s"), error=_max_err(sols[v], sols[ref]),
                 error_kind=f"max rel. diff. of nu, T, u vs {knob} = {ref:g}", status=sols[v].get("status"), case=case)
            for v in values if v != ref]


def cost_sweep(cache: Cache, model: EKTModel, case: str, cfg: ValidateConfig,
               cache_only: bool = False) -> list[dict[str, Any]]:
    """Wall time and error against the finest level for the BVP tolerance and the FiPy grid."""
    rows: list[dict[str, Any]] = []
    if "bvp" in cfg.routes:
        rows += _knob_sweep(cache, model, case, cfg, "bvp", "tol", "tol", BVP_TOLS, cache_only)
    if "fipy" in cfg.routes:
        rows += _knob_sweep(cache, model, case, cfg, "fipy", "cells", "cells", FIPY_CELLS, cache_only)
    return [r for r in rows if r["status"] != "not_run"]


def dem_cost_rows(cache: Cache, scenarios: list, levels: Iterable[str], cfg: ValidateConfig) -> list[dict[str, Any]]:
    """DEM cost per fidelity level, and the error against the next level up where both are cached."""
    rows = []
    levels = list(levels)
    for sc in scenarios:
        found = {}
        for lev in levels:
            c = ValidateConfig(**{**cfg.__dict__, "fidelity": lev})
            r = dem_stage(cache, sc, c, None, cache_only=True)
            if r.get("status") in ("ok", "not_steady"):
                found[lev] = r
        for i, lev in enumerate(levels):
            if lev not in found:
                continue
            up = next((found[u] for u in levels[i + 1:] if u in found), None)
            err = float("nan")
            if up is not None:
                a, b = found[lev], up
                err = max(abs(a["nu_core"] - b["nu_core"]) / b["nu_core"], abs(a["u_b"] - b["u_b"]) / max(abs(b["u_b"]), 1e-9),
                          abs(a["T_core_w1_corrected"] - b["T_core_w1_corrected"]) / b["T_core_w1_corrected"])
            rows.append(dict(route=f"DEM {cfg.engine}", knob="fidelity", value=lev, wall_s=found[lev].get("wall_s"),
                             error=err, error_kind="max rel. diff. of core nu, T and u_b vs next level up",
                             status=found[lev].get("status"), case=sc.id, steps_per_s=found[lev].get("steps_per_s")))
    return rows


# ---------------------------------------------------------------- the sweep
def _scenario_dict(sc) -> dict[str, Any]:
    return {"id": sc.id, "en": sc.en, "theta": sc.theta, "sidewalls": bool(sc.sidewalls),
            "n_flowing": getattr(sc, "n_flowing", None), "test_only": bool(getattr(sc, "test_only", False)),
            "effects": list(sc.effects()) if hasattr(sc, "effects") else []}


def load_scenarios(ids: list[str] | None, include_tests: bool = False) -> list:
    from harness import scenarios as scn

    all_sc = scn.load_all()
    if ids:
        by_id = {s.id: s for s in all_sc}
        missing = [i for i in ids if i not in by_id]
        if missing:
            raise ValueError(f"unknown scenario id(s) {missing}; `harness scenarios` lists the valid ones")
        return [by_id[i] for i in ids]
    return [s for s in all_sc if include_tests or not getattr(s, "test_only", False)]


def engine_agreement(dems: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Core ν, u, T, u_b, Q_b of two engines' profiles, difference in units of the combined s.e."""
    from harness.dem_lammps import agreement

    frames = {e: d["profile"] for e, d in dems.items() if d.get("profile") is not None}
    if len(frames) != 2:
        return {"status": "not_run", "message": "both engines need a DEM profile", "rows": []}
    heights = {e: compare.free_surface(f["z"].to_numpy(), f["nu"].to_numpy()) for e, f in frames.items()}
    cost = agreement.cost_table({e: d for e, d in dems.items()})
    return {"status": "ok", "rows": agreement.agreement_table(frames, heights), "cost": cost}


def wall_fit(sc, dem: dict[str, Any]) -> dict[str, Any] | None:
    """μ_w from the spanwise-averaged core s/p of a sidewall run (eq. 51), with its s.e."""
    p = dem.get("profile")
    if p is None or "s" not in p or "p" not in p:
        return None
    z = p["z"].to_numpy()
    h = compare.free_surface(z, p["nu"].to_numpy())
    core = compare.region_masks(z, 1.5, h)["core"]
    ratio = (p["s"] / p["p"]).to_numpy()
    w = None
    if "s_se" in p:
        se = (p["s_se"] / p["p"]).to_numpy()
        w = 1.0 / np.maximum(se, 1e-6) ** 2
    mu, se = compare.fit_wall_friction(z[core], ratio[core], sc.theta, h, float(getattr(sc, "ly", 66.0)),
                                       None if w is None else w[core])
    return {"scenario": sc.id, "en": sc.en, "theta": sc.theta, "mu_w": mu, "mu_w_se": se, "h": h,
            "z": z[core].tolist(), "s_over_p": ratio[core].tolist(), "l_y": float(getattr(sc, "ly", 66.0))}


def run_validate(ids: list[str] | None, cfg: ValidateConfig, cache_only: bool = False) -> dict[str, Any]:
    """Compute what is missing (unless ``cache_only``) and return the results for the report.

    With explicit ``ids`` only those scenarios are computed; every other scenario and the global
    stages (existence map, cost sweep) are read from the cache, so a single rerun touches nothing else.
    """
    selected = load_scenarios(ids)
    everything = load_scenarios(None)
    sel_ids = {s.id for s in selected}
    if ids:
        everything += [s for s in selected if s.id not in {e.id for e in everything}]
    cache = Cache(cfg.cache_root)
    results: dict[str, Any] = {"fidelity": cfg.fidelity, "engine": cfg.engine, "scenarios": {}, "routes": list(cfg.routes)}

    runs = {e: ({} if (cache_only or not cfg.dem) else run_dem_all(selected, cfg.for_engine(e))) for e in cfg.engines}
    for n, sc in enumerate(everything, 1):
        compute = (not cache_only) and sc.id in sel_ids
        cfg.log(f"[{n}/{len(everything)}] {sc.id}" + ("" if compute else " (from cache)"))
        entry: dict[str, Any] = {"scenario": _scenario_dict(sc)}
        entry["dem_engines"] = {
            e: _guard(f"dem_{e}", sc.id, lambda: dem_stage(cache, sc, cfg.for_engine(e), runs[e].get(sc.id),
                                                            cache_only=not compute), cfg.log)
            for e in cfg.engines}
        entry["dem"] = entry["dem_engines"][cfg.engines[0]]
        if len(cfg.engines) == 2:
            entry["engine_agreement"] = _guard("engine_agreement", sc.id, lambda: engine_agreement(entry["dem_engines"]), cfg.log)
        model = sc.model()
        if sc.sidewalls:
            fit = wall_fit(sc, entry["dem"]) if entry["dem"].get("profile") is not None else None
            entry["wall_fit"] = fit
            if fit and math.isfinite(fit["mu_w"]) and fit["mu_w"] > 0:
                model = model.with_(mu_w=float(fit["mu_w"]))  # μ_w measured in the DEM, used back in EKT
        entry["model"] = model.to_dict()
        entry["routes"] = continuum_for_scenario(cache, sc.id, model, cfg, cache_only=not compute)
        if entry["dem"].get("profile") is not None:
            dem_prof = entry["dem"]["profile"]
            entry["errors"] = {r: compare.region_errors(dem_prof, v["profile"]) for r, v in entry["routes"].items()
                               if v.get("profile") is not None}
        if entry["routes"].get("bvp", {}).get("profile") is not None and entry["routes"].get("fipy", {}).get("profile") is not None:
            entry["bvp_vs_fipy"] = compare.profile_difference(entry["routes"]["fipy"]["profile"], entry["routes"]["bvp"]["profile"])
        results["scenarios"][sc.id] = entry

    results["wall_fits"] = [e["wall_fit"] for e in results["scenarios"].values() if e.get("wall_fit")]
    glob = (not cache_only) and not ids
    # Paper Fig. 8: measured base values (the paper's, and ours where the DEM ran e_n = 0.7, θ = 26°).
    tmpl = EKTModel(en=0.7, theta_deg=26.0)
    results["measured_base"] = measured_base(cache, tmpl, cfg, **PAPER_MEASURED_BASE, cache_only=not glob)
    if cfg.existence:
        results["existence"] = existence_map(cache, cfg, cache_only=not glob)
    results["cost"] = []
    if cfg.cost:
        case_model, case = _cost_case(results, everything)
        if case_model is not None:
            results["cost"] += cost_sweep(cache, case_model, case, cfg, cache_only=not glob)
        try:
            from harness.dem.fidelity import ORDER
            levels = list(ORDER)
        except ImportError:
            levels = [cfg.fidelity]
        results["cost"] += dem_cost_rows(cache, everything, levels, cfg)
    return results


#: Continuum cost-sweep case when no paper scenario has a steady BVP solution: e_n = 0.5, θ = 24°
#: with the top shear stress ×10, where the BVP route has a verified dense-core solution.
COST_FALLBACK = dict(en=0.5, theta_deg=24.0, top_shear_scale=10.0)


def _cost_case(results: dict[str, Any], scenarios: list) -> tuple[EKTModel | None, str]:
    """The case for the continuum cost sweep: the first paper scenario the BVP solved, else `COST_FALLBACK`."""
    for sid, e in results["scenarios"].items():
        if e["routes"].get("bvp", {}).get("status") == "ok" and not e["scenario"]["test_only"]:
            return EKTModel(**e["model"]), f"cost-{sid}"
    return EKTModel(**COST_FALLBACK), "cost-en0.5-th24-top_shear_scale10"
