"""DEM core: run chute-flow scenarios through a fidelity ladder with an engine (YADE or LAMMPS).

Units d = ρ_p = g = 1. Layout (one job per module; engines in their own folders):

- `engine` — the engine interface (`Engine`, `SegmentResult`, the subprocess runner);
  `yade/` and `lammps/` — the two engines (`YadeEngine`, `LammpsEngine`, their calibrations).
- `run/` — one run: settle → tilt → steady → average, checkpoints, resume, provenance (one
  module per job: typed state, run directory, phase machine, averaging window, statistics, ...).
- `fidelity` — the ladder of levels; `contact` — contact parameters from e_n and k_n.
- `steady` — the steady-state test and the one estimator of the error of a time mean.
- `regions` — the one definition of the flow height h and of the base/core/top regions.
- `profiles` — quick slab profiles for the stopping rule; `agreement` — engine agreement tables.
- `chunks` — partial averages: an averaging window kept across stops whose snapshots are lost.
- `cost` — predicted cost of a run from committed measured rates; `executor` — parallel sweeps.

Public API:

- `run_scenario(scenario, fidelity, *, engine, root="runs", resume=True, timeout_s=None,
  progress=True, start_from=None) -> RunResult`.
- `result_dir(scenario_id, fidelity, root, engine_name)` — ``<root>/<engine>/<id>/<fidelity>/``.
- `predict_cost(scenario, fidelity, engine) -> dict(seconds, steps, ...)`.
- `harness.dem.executor.make_engine(name, ranks)`, `map_scenarios(tasks, jobs, scheduler=None)`.
"""

from .cost import predict_cost
from .run import STATUSES, RunResult, result_dir, run_scenario

__all__ = ["run_scenario", "result_dir", "RunResult", "STATUSES", "predict_cost"]
