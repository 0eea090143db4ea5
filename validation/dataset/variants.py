"""Scene variants in the data set: the committed entries of scenes that vary a paper scene
(the variants themselves: `harness.scenarios.variants_of`), read beside their parent scene,
never in its place.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from harness import scenarios

from .files import RESULTS_DIR
from .entry import entry_of


#: Scene variants' folder and their discovery live with the scenes (`harness.scenarios`); kept
#: here under their earlier names for the data set's callers.
VARIANT_SCENARIOS = scenarios.VARIANT_DIR
variant_scenarios = scenarios.variants_of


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
