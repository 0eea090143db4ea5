"""Continuum stages of ``harness validate``: one cached solve per (scenario, route, model, options).

The key of a solve is its route, model, options and the code the route runs
(`validation.cache.module_code_hash` of the route's module), so editing another route or a
docstring keeps every cached solve. The payload is the result's JSON summary (``wall_s`` =
wall-clock seconds of the solve, ``s_b`` = basal shear stress) and its profile is ``profile.csv``.
"""

from __future__ import annotations

import hashlib

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from continuum import routes as route_registry
from continuum.model import EKTModel
from continuum.result import PROFILE_COLUMNS

from harness import layout

from . import baseline_fit
from .cache import Cache, module_code_hash, stage_key
from .config import ValidateConfig


def route_code(route: str) -> str:
    """Hash of what ``route`` runs: its module and what it imports, and for the baseline routes the
    stored parameter sets they read (a refit changes their results as surely as a code edit)."""
    code = module_code_hash(route_registry.ROUTES.get(route, "continuum.routes"), "continuum.routes")
    if route in route_registry.PARAM_ROUTES:
        f = layout.BASELINE_PARAMS
        data = f.read_bytes() if f.exists() else b""
        code += ":" + hashlib.sha256(data).hexdigest()[:16]
    return code


def guard(stage: str, sid: str, fn: Callable[[], dict[str, Any]], log) -> dict[str, Any]:
    """Run one stage; an exception becomes a "failed" payload with its message, never a raise."""
    import traceback

    t0 = time.perf_counter()
    try:
        return fn()
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # one failing stage must not sink the sweep
        log(f"  {sid} {stage}: FAILED {type(exc).__name__}: {exc}")
        return {"status": "failed", "message": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=6),
                "wall_s": time.perf_counter() - t0}


def _profile_csv(profile: dict[str, np.ndarray]) -> str:
    return pd.DataFrame({k: np.asarray(profile[k], float) for k in PROFILE_COLUMNS}).to_csv(index=False)


def _read_profile(cache: Cache, sid: str, stage: str) -> dict[str, np.ndarray] | None:
    p = cache.dir(sid, stage) / "profile.csv"
    if not p.exists():
        return None
    df = pd.read_csv(p)
    return {k: df[k].to_numpy() for k in df.columns}


def summary_of(res, elapsed: float) -> dict[str, Any]:
    """The cached summary of a solve: ``wall_s`` = seconds, ``s_b`` = basal shear stress.

    A `SolveResult.summary` from an earlier version put the basal shear stress under ``wall_s``;
    it is kept under ``s_b`` there, never overwritten by a time.
    """
    summ = res.summary()
    if "s_b" not in summ:
        summ["s_b"] = summ.get("wall_s")
    summ["wall_s"] = elapsed
    return summ


@dataclass(frozen=True)
class SolveSpec:
    """One continuum solve of a sweep: where it is cached and what it solves (picklable)."""

    sid: str
    stage: str
    route: str
    model: dict[str, Any]
    options: dict[str, Any]

    @property
    def key(self) -> str:
        return stage_key(route=self.route, model=self.model, options=self.options, code=route_code(self.route))


def solve_route(cache: Cache, sid: str, stage: str, route: str, model: EKTModel, options: dict[str, Any],
                cfg: ValidateConfig, cache_only: bool = False) -> dict[str, Any]:
    """One continuum solve, cached; payload = the result's JSON summary, plus its profile.

    ``cache_only``: never solve; a missing entry is reported as "not_run". In the planning pass
    (``cfg.planning``) a miss is returned as "planned" with its ``spec`` (`planned_specs`).
    """
    spec = SolveSpec(sid, stage, route, model.to_dict(), dict(options))
    key = spec.key
    if not cfg.force or cache_only or key in cfg.fresh:
        hit = cache.get(sid, stage, key)
        if hit is not None:
            return {**hit["payload"], "profile": _read_profile(cache, sid, stage), "cached": True}
    if cache_only:
        return {"status": "not_run", "message": "not yet computed (run `harness validate` for this scenario)",
                "profile": None}
    if cfg.planning:
        return {"status": "planned", "message": "to be solved", "profile": None, "spec": spec}
    return run_spec(cache, spec, cfg.log)


def planned_specs(results: Any) -> list[SolveSpec]:
    """Every solve a planning pass left "planned" anywhere in its results, once each (by key)."""
    found: dict[str, SolveSpec] = {}
    todo = [results]
    while todo:
        x = todo.pop()
        if isinstance(x, dict):
            if x.get("status") == "planned" and isinstance(x.get("spec"), SolveSpec):
                found.setdefault(x["spec"].key, x["spec"])
            todo.extend(x.values())
        elif isinstance(x, (list, tuple)):
            todo.extend(x)
    return list(found.values())


def run_spec(cache: Cache, spec: SolveSpec, log: Callable[[str], None]) -> dict[str, Any]:
    """Solve ``spec`` now and cache it (no cache lookup)."""
    t0 = time.perf_counter()
    opts = dict(spec.options)
    if spec.route in route_registry.PARAM_ROUTES:  # the stored sets, read here (their hash is in the key)
        opts["param_sets"] = baseline_fit.load_sets()
    res = route_registry.solve(spec.route, EKTModel(**spec.model), **opts)
    summ = summary_of(res, time.perf_counter() - t0)
    has_profile = bool(res.profile) and len(res.profile.get("z", ())) > 0
    cache.put(spec.sid, spec.stage, spec.key, summ, {"profile.csv": _profile_csv(res.profile)} if has_profile else {})
    log(f"  {spec.sid} {spec.stage}: {res.status} ({summ['wall_s']:.1f} s) {res.message[:100]}")
    prof = {k: np.asarray(v) for k, v in res.profile.items()} if has_profile else None
    return {**summ, "profile": prof, "cached": False}


def _run_spec_task(args: tuple[str, SolveSpec]) -> tuple[str, str]:
    """Worker of `run_specs_parallel` (module level: picklable); a crash is one "failed" entry."""
    root, spec = args
    log = lambda msg: print(msg, file=sys.stderr, flush=True)  # noqa: E731
    try:
        return spec.key, str(run_spec(Cache(root), spec, log).get("status"))
    except Exception as exc:  # noqa: BLE001 - the serial pass reports it with its message
        return spec.key, f"failed: {exc}"


def run_specs_parallel(specs: list[SolveSpec], cfg: ValidateConfig) -> set[str]:
    """Solve ``specs`` in ``cfg.jobs`` processes (one per core), printing "k/N" as they finish;
    returns the keys solved. Each worker writes its own cache entries (atomic, distinct folders)."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    done: set[str] = set()
    uniq = list({(s.sid, s.stage, s.key): s for s in specs}.values())
    if not uniq:
        return done
    cfg.log(f"continuum: {len(uniq)} solve(s) on {cfg.jobs} process(es)")
    with ProcessPoolExecutor(max_workers=cfg.jobs) as pool:
        futs = [pool.submit(_run_spec_task, (str(cache_root_of(cfg)), s)) for s in uniq]
        for k, f in enumerate(as_completed(futs), 1):
            key, status = f.result()
            done.add(key)
            cfg.log(f"continuum: {k}/{len(uniq)} done")
    return done


def cache_root_of(cfg: ValidateConfig) -> Path:
    return Path(cfg.cache_root).resolve()


def routes_for_run(cfg: ValidateConfig) -> tuple[str, ...]:
    """The configured routes that exist in this installation (a baseline not yet installed is skipped)."""
    avail = set(route_registry.ROUTES)
    return tuple(r for r in cfg.routes if r in avail)


def continuum_for_scenario(cache: Cache, sid: str, model: EKTModel, cfg: ValidateConfig,
                           cache_only: bool = False, suffix: str = "") -> dict[str, dict[str, Any]]:
    """Every route of the sweep on ``model``; ``suffix`` tells model variants apart in the cache."""
    out = {}
    for route in routes_for_run(cfg):
        out[route] = guard(route + suffix, sid, lambda: solve_route(
            cache, sid, route + suffix, route, model, cfg.options(route), cfg, cache_only), cfg.log)
    return out


#: The paper's DEM-measured base values for e_n = 0.7, θ = 26° (Fig. 8).
PAPER_MEASURED_BASE = {"u_b": 2.26, "Q_b": -0.13}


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
        r = guard(stage, "measured-base", lambda: solve_route(
            cache, "measured-base", stage, "bvp", m, cfg.options("bvp"), cfg, cache_only), cfg.log)
        if r.get("status") != "not_run":
            out[f"{th:g}"] = r
    return out


def supports_measured_top() -> bool:
    """Whether `EKTModel` has the ``top = "measured"`` closure."""
    import dataclasses

    names = {f.name for f in dataclasses.fields(EKTModel)}
    return {"top", "top_measured"} <= names


#: Routes solved with DEM's own boundary values (the `measured` top closure and measured base).
MEASURED_BC_ROUTES = ("bvp", "fipy")


def dem_bc_changes(top: dict[str, Any] | None, base: dict[str, Any] | None) -> dict[str, dict[str, Any]]:
    """The model changes of the DEM-boundary variants, by name: "full_pressure top" (where the
    FiPy route supports it), "DEM base" (u_b, Q_b imposed), "full_pressure top, trapped-base psi"
    (that top, and Richman's base with the measured base plane's gap, glued plus trapped spheres),
    "DEM top" (the measured closure) and "DEM top+base"."""
    variants: dict[str, dict[str, Any]] = {}
    if supports_measured_top():  # the closure that relaxes to states of the paper's shape
        variants["full_pressure top"] = dict(top="full_pressure")
    if base:
        variants["DEM base"] = dict(base="measured", u_b_measured=float(base["u_b"]), Q_b_measured=float(base["Q_b"]))
    if base and base.get("edge_gap_effective") is not None and supports_measured_top():
        # Richman's base with the bumpiness of the base plane as the flow leaves it, the glued
        # spheres and the flowing ones trapped among them (`harness.dem.base_plane`), beside
        # "full_pressure top" (the same top closure, where steady states exist; the printed top
        # has none at most paper cases, whatever the base)
        variants["full_pressure top, trapped-base psi"] = dict(top="full_pressure",
                                                               edge_gap=float(base["edge_gap_effective"]))
    if top and supports_measured_top():
        variants["DEM top"] = dict(top="measured", top_measured=dict(top))
        if base:
            variants["DEM top+base"] = {**variants["DEM top"], **variants["DEM base"]}
    return variants


def with_dem_boundaries(cache: Cache, sid: str, model: EKTModel, top: dict[str, Any] | None,
                        base: dict[str, float] | None, cfg: ValidateConfig,
                        cache_only: bool = False) -> dict[str, dict[str, Any]]:
    """BVP and FiPy with the DEM-measured top (closure ``measured``), measured base, and both; and
    with the ``full_pressure`` top closure, so that every scene with DEM has EKT states to compare.

    ``top``: the measured top values (z_t, p_t, nu_t, T_t, s_t, Q_t) of `harness.top_layer`;
    ``base``: u_b, Q_b at z = 1.5 d from the DEM profile. Returns {variant/route: result}.
    """
    out: dict[str, dict[str, Any]] = {}
    variants = dem_bc_changes(top, base)
    for name, change in variants.items():
        routes = [r for r in MEASURED_BC_ROUTES if r in cfg.routes]
        try:
            m = model.with_(**change)
        except ValueError as exc:  # DEM values outside what the closure accepts: a verdict, not a crash
            out.update({f"{r} ({name})": {"status": "invalid_input", "message": str(exc), "profile": None}
                        for r in routes})
            continue
        for route in routes:
            stage = f"{route}_{name.replace('+', '_').replace(',', '').replace(' ', '_')}".replace("DEM_", "dem_")
            out[f"{route} ({name})"] = guard(stage, sid, lambda: solve_route(
                cache, sid, stage, route, m, cfg.options(route), cfg, cache_only), cfg.log)
    return out
