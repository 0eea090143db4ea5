"""The outcome of one run (`RunResult`): what `run_scenario` returns, ``status.json`` holds and
``harness run --json`` prints, with the statuses a run can end in.

Units d = ρ_p = g = 1 (times in (d/g)^½).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from continuum.fileio import json_clean

#: ``ordered``: the flow crystallized into sliding layers (`harness.dem.order`); the run stops there,
#: since the state is outside what a disordered-flow theory describes.
STATUSES = ("ok", "not_steady", "failed", "invalid_input", "ordered")


@dataclass
class RunResult:
    """Outcome of `run_scenario` (the object ``harness run --json`` prints)."""

    status: str
    result_dir: str
    steps: int = 0
    wall_s: float = 0.0
    steps_per_s: float = 0.0
    t_steady: float | None = None
    t_averaged: float | None = None
    message: str = ""
    scenario: str = ""
    fidelity: str = ""
    failure: str | None = None
    n_snapshots: int = 0
    core: dict = field(default_factory=dict)
    #: the last layering check (`harness.dem.order.Layering.to_dict`, plus ``t``) and, when the
    #: run is ordered, ``t_ordered``: from when its checks stayed above the threshold
    layering: dict = field(default_factory=dict)
    #: whether the averaging reached the level's tolerance on the core's relative s.e.; False
    #: for a run that stopped at its time cap short of it (status "ok" all the same: a steady
    #: flow, averaged as long as the level allows), None where the run did not average
    converged: bool | None = None

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}; got {self.status!r}")

    def to_dict(self) -> dict[str, Any]:
        return json_clean(asdict(self))
