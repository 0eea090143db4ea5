"""One DEM run of one scenario at one fidelity: settle → tilt → steady → average, in checkpointed
segments that a killed run resumes from.

Units d = ρ_p = g = 1 (times in (d/g)^½). One job per module, lowest first (each imports only
those above it; code outside this package imports this front door only):

- `state` — `RunState`, the typed persistent state (``state.json``, byte-compatible across versions).
- `spec` — `RunSpec`, the run's fixed inputs, and the fingerprint a checkpoint must match.
- `result` — `RunResult` and `STATUSES`, what a run returns and ``status.json`` holds.
- `progress` — the progress lines on stderr.
- `rundir` — the run directory: layout, resume from a verified checkpoint with fall-back, rollback.
- `stats` — the stopping rule's core statistics of the averaging window.
- `window` — the averaging-window policy: restarts, cap, whole-window test, finish requests.
- `ordering` — the layering verdict: the ``ordered`` end and the ``watch`` phase.
- `start` — adopting another run's end state, or a prepared state (`StateStart`), as the start.
- `provenance` — ``provenance.json`` and ``status.json`` when a run stops.
- `phases` — the phase machine (`Run`) and its entry point `run_scenario`.

Result directory ``<root>/<engine>/<scenario_id>/<fidelity>/`` (`result_dir`; its files are
listed in `harness.dem.run.rundir`).
"""

from .phases import MAX_STARTUP_RETRIES, run_scenario
from .result import STATUSES, RunResult
from .rundir import FINISH_FILE, SCENE_FILE, result_dir
from .start import START_STATUSES, StateStart, committed_state
from .state import STATE_VERSION, RunState
from .stats import SLAB_ESTIMATOR, slab_labelled
from .window import MAX_DRIFT_RESTARTS, read_finish_request, request_finish

__all__ = [
    "run_scenario", "RunResult", "STATUSES", "result_dir", "RunState", "STATE_VERSION",
    "SCENE_FILE", "FINISH_FILE", "request_finish", "read_finish_request", "committed_state",
    "START_STATUSES", "StateStart", "MAX_STARTUP_RETRIES", "MAX_DRIFT_RESTARTS", "slab_labelled", "SLAB_ESTIMATOR",
]
