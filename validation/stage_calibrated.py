"""EKT with DEM-calibrated laws: a named model variant, never the default.

The factors come from this sweep's pointwise constitutive tests (`harness.constitutive_tests`)
over the paper scenes' dense cores: one per law (eqs. 21, 22, 23, 24) and per e_n, the
inverse-variance weighted mean of the scenes' DEM/law ratios (`law_factors`; written beside the
report as ``law_factors.json`` with where each came from). With them, for every steady paper
scene (`calibrated_routes`):

- the BVP with Richman's base and each top the DEM-boundary stage uses (full_pressure, the
  DEM-measured top, the DEM base, top and base), and FiPy with the full_pressure top;
- the split of causes: the B2 variant ("DEM top+base") with one law at a time calibrated, so a
  reader sees which law accounts for which part of the core misfit (`swap_table`).

A law the DEM does not resolve at an e_n (eq. 24 in a core with small gradients) keeps factor 1
and says so. Units d = ρ_p = g = 1.
"""

from __future__ import annotations

import math
from typing import Any

from . import stage_compare as cmpr
from .cache import Cache
from .config import ValidateConfig
from .stage_continuum import dem_bc_changes, guard, solve_route

#: Law key of `harness.constitutive_tests` → the model's factor.
FACTOR_OF = {"p": "k_p", "s": "k_s", "Gamma": "k_gamma", "Q": "k_q"}
#: Routes and variants solved with the calibrated laws (BVP throughout; FiPy on the one top
#: closure whose relaxation has steady states at the paper cases).
VARIANTS_BVP = ("Richman base, printed top", "full_pressure top", "DEM base", "DEM top", "DEM top+base")
VARIANTS_FIPY = ("full_pressure top",)
#: The variant of claim B2 (DEM boundaries at both ends) on which laws are swapped one at a time.
SWAP_VARIANT = "DEM top+base"


def law_factors(results: dict[str, Any]) -> dict[str, Any]:
    """{"by_en": {e_n: {k_p, k_s, k_gamma, k_q, *_se, notes}}, "source": …} from the paper scenes'
    core ratios at w = 1 d, or {"by_en": {}} when no scene has them."""
    from harness import constitutive_tests as ct
    from harness.scenarios import paper_scenes

    paper = set(paper_scenes())
    per = {}
    for sid, e in (results.get("scenarios") or {}).items():
        c = e.get("constitutive") or {}
        if sid in paper and c.get("status") == "ok":
            per[sid] = {"en": c["en"], "theta": c["theta"], "summary": c["summary_w1"]}
    fits = ct.fit_factors(per, "core") if per else []
    by_en: dict[str, dict[str, Any]] = {}
    for en in sorted({d["en"] for d in per.values()}):
        row: dict[str, Any] = {"scenes": sorted(s for s, d in per.items() if d["en"] == en), "notes": []}
        for law, name in FACTOR_OF.items():
            f = next((f for f in fits if f["law"] == law and f["en"] == en), None)
            if f is None or not math.isfinite(f["factor"]):
                row[name], row[f"{name}_se"] = 1.0, float("nan")
                row["notes"].append(f"{law}: not resolved in the cores, factor 1")
            else:
                row[name], row[f"{name}_se"] = float(f["factor"]), float(f["factor_se"])
        by_en[f"{en:g}"] = row
    return {"by_en": by_en, "source": "harness.constitutive_tests.fit_factors over the paper scenes' cores "
            "(w = 1 d with eq. 17), this sweep", "level": results.get("fidelity")}


def law_factors_from_dataset(results_root=None, fidelity: str = "paper", engine: str = "lammps") -> dict[str, Any]:
    """`law_factors` computed from the committed data set itself (each paper scene's entry through the
    pointwise tests of `validation.stage_compare.constitutive`), for the scripts that need the
    factors outside a sweep: never read back from a report's output."""
    from harness.scenarios import paper_scenes

    from . import stage_compare, stage_dem
    from .config import ValidateConfig

    cfg = ValidateConfig(fidelity=fidelity, engine=engine,
                         **({} if results_root is None else {"results_root": results_root}))
    scen = {}
    for sid, sc in sorted(paper_scenes().items()):
        if sc.sidewalls:
            continue
        dem = stage_dem.committed(sc, cfg)
        if dem and dem.get("status") == "ok" and dem.get("profile") is not None:
            scen[sid] = {"constitutive": stage_compare.constitutive(sc, dem)}
    return {**law_factors({"scenarios": scen, "fidelity": fidelity}),
            "source": f"harness.constitutive_tests.fit_factors over the paper scenes' cores (w = 1 d with eq. 17), "
                      f"committed data set dem_{fidelity}/{engine}"}


def _changes(row: dict[str, Any], only: str | None = None) -> dict[str, Any]:
    ks = {name: (float(row[name]) if only in (None, name) else 1.0) for name in FACTOR_OF.values()}
    label = "DEM-calibrated laws" if only is None else f"DEM-calibrated {only} only"
    return {**ks, "calibration": f"{label} (e_n scenes: {', '.join(row['scenes'])})"}


def calibrated_routes(cache: Cache, sid: str, sc, entry: dict[str, Any], factors: dict[str, Any],
                      cfg: ValidateConfig, compute: bool) -> dict[str, Any]:
    """The calibrated solves of one steady paper scene, their errors against its DEM, and the
    one-law-at-a-time table; {} when the scene has no DEM profile or its e_n no factors."""
    dem = entry.get("dem") or {}
    row = factors.get("by_en", {}).get(f"{sc.en:g}")
    if dem.get("profile") is None or row is None:
        return {}
    model = EKTModel_from(entry)
    bounds = entry.get("dem_boundaries") or {}  # the scene's stage of that name (`validation.scene_stages`)
    top, base = bounds.get("top"), bounds.get("base")
    changes = {"Richman base, printed top": {}, **dem_bc_changes(top, base)}
    routes: dict[str, Any] = {}
    for route, names in (("bvp", VARIANTS_BVP), ("fipy", VARIANTS_FIPY)):
        if route not in cfg.routes:
            continue
        for name in names:
            if name not in changes:
                continue
            label = f"{route} (calibrated, {name})"
            stage = f"{route}_calibrated_{name}".replace(" ", "_").replace(",", "").replace("+", "_")
            try:
                m = model.with_(**changes[name], **_changes(row))
            except ValueError as exc:
                routes[label] = {"status": "invalid_input", "message": str(exc), "profile": None}
                continue
            routes[label] = guard(stage, sid, lambda: solve_route(cache, sid, stage, route, m, cfg.options(route),
                                                                    cfg, not compute), cfg.log)
    swaps: dict[str, Any] = {}
    if SWAP_VARIANT in changes and "bvp" in cfg.routes:
        for name in FACTOR_OF.values():
            label = f"bvp ({SWAP_VARIANT}, {name} calibrated)"
            stage = f"bvp_swap_{name}"
            try:
                m = model.with_(**changes[SWAP_VARIANT], **_changes(row, only=name))
            except ValueError as exc:
                swaps[label] = {"status": "invalid_input", "message": str(exc), "profile": None}
                continue
            swaps[label] = guard(stage, sid, lambda: solve_route(cache, sid, stage, "bvp", m, cfg.options("bvp"), cfg,
                                                                   not compute), cfg.log)
    return {"factors": {k: v for k, v in row.items() if k != "notes"}, "notes": row["notes"], "routes": routes,
            "errors": cmpr.region_errors(dem, routes), "swaps": swaps, "swap_errors": cmpr.region_errors(dem, swaps)}


def EKTModel_from(entry: dict[str, Any]):
    """The scene's primary model, as the sweep built it (its ``model`` dict)."""
    from continuum.model import EKTModel

    return EKTModel(**entry["model"])


def swap_table(scene_id: str, entry: dict[str, Any], cal: dict[str, Any]) -> list[dict[str, Any]]:
    """Core relative rms of ν, T, u of the B2 variant: printed laws, each law calibrated alone,
    all calibrated; one row per step."""
    def core(errs, name):
        e = (errs or {}).get(name, {}).get("core", {})
        return {f: (e.get(f) or {}).get("rel_rms") for f in ("nu", "T", "u")}

    rows = []
    printed = f"bvp ({SWAP_VARIANT})"
    steps = [("printed laws", printed, entry.get("dem_bc_errors"), entry.get("dem_bc_routes"))]
    steps += [(f"{k} calibrated", f"bvp ({SWAP_VARIANT}, {k} calibrated)", cal.get("swap_errors"), cal.get("swaps"))
              for k in FACTOR_OF.values()]
    steps += [("all calibrated", f"bvp (calibrated, {SWAP_VARIANT})", cal.get("errors"), cal.get("routes"))]
    for label, name, errs, routes in steps:
        st = ((routes or {}).get(name) or {}).get("status")
        rows.append({"scenario": scene_id, "step": label, "status": st,
                     **({f"core_rel_rms_{f}": v for f, v in core(errs, name).items()} if st == "ok" else {})})
    return rows
