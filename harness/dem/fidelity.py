"""The fidelity ladder of DEM runs: how a paper scenario is scaled to what a machine can afford.

Units d = ρ_p = g = 1 (times in (d/g)^½). A level may shrink the periodic basal tile (the hold-up
M = N π/6/(l_x l_y) is kept, so the flow depth is the paper's), soften the contacts (k_n in m g/d;
Δt = t_c/50 follows), and sets the run lengths and tolerances of the lifecycle:

- settle: vertical gravity until KE per flowing sphere < ``settle_ke`` (or ``settle_t_max``).
- flow: tilted gravity; every ``segment_t`` the steady-state test (`harness.dem.steady`) is run
  on the trailing ``steady_window``; gives up (status ``not_steady``) after ``flow_t_max``.
- average: snapshots every ``snapshot_dt`` until the block-averaged standard error of the core
  ν, u, T is below ``avg_tol`` (relative), after at least ``avg_t_min``, at most ``avg_t_max``.

Sidewall scenarios keep their channel width l_y (it sets the wall friction term 2 μ_w/l_y);
only the periodic length l_x is shrunk.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any


@dataclass(frozen=True)
class Fidelity:
    name: str
    description: str
    tile: tuple[float, float] | None  # largest (l_x, l_y) kept; None = the scenario's tile
    kn: float | None  # pair k_n in m g/d; None = the scenario's (paper: 2e5)
    settle_t_max: float
    settle_ke: float
    flow_t_min: float
    flow_t_max: float
    steady_window: float
    steady_tol: float
    avg_t_min: float
    avg_t_max: float
    avg_tol: float
    snapshot_dt: float
    log_dt: float
    segment_t: float
    timeout_s: float | None = None

    def __post_init__(self) -> None:
        for k in ("settle_t_max", "flow_t_max", "steady_window", "avg_t_max", "snapshot_dt", "log_dt", "segment_t"):
            if not getattr(self, k) > 0:
                raise ValueError(f"fidelity {self.name}: {k} must be > 0; got {getattr(self, k)!r}")
        if not (0 < self.steady_tol < 1 and 0 < self.avg_tol < 1):
            raise ValueError(f"fidelity {self.name}: steady_tol and avg_tol must be in (0, 1)")
        if self.snapshot_dt < self.log_dt:
            raise ValueError(f"fidelity {self.name}: snapshot_dt must be >= log_dt")
        # The engine scripts count snapshots within a segment: a segment shorter than snapshot_dt
        # would write none, one not a whole multiple would space them unevenly across its ends.
        r = self.segment_t / self.snapshot_dt
        if round(r) < 1 or abs(r - round(r)) > 1e-9 * r:
            raise ValueError(f"fidelity {self.name}: segment_t must be a whole multiple of snapshot_dt "
                             f"({self.snapshot_dt:g} (d/g)^1/2); got {self.segment_t:g}")
        if self.steady_window > self.flow_t_max:
            raise ValueError(f"fidelity {self.name}: steady_window must be <= flow_t_max")

    def apply(self, scenario):
        """The scenario as this level runs it (tile shrunk at constant hold-up, k_n softened)."""
        lx, ly = scenario.lx, scenario.ly
        if self.tile is not None:
            lx = min(lx, self.tile[0])
            if not scenario.sidewalls:
                ly = min(ly, self.tile[1])
        r = (lx * ly) / (scenario.lx * scenario.ly)
        return scenario.with_(
            lx=lx, ly=ly,
            n_flowing=max(1, int(round(scenario.n_flowing * r))),
            n_base=int(round(scenario.n_base * r)),
            kn=self.kn if self.kn is not None else scenario.kn,
        )

    def with_(self, **changes: Any) -> "Fidelity":
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


LADDER: dict[str, Fidelity] = {
    f.name: f
    for f in (
        Fidelity(
            "smoke", "tests: 5 x 5 d tile, k_n = 1e4 m g/d, short windows (about a minute)",
            tile=(5.0, 5.0), kn=1.0e4, settle_t_max=6.0, settle_ke=2e-3, flow_t_min=4.0, flow_t_max=16.0,
            steady_window=8.0, steady_tol=0.10, avg_t_min=3.0, avg_t_max=6.0, avg_tol=0.10,
            snapshot_dt=0.5, log_dt=0.1, segment_t=8.0,
        ),
        Fidelity(
            "quick", "default validate --all: 10 x 5 d tile, k_n = 2e4 m g/d",
            tile=(10.0, 5.0), kn=2.0e4, settle_t_max=15.0, settle_ke=1e-3, flow_t_min=40.0, flow_t_max=400.0,
            steady_window=40.0, steady_tol=0.03, avg_t_min=20.0, avg_t_max=200.0, avg_tol=0.02,
            snapshot_dt=1.0, log_dt=0.2, segment_t=20.0,
        ),
        Fidelity(
            "standard", "the paper's tile and particle number, softer contacts k_n = 2e4 m g/d",
            tile=None, kn=2.0e4, settle_t_max=20.0, settle_ke=1e-3, flow_t_min=60.0, flow_t_max=600.0,
            steady_window=60.0, steady_tol=0.02, avg_t_min=40.0, avg_t_max=300.0, avg_tol=0.01,
            snapshot_dt=1.0, log_dt=0.2, segment_t=20.0,
        ),
        Fidelity(
            "paper", "the paper's parameters: full tile, k_n = 2e5 m g/d, dt = t_c/50",
            tile=None, kn=None, settle_t_max=20.0, settle_ke=1e-3, flow_t_min=100.0, flow_t_max=800.0,
            steady_window=100.0, steady_tol=0.01, avg_t_min=100.0, avg_t_max=500.0, avg_tol=0.01,
            snapshot_dt=2.0, log_dt=0.2, segment_t=10.0,
        ),
    )
}

#: Order of the ladder, shortest first ("next level up" = the following entry).
ORDER = tuple(LADDER)


def get(name_or_fidelity: "str | Fidelity") -> Fidelity:
    if isinstance(name_or_fidelity, Fidelity):
        return name_or_fidelity
    try:
        return LADDER[name_or_fidelity]
    except KeyError:
        raise ValueError(f"fidelity must be one of {', '.join(ORDER)}; got {name_or_fidelity!r}") from None
