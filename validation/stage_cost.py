"""Accuracy-against-cost stage of ``harness validate``: continuum knob sweeps and the DEM ladder.

Continuum: the BVP tolerance and the FiPy grid, each solve's error against the finest converged
level. DEM ladder: one scenario at every fidelity level that has data (committed or
local), each level's difference from the paper level in core ν, T, u, u_b, Q_b and h, with the
error bar sqrt(se_level² + se_paper²), against wall time and particle-steps.
"""

from __future__ import annotations

import math
from typing import Any, Iterable

from continuum.model import EKTModel

from . import compare
from .cache import Cache
from .config import ValidateConfig
from .stage_continuum import guard, solve_route
from .stage_dem import dem_stage

BVP_TOLS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)  # coarse → fine
FIPY_CELLS = (25, 50, 100, 200, 400)
#: Quantities of the DEM ladder (dem_numbers keys; each has a ``*_se``).
LADDER_QUANTITIES = ("nu_core", "T_core", "u_core", "u_b", "Q_b", "h")
#: Level every DEM level is compared with.
LADDER_REFERENCE = "paper"


def _max_err(a: dict[str, Any] | None, b: dict[str, Any] | None) -> float:
    if not a or not b or a.get("profile") is None or b.get("profile") is None:
        return float("nan")
    d = compare.profile_difference(a["profile"], b["profile"])
    return max(d["nu"], d["T"], d["u"])


def knob_sweep(cache: Cache, model: EKTModel, case: str, cfg: ValidateConfig, route: str, knob: str,
               option: str, values: tuple, cache_only: bool = False) -> list[dict[str, Any]]:
    """Solve ``model`` at each value of one fidelity knob; error against the finest converged value.

    ``values`` run from coarse to fine; the reference is the finest value whose solve is "ok" (a
    failed finest solve — e.g. the BVP at tol 1e-8, max nodes — must not blank the whole sweep).
    """
    sols = {}
    for k, v in enumerate(values, 1):
        stage = f"cost_{route}_{knob}{v:g}"
        if not cache_only and not cfg.planning:
            cfg.log(f"cost sweep {route} {knob}: {k}/{len(values)}")
        sols[v] = guard(stage, case, lambda: solve_route(cache, case, stage, route, model, {**cfg.options(route), option: v},
                                                         cfg, cache_only=cache_only), cfg.log)
    if cfg.planning and any(s.get("status") == "planned" for s in sols.values()):
        return [dict(route=route, knob=knob, value=v, **sols[v]) for v in values]  # the pass's, never reported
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
        rows += knob_sweep(cache, model, case, cfg, "bvp", "tol", "tol", BVP_TOLS, cache_only)
    if "fipy" in cfg.routes:
        rows += knob_sweep(cache, model, case, cfg, "fipy", "cells", "cells", FIPY_CELLS, cache_only)
    return [r for r in rows if r["status"] != "not_run"]


def dem_ladder(cache: Cache, scenarios: list, levels: Iterable[str], cfg: ValidateConfig) -> list[dict[str, Any]]:
    """One row per (scenario, level, quantity) with DEM data at that level and at the paper level.

    Row: value, se, the paper level's value and se, ``difference`` (level − paper), its error bar
    ``sigma`` = sqrt(se² + se_paper²), wall_s and particle_steps of the level's run, and
    ``wall_s_chain``/``particle_steps_chain``: the same with the runs it continues (a flow averaged
    again from its own end state, `harness.dem.cost.chain_cost`), what the level's answer cost.
    """
    rows = []
    levels = list(levels)
    for sc in scenarios:
        found = {}
        for lev in levels:
            r = dem_stage(cache, sc, cfg.at_level(lev), None, cache_only=True)
            if r.get("status") in ("ok", "not_steady") and r.get("profile") is not None:
                found[lev] = r
        ref = found.get(LADDER_REFERENCE)
        if ref is None or len(found) < 2:
            continue
        for lev, r in found.items():
            for q in LADDER_QUANTITIES:
                v, se = r.get(q), r.get(f"{q}_se")
                pv, pse = ref.get(q), ref.get(f"{q}_se")
                diff = v - pv if v is not None and pv is not None else float("nan")
                sig = math.hypot(se, pse) if se is not None and pse is not None else float("nan")
                rows.append(dict(scenario=sc.id, engine=cfg.engine, level=lev, quantity=q, value=v, se=se,
                                 paper=pv, paper_se=pse, difference=diff, sigma=sig,
                                 rel_difference=diff / abs(pv) if pv else float("nan"),
                                 wall_s=r.get("wall_s"), particle_steps=r.get("particle_steps"),
                                 wall_s_chain=r.get("wall_s_chain") or r.get("wall_s"),
                                 particle_steps_chain=r.get("particle_steps_chain") or r.get("particle_steps"),
                                 status=r.get("status")))
    return rows


def ladder_cost_rows(ladder: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The ladder as rows of the accuracy-vs-cost table: the largest |relative difference| from
    the paper level over the core ν, T, u and u_b (h and Q_b are in the ladder table)."""
    by = {}
    for r in ladder:
        if r["level"] == LADDER_REFERENCE or r["quantity"] not in ("nu_core", "T_core", "u_core", "u_b"):
            continue
        k = (r["scenario"], r["engine"], r["level"])
        by.setdefault(k, []).append(r)
    out = []
    for (sid, eng, lev), rs in by.items():
        errs = [abs(r["rel_difference"]) for r in rs if r["rel_difference"] is not None and math.isfinite(r["rel_difference"])]
        out.append(dict(route=f"DEM {eng}", knob="fidelity", value=lev, wall_s=rs[0]["wall_s_chain"],
                        particle_steps=rs[0]["particle_steps_chain"], error=max(errs) if errs else float("nan"),
                        error_kind=f"max rel. diff. of core nu, T, u and u_b vs {LADDER_REFERENCE} level",
                        status=rs[0]["status"], case=sid))
    return out


#: Continuum cost-sweep case when no paper scenario has a steady BVP solution: e_n = 0.5, θ = 24°
#: with the top shear stress ×10, where the BVP route has a verified dense-core solution.
COST_FALLBACK = dict(en=0.5, theta_deg=24.0, top_shear_scale=10.0)


def cost_case(results: dict[str, Any]) -> tuple[EKTModel, str]:
    """The case for the continuum cost sweep: the first paper scenario the BVP solved, else `COST_FALLBACK`."""
    for sid, e in results["scenarios"].items():
        if e["routes"].get("bvp", {}).get("status") == "ok":
            return EKTModel(**e["model"]), f"cost-{sid}"
    return EKTModel(**COST_FALLBACK), "cost-en0.5-th24-top_shear_scale10"
