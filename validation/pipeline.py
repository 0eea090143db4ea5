"""`harness validate`: every route on every scenario, stage by stage, then the report's inputs.

Data flow (one way): per scene, the stages of `validation.scene_stages.SCENE_STAGES` — DEM run
or committed DEM entry (`validation.stage_dem`) → DEM analyses (`validation.stage_compare`) → the
DEM's boundary values for the continuum → continuum model and routes
(`validation.stage_continuum`) → comparisons; then over all scenes: the calibrated-law variant,
scene variants, existence and accuracy-vs-cost (`validation.stage_existence`,
`validation.stage_cost`) → figures, tables, claims (`validation.assemble`).

Every stage result is a `validation.cache.Cache` entry keyed by its inputs and by the code it
runs: a killed sweep resumes where it stopped, a finished stage is never redone, a corrupted or
stale entry is recomputed. A stage that raises is recorded as "failed" with its message; the
others go on. Options: `validation.config.ValidateConfig`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from continuum.model import EKTModel
from harness import scenarios

from . import dataset
from . import stage_compare as cmpr
from .cache import Cache
from .config import ValidateConfig
from .scene_stages import SceneInputs, run_scene, scenario_dict
from .stage_continuum import PAPER_MEASURED_BASE, guard, measured_base, planned_specs, run_specs_parallel
from .stage_cost import cost_case, cost_sweep, dem_ladder, ladder_cost_rows
from .stage_dem import run_dem_all
from .stage_existence import existence_map

__all__ = ["ValidateConfig", "run_validate", "load_scenarios", "scenario_dict"]

def load_scenarios(ids: list[str] | None, log=None) -> list:
    """The sweep's scenes: every scene (an invalid file is reported through ``log`` and skipped,
    so it blocks no other scene) or the named ones (an invalid or unknown one is an error)."""
    bad: list[str] = []
    all_sc = scenarios.load_all(errors=bad)
    for msg in bad:
        (log or (lambda m: None))(f"invalid scenario file skipped: {msg}")
    if not ids:
        return list(all_sc)
    by_id = {s.id: s for s in all_sc}
    return [by_id[i] if i in by_id else scenarios.get(i) for i in ids]


def _scenario(cache: Cache, sc, cfg: ValidateConfig, runs: dict[str, dict], compute: bool,
              same_model: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every per-scenario stage of ``sc`` (`validation.scene_stages.SCENE_STAGES`, in order).

    ``same_model``: another scene's entry whose routes are reused when its model equals this one's
    (a variant that changes only the DEM, e.g. the number of glued base spheres)."""
    return run_scene(SceneInputs(cache, sc, cfg, runs, compute, same_model))


def _variant_scenes(cache: Cache, scenes: dict[str, dict[str, Any]], cfg: ValidateConfig,
                    cache_only: bool) -> dict[str, dict[str, Any]]:
    """Every scenario variant with DEM data, through the same stages as a scene (`_scenario`).

    A variant is never simulated here (run it with `harness run <variant.toml>` and commit it with
    `harness dem-export`); its continuum routes are solved under its own id (when its model equals
    its parent's, the parent's are reused; the routes with the variant's own DEM-measured
    boundaries are solved under its id). Kept apart from ``results["scenarios"]``, so a
    variant never stands in for a paper scene in the claims."""
    from .stage_dem import has_data

    out: dict[str, dict[str, Any]] = {}
    no_runs = {e: {} for e in cfg.engines}
    for v, parent in scenarios.variants_of(list(scenes)):
        if not any(has_data(cache, v, cfg.for_engine(e)) for e in cfg.engines):
            continue
        if not cfg.planning:
            cfg.log(f"[variant] {v.id} (of {parent})" + (" (from cache)" if cache_only else ""))
        e = guard("variant", v.id, lambda: _scenario(cache, v, cfg, no_runs, not cache_only, scenes[parent]),
                  cfg.log)
        out[v.id] = {**e, "parent": parent, "description": v.description}
    return out


def run_validate(ids: list[str] | None, cfg: ValidateConfig, cache_only: bool = False) -> dict[str, Any]:
    """Compute what is missing (unless ``cache_only``) and return the results for the report.

    With explicit ``ids`` only those scenarios are computed; every other scenario and the global
    stages (existence map, cost sweep) are read from the cache, so a single rerun touches nothing else.

    With ``jobs`` > 1 (and no Dask scheduler) the sweep runs twice: a planning pass does the DEM
    stages and returns every continuum solve that misses the cache as a "planned" result; those
    (`planned_specs`) run in ``jobs`` processes; the final pass then reads them all from the cache (and solves serially only what
    depends on them, e.g. the cost case chosen from the BVP verdicts).
    """
    if cache_only or cfg.jobs < 2 or cfg.scheduler:
        return _sweep(ids, cfg, cache_only)
    fresh: set = set()  # keys computed in this sweep: --force must not redo them in the final pass
    first = _sweep(ids, replace(cfg, planning=True, fresh=fresh), False)
    plan = planned_specs(first)
    if not plan:  # everything was cached: the planning pass is the sweep
        return first
    fresh |= run_specs_parallel(plan, cfg)
    # The DEM ran (or was read) in the planning pass: the final pass must not start it again.
    final = replace(cfg, resimulate=False, simulate_missing=False, fresh=fresh)
    return _sweep(ids, final, False, runs={e: {} for e in cfg.engines})


def _sweep(ids: list[str] | None, cfg: ValidateConfig, cache_only: bool,
           runs: dict[str, dict[str, Any]] | None = None) -> dict[str, Any]:
    selected = load_scenarios(ids)
    everything = load_scenarios(None, cfg.log)
    # a named scene outside the scene directories (a variant, a file path) is swept too
    everything += [s for s in selected if s.id not in {e.id for e in everything}]
    sel_ids = {s.id for s in selected}
    cache = Cache(cfg.cache_root)
    results: dict[str, Any] = {"fidelity": cfg.fidelity, "engine": cfg.engine, "scenarios": {}, "routes": list(cfg.routes),
                               "selected": list(ids or [])}

    if runs is None:
        runs = {e: ({} if (cache_only or not cfg.dem) else run_dem_all(selected, cfg.for_engine(e), cache))
                for e in cfg.engines}
    for n, sc in enumerate(everything, 1):
        compute = (not cache_only) and sc.id in sel_ids
        if not cfg.planning:
            cfg.log(f"[{n}/{len(everything)}] {sc.id}" + ("" if compute else (
                " (from cache)" if cache_only or not ids else " (not in this sweep: cached results only, if any)")))
        results["scenarios"][sc.id] = _scenario(cache, sc, cfg, runs, compute)

    # EKT with the laws the DEM's pointwise tests calibrate (a named variant, after every scene's
    # DEM analyses: the factors are fitted over the paper scenes' cores)
    from . import stage_calibrated as cal

    results["law_factors"] = guard("law_factors", "all", lambda: cal.law_factors(results), cfg.log)
    by_id = {sc.id: sc for sc in everything}
    for sid, e in results["scenarios"].items():
        sc = by_id.get(sid)
        if sc is None or sc.sidewalls or (e.get("dem") or {}).get("status") != "ok" or "model" not in e:
            continue
        compute = (not cache_only) and sid in sel_ids
        e["calibrated"] = guard("calibrated", sid, lambda: cal.calibrated_routes(
            cache, sid, sc, e, results["law_factors"], cfg, compute), cfg.log)

    results["variant_scenes"] = guard("variant_scenes", "all", lambda: {"scenes": _variant_scenes(
        cache, results["scenarios"], cfg, cache_only or bool(ids))}, cfg.log).get("scenes", {})

    from harness.dem.fidelity import ORDER as LEVELS

    # every sidewall scene's run at the best committed level from this sweep's down (named as such)
    levels = [lv for lv in reversed(LEVELS) if LEVELS.index(lv) <= LEVELS.index(cfg.fidelity)]
    results["sidewall_runs"] = guard("sidewall_runs", "all", lambda: {"runs": cmpr.sidewall_runs(
        everything, cfg.results_root, cfg.engines, levels)}, cfg.log).get("runs", [])
    # the sidewall scene variants the same way (reported with the variants, never in the claims)
    results["variant_sidewall_runs"] = guard("variant_sidewall_runs", "all", lambda: {"runs": cmpr.sidewall_runs(
        [v for v, _ in scenarios.variants_of([sc.id for sc in everything])], cfg.results_root, cfg.engines,
        levels)}, cfg.log).get("runs", [])
    fitted = {e["wall_fit"]["scenario"] for e in results["scenarios"].values() if e.get("wall_fit")}
    results["wall_fits"] = [e["wall_fit"] for e in results["scenarios"].values() if e.get("wall_fit")] + [
        r for r in results["sidewall_runs"] if "mu_w" in r and r["scenario"] not in fitted]
    glob = (not cache_only) and not ids
    # Paper Fig. 8: the paper's measured base values at e_n = 0.7, θ = 26° (and 28°).
    results["measured_base"] = measured_base(cache, EKTModel(en=0.7, theta_deg=26.0), cfg, **PAPER_MEASURED_BASE,
                                             cache_only=not glob)
    if cfg.existence:
        results["existence"] = existence_map(cache, cfg, cache_only=not glob)
    results["cost"], results["dem_ladder"] = [], []
    if cfg.cost:
        case_model, case = cost_case(results)
        results["cost"] += cost_sweep(cache, case_model, case, cfg, cache_only=not glob)
        from harness.dem.fidelity import ORDER

        laddered = everything + [v for v, _ in scenarios.variants_of([sc.id for sc in everything])]
        for e in cfg.engines:
            results["dem_ladder"] += dem_ladder(cache, laddered, ORDER, cfg.for_engine(e))
        results["cost"] += ladder_cost_rows(results["dem_ladder"])
    results["dem_catalog"] = guard("dem_catalog", "all", lambda: dataset.catalog(cfg.results_root), cfg.log)
    results["dem_variants"] = guard("dem_variants", "all", lambda: {"variants": dataset.variant_profiles(
        [sc.id for sc in everything], cfg.fidelity, cfg.engines, cfg.results_root)}, cfg.log).get("variants", {})
    results["engine_agreement_committed"] = guard("engine_agreement_committed", "all",
                                                  lambda: cmpr.committed_engine_agreement(cfg.results_root), cfg.log)
    results["window_repeats"] = guard("window_repeats", "all", lambda: cmpr.window_repeats(cfg.results_root), cfg.log)
    results["engine_agreement_provisional"] = guard("engine_agreement_provisional", "all",
                                                    lambda: cmpr.provisional_engine_agreement(cfg.results_root), cfg.log)
    return results
