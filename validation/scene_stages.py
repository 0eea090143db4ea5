"""The stages of one scene, in the order its data flows: DEM data → DEM analyses → the DEM's
boundary values for the continuum → continuum model → continuum routes → comparisons.

Each stage is a function of the scene's inputs (`SceneInputs`) and of the results of earlier
stages, named by the entry key it writes and by the keys it reads (``needs``). `SCENE_STAGES`
lists them in order and `run_scene` runs them top to bottom, so one scene is followed by reading
that list once, and nothing but the stages' results passes between them. A stage that does not
apply to a scene (no DEM profile, no sidewalls, one engine only) returns `SKIP` and writes
nothing; a ``guarded`` stage that raises becomes a "failed" record with its message
(`validation.stage_continuum.guard`), so one failing analysis never sinks the scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from continuum.model import EKTModel

from . import stage_compare as cmpr
from .cache import Cache
from .config import ValidateConfig
from .stage_continuum import continuum_for_scenario, guard, with_dem_boundaries
from .stage_dem import dem_stage

__all__ = ["SceneInputs", "Stage", "SCENE_STAGES", "SKIP", "run_scene", "scenario_dict"]

OTHER_ENGINE = {"lammps": "yade", "yade": "lammps"}


class _Skip:
    def __repr__(self) -> str:
        return "SKIP"


#: What a stage returns when it does not apply to the scene: its key is then not written.
SKIP = _Skip()


@dataclass(frozen=True)
class SceneInputs:
    """What every stage of one scene may read besides earlier results: the stage cache, the
    scene, the sweep's options, the DEM runs this sweep made (by engine and scene), whether to
    compute what the cache lacks, and another scene's entry whose routes are reused when its
    model equals this one's (a scene variant that changes only the DEM)."""

    cache: Cache
    sc: Any
    cfg: ValidateConfig
    runs: dict[str, dict[str, Any]]
    compute: bool
    same_model: dict[str, Any] | None = None


@dataclass(frozen=True)
class Stage:
    """One stage: ``fn(inputs, *[entry[k] for k in needs])`` writes ``entry[key]``."""

    key: str
    fn: Callable[..., Any]
    needs: tuple[str, ...] = ()
    guarded: bool = False
    doc: str = ""


def scenario_dict(sc) -> dict[str, Any]:
    """The scene as the report shows it: its parameters, effects and the glued layer both sides
    describe (`harness.base_layer`)."""
    out = {"id": sc.id, "en": sc.en, "theta": sc.theta, "sidewalls": bool(sc.sidewalls),
           "n_flowing": getattr(sc, "n_flowing", None),
           "effects": list(sc.effects()) if hasattr(sc, "effects") else []}
    if hasattr(sc, "base_gap"):
        out.update(n_base=sc.n_base, lx=sc.lx, ly=sc.ly, edge_gap_stated=sc.edge_gap,
                   base_gap_measured=sc.base_gap("measured"))
    return out


def _has_profile(dem: dict[str, Any] | None) -> bool:
    return (dem or {}).get("profile") is not None


# -- DEM data ------------------------------------------------------------------------------------

def dem_engines(i: SceneInputs) -> dict[str, dict[str, Any]]:
    """The scene's DEM data per engine of the sweep (a fresh run or the committed entry), plus the
    other engine's committed data where it exists (for the agreement table)."""
    cfg, sc = i.cfg, i.sc
    out = {e: guard(f"dem_{e}", sc.id, lambda: dem_stage(i.cache, sc, cfg.for_engine(e), i.runs[e].get(sc.id),
                                                         cache_only=not i.compute), cfg.log)
           for e in cfg.engines}
    if len(cfg.engines) == 1:
        other = OTHER_ENGINE[cfg.engine]
        d = guard(f"dem_{other}", sc.id, lambda: dem_stage(i.cache, sc, cfg.for_engine(other), None, cache_only=True),
                  cfg.log)
        if d.get("profile") is not None:
            out[other] = d
    return out


def primary_dem(i: SceneInputs, engines: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The DEM data of the sweep's first engine: what the continuum is compared with."""
    return engines[i.cfg.engines[0]]


# -- DEM analyses --------------------------------------------------------------------------------

def engine_agreement(i: SceneInputs, engines: dict[str, dict[str, Any]]):
    """LAMMPS against YADE on this scene, where both have data."""
    return cmpr.engine_agreement(engines) if len(engines) == 2 else SKIP


def wall_fit(i: SceneInputs, dem: dict[str, Any]):
    """μ_w measured in a sidewall scene's DEM (None without a profile); not a sidewall scene: SKIP."""
    if not i.sc.sidewalls:
        return SKIP
    return cmpr.wall_fit(i.sc, dem) if _has_profile(dem) else None


def energy_budget(i: SceneInputs, dem: dict[str, Any]):
    """The DEM's fluctuation-energy budget (eq. 20 term by term)."""
    return cmpr.energy_budget(i.sc, dem) if _has_profile(dem) else SKIP


def top_layer(i: SceneInputs, dem: dict[str, Any]):
    """The top of the collisional layer against eqs. 36–38, and the top handed to the continuum."""
    return cmpr.top_layer(i.sc, dem) if _has_profile(dem) else SKIP


def constitutive(i: SceneInputs, dem: dict[str, Any]):
    """The constitutive laws tested pointwise against the DEM (periodic flows only: a sidewall
    profile is spanwise averaged)."""
    return cmpr.constitutive(i.sc, dem) if _has_profile(dem) and not i.sc.sidewalls else SKIP


def dem_boundaries(i: SceneInputs, dem: dict[str, Any], top: dict[str, Any] | None):
    """The DEM's boundary values for the continuum: the measured top (`harness.top_layer.sharp_top`,
    through the top-layer analysis) and the base values (`stage_compare.base_values`)."""
    if not _has_profile(dem):
        return SKIP
    return {"top": (top or {}).get("measured"), "base": cmpr.base_values(dem)}


# -- the continuum ---------------------------------------------------------------------------------

def continuum_model(i: SceneInputs, fit: dict[str, Any] | None) -> dict[str, Any]:
    """The scene's EKT model (the sweep's top closure; in a sidewall scene μ_w measured in its DEM)."""
    model = i.sc.model() if i.cfg.top == "printed" else i.sc.model().with_(top=i.cfg.top)
    if fit and math.isfinite(fit["mu_w"]) and fit["mu_w"] > 0:
        model = model.with_(mu_w=float(fit["mu_w"]))
    return model.to_dict()


def _reused(i: SceneInputs, model: dict[str, Any]) -> bool:
    s = i.same_model
    return s is not None and s.get("model") == model and bool(s.get("routes"))


def routes(i: SceneInputs, model: dict[str, Any]) -> dict[str, Any]:
    """Every continuum route of the sweep on the scene's model (reused from ``same_model`` when
    that scene's model is the same)."""
    if _reused(i, model):
        return i.same_model["routes"]
    return continuum_for_scenario(i.cache, i.sc.id, EKTModel(**model), i.cfg, cache_only=not i.compute)


def routes_of(i: SceneInputs, model: dict[str, Any]):
    """The scene whose routes were reused, if any."""
    return i.same_model["scenario"]["id"] if _reused(i, model) else SKIP


def dem_bc_routes(i: SceneInputs, model: dict[str, Any], bounds: dict[str, Any] | None):
    """BVP and FiPy with the DEM's own boundary values (and the full_pressure top)."""
    if bounds is None:
        return SKIP
    return with_dem_boundaries(i.cache, i.sc.id, EKTModel(**model), bounds["top"], bounds["base"], i.cfg,
                               cache_only=not i.compute)


# -- comparisons -----------------------------------------------------------------------------------

def errors(i: SceneInputs, dem: dict[str, Any], rts: dict[str, Any]) -> dict[str, Any]:
    """Each route against the DEM, region by region."""
    return cmpr.region_errors(dem, rts)


def bvp_vs_fipy(i: SceneInputs, rts: dict[str, Any]) -> dict[str, Any]:
    """The two continuum routes against each other."""
    return cmpr.bvp_vs_fipy(rts)


def dem_bc_errors(i: SceneInputs, dem: dict[str, Any], rts: dict[str, Any] | None):
    """The DEM-boundary routes against the DEM, region by region."""
    return SKIP if rts is None else cmpr.region_errors(dem, rts)


#: The stages of one scene, in order (each reads only the keys it names).
SCENE_STAGES: tuple[Stage, ...] = (
    Stage("dem_engines", dem_engines),
    Stage("dem", primary_dem, ("dem_engines",)),
    Stage("engine_agreement", engine_agreement, ("dem_engines",), guarded=True),
    Stage("wall_fit", wall_fit, ("dem",)),
    Stage("model", continuum_model, ("wall_fit",)),
    Stage("routes", routes, ("model",)),
    Stage("routes_of", routes_of, ("model",)),
    Stage("errors", errors, ("dem", "routes")),
    Stage("bvp_vs_fipy", bvp_vs_fipy, ("routes",)),
    Stage("energy_budget", energy_budget, ("dem",), guarded=True),
    Stage("top_layer", top_layer, ("dem",), guarded=True),
    Stage("constitutive", constitutive, ("dem",), guarded=True),
    Stage("dem_boundaries", dem_boundaries, ("dem", "top_layer")),
    Stage("dem_bc_routes", dem_bc_routes, ("model", "dem_boundaries")),
    Stage("dem_bc_errors", dem_bc_errors, ("dem", "dem_bc_routes")),
)


def run_scene(inputs: SceneInputs, stages: tuple[Stage, ...] = SCENE_STAGES) -> dict[str, Any]:
    """The scene's entry: ``scenario`` (`scenario_dict`) and every stage's result by its key."""
    entry: dict[str, Any] = {"scenario": scenario_dict(inputs.sc)}
    for st in stages:
        args = [entry.get(k) for k in st.needs]

        def call(st=st, args=args):
            return st.fn(inputs, *args)

        out = guard(st.key, inputs.sc.id, call, inputs.cfg.log) if st.guarded else call()
        if out is not SKIP:
            entry[st.key] = out
    return entry
