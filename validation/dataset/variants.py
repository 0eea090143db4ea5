"""Scene variants in the data set: entries of scenes that vary a paper scene
(``validation/scenarios/variants/*.toml``; a variant's id is its parent's id plus a suffix),
read beside their parent scene, never in its place.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from harness import layout

from .files import RESULTS_DIR
from .entry import entry_of


#: Scenario variants (``validation/scenarios/variants/*.toml``): a variant's id is its parent
#: scene's id plus a suffix (``en0.7-th24-base130`` varies ``en0.7-th24``).
VARIANT_SCENARIOS = layout.SCENARIO_DIR / "variants"


def variant_scenarios(parent_ids, variants_dir: str | Path | None = None) -> list[tuple[Any, str]]:
    """(scenario, parent id) of every scenario variant in ``variants_dir`` (default
    `VARIANT_SCENARIOS`) whose id extends one of ``parent_ids`` by ``-suffix`` (the parent: the
    longest such id)."""
    from harness import scenarios as sc_mod

    d = Path(VARIANT_SCENARIOS if variants_dir is None else variants_dir)
    if not d.is_dir():
        return []
    out = []
    for sc in sc_mod.load_all(d):
        parents = [p for p in parent_ids if sc.id.startswith(p + "-")]
        if parents:
            out.append((sc, max(parents, key=len)))
    return out


def variant_profiles(parent_ids, fidelity: str, engines, results_root: str | Path = RESULTS_DIR,
                     variants_dir: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """{variant id: {parent, engine, status, profile (w = 1 + eq. 17), description}} of every
    scenario variant (`variant_scenarios`) whose committed entry at ``fidelity`` has profiles."""
    out = {}
    for sc, parent in variant_scenarios(parent_ids, variants_dir):
        for eng in engines:
            e, _ = entry_of(results_root, fidelity, eng, sc)
            if e is not None and "w1" in e.profiles:
                out[sc.id] = {"parent": parent, "engine": eng, "status": e.status.get("status"),
                              "profile": e.profiles["w1"], "description": sc.description}
                break
    return out
