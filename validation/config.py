"""Options of one ``harness validate`` sweep (`ValidateConfig`), shared by every stage module.

Defaults are the newcomer's main job (``./scripts/validate`` = ``harness validate --all``): DEM
at the paper's fidelity from LAMMPS, read from the committed data set in ``validation/results``
(no engine is started); every continuum route computed fresh. Re-simulating is explicit:
``--resimulate`` (or ``--force``) reruns DEM where data exists, ``--simulate-missing`` runs the
scenes that have none.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from harness import layout

#: Routes of a default sweep: the EKT routes, then the baselines (skipped where not installed).
DEFAULT_ROUTES = ("algebraic", "bvp", "fipy", "mu_i", "ngf")
DEFAULT_FIDELITY = "paper"
DEFAULT_ENGINE = "lammps"
RESULTS_DIR = layout.RESULTS_DIR


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


@dataclass
class ValidateConfig:
    """Options of one ``harness validate`` sweep."""

    fidelity: str = DEFAULT_FIDELITY
    routes: tuple[str, ...] = ("algebraic", "bvp", "fipy")
    jobs: int = 2
    scheduler: str | None = None
    force: bool = False
    resimulate: bool = False
    simulate_missing: bool = False
    dem: bool = True
    engine: str = DEFAULT_ENGINE
    existence: bool = True
    cost: bool = True
    out: Path = Path("report")
    cache_root: Path = Path("runs/validate")
    dem_root: Path = Path("runs")
    results_root: Path = RESULTS_DIR
    max_particles: int = 4000
    existence_time_limit_s: float = 900.0
    route_options: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: Top closure of each scenario's primary EKT model (`continuum.boundary.TOP_CLOSURES`);
    #: "printed" as in the paper. The full_pressure and DEM-measured tops are always added as variants.
    top: str = "printed"
    existence_en: tuple[float, ...] = (0.5, 0.6, 0.7)
    #: Routes whose θ_max search runs in the sweep; the BVP and FiPy maps per closure are long
    #: computations committed under validation/results (existence_<route>_<closure>.csv) and shown as such.
    existence_routes: tuple[str, ...] = ("algebraic",)
    log: Callable[[str], None] = _stderr
    #: Set by `validation.pipeline` for its planning pass: a solve that misses the cache is not run
    #: but returned as a "planned" result carrying its `validation.stage_continuum.SolveSpec`;
    #: the pipeline collects those from the pass's results and runs them in parallel.
    planning: bool = False
    #: Stage keys solved afresh in this sweep (``--force`` does not redo them a second time).
    fresh: set = field(default_factory=set)

    @property
    def engines(self) -> tuple[str, ...]:
        """DEM engines of this sweep: ``engine``, or LAMMPS and YADE for "both" (the default engine first)."""
        if self.engine == "both":
            return (DEFAULT_ENGINE, "yade") if DEFAULT_ENGINE == "lammps" else ("yade", "lammps")
        return (self.engine,)

    def for_engine(self, engine: str) -> "ValidateConfig":
        return ValidateConfig(**{**self.__dict__, "engine": engine})

    def at_level(self, fidelity: str) -> "ValidateConfig":
        return ValidateConfig(**{**self.__dict__, "fidelity": fidelity})

    def options(self, route: str) -> dict[str, Any]:
        return dict(self.route_options.get(route, {}))
