"""What one run is: the scenario, its effective scene at the level, the level, the contacts and
the engine (`RunSpec`), and the fingerprint that decides whether a saved checkpoint still fits.

Units d = ρ_p = g = 1 (times in (d/g)^½).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any

from continuum.fileio import json_clean

#: Fidelity fields that change the simulated physics (and so invalidate a checkpoint).
PHYSICAL_FIDELITY_FIELDS = ("name", "tile", "kn")


@dataclass(frozen=True)
class RunSpec:
    """The fixed inputs of a run (`harness.dem.run.phases.run_scenario` builds it)."""

    #: the `harness.scenarios.Scenario` as named, and its scene at this level (`Fidelity.apply`)
    sc: Any
    eff: Any
    #: the level (`harness.dem.fidelity.Fidelity`): run lengths, tolerances, segment length
    fid: Any
    #: contact parameters (`harness.dem.contact.ContactParameters`), with the time step ``dt``
    contact: Any
    #: the engine the segments run on (`harness.dem.engine.Engine`)
    engine: Any
    #: (d/g)^½ of tilted flow watched after the first ordering (0: stop there)
    past_ordering: float = 0.0

    @property
    def label(self) -> str:
        """``<scenario>/<level>``, the progress lines' prefix."""
        return f"{self.sc.id}/{self.fid.name}"

    @property
    def t_eps(self) -> float:
        """Tolerance of time comparisons: engines stop a segment within half a time step of its target."""
        return 0.5 * self.contact.dt + 1e-9

    def fingerprint(self) -> str:
        """What a checkpoint's physics depends on: the effective scene, the contacts, and the
        level's physical settings (tile, k_n). Lifecycle settings (windows, tolerances, caps) are
        re-read on resume, so a better steady-state test never discards a long run."""
        fd = self.fid.to_dict()
        d = {"scenario": self.eff.digest(), "contact": self.contact.to_dict(),
             "fidelity": {k: fd[k] for k in PHYSICAL_FIDELITY_FIELDS}}
        return hashlib.sha256(json.dumps(json_clean(d), sort_keys=True).encode()).hexdigest()
