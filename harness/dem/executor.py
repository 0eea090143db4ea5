"""Parallel sweeps of independent DEM runs: local threads or a Dask distributed cluster.

Each task is one `run_scenario` call; the heavy work happens in the YADE subprocess, so the
local executor uses threads (``jobs`` YADE processes side by side, each ``-j1``). The Dask
executor submits the same picklable tasks to a cluster (``scheduler`` = address such as
``tcp://host:8786``, or a ``distributed.Client``); every worker needs this package and YADE
installed and a shared ``root`` directory (or collect the result directories afterwards).
Failures never propagate: every task returns a `RunResult`.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from .run import RunResult, result_dir, run_scenario


@dataclass(frozen=True)
class RunTask:
    """Arguments of one `run_scenario` call (picklable)."""

    scenario: Any  # Scenario or id
    fidelity: Any = "smoke"  # name or Fidelity
    root: str = "runs"
    resume: bool = True
    timeout_s: float | None = None
    start_from: Any = None  # (scenario, fidelity), a directory, or a harness.dem.run.StateStart
    progress: bool = False
    engine: str = "yade"
    ranks: int = 1
    start_engine: str | None = None  # engine of the start_from run, when another one
    past_ordering: float = 0.0  # (d/g)^1/2 of flow watched past the first ordering (run_scenario)


ENGINES = ("yade", "lammps")


def make_engine(name: str = "yade", ranks: int = 1):
    """The DEM engine object by name: YADE (``ranks`` = OpenMP threads) or LAMMPS (MPI ranks)."""
    if ranks < 1:
        raise ValueError(f"ranks must be >= 1; got {ranks}")
    if name == "yade":
        from .yade import YadeEngine

        return YadeEngine(threads=ranks)
    if name == "lammps":
        from .lammps import LammpsEngine

        return LammpsEngine(ranks=ranks)
    raise ValueError(f"engine must be one of {', '.join(ENGINES)}; got {name!r}")


def run_task(task: RunTask) -> RunResult:
    """Run one task; any unexpected exception becomes a ``failed`` result with its message."""
    try:
        return run_scenario(task.scenario, task.fidelity, root=task.root, resume=task.resume,
                            timeout_s=task.timeout_s, progress=task.progress, start_from=task.start_from,
                            engine=make_engine(task.engine, task.ranks),
                            start_engine=make_engine(task.start_engine) if task.start_engine else None,
                            past_ordering=task.past_ordering)
    except Exception as exc:  # noqa: BLE001 - one broken task must not sink a sweep
        sid = getattr(task.scenario, "id", str(task.scenario))
        fname = getattr(task.fidelity, "name", str(task.fidelity))
        d = result_dir(sid, fname, task.root, task.engine)
        if isinstance(exc, OSError):
            return _os_failure(exc, d, sid, fname)
        return RunResult("failed", str(d), message=f"{type(exc).__name__}: {exc}",
                         scenario=sid, fidelity=fname, failure="exception")


def _os_failure(exc: OSError, run_dir, sid: str, fname: str) -> RunResult:
    """A run stopped by the operating system (disk full, permissions): the file it names (or the
    run folder), and what the saved state still holds - the run resumes from it when run again."""
    import json
    from pathlib import Path

    try:
        st = json.loads((Path(run_dir) / "state.json").read_text())
    except (OSError, ValueError):
        st = {}
    where = exc.filename or f"a file under {run_dir}"
    saved = (f"the saved state (t = {float(st['t']):.4g} (d/g)^1/2, segment {st.get('segment')}, "
             f"{int(st.get('steps') or 0)} steps) is intact: free the space and run again to resume from it"
             if st.get("t") is not None else "no state was saved yet: run again when the cause is fixed")
    msg = f"OSError: [Errno {exc.errno}] {exc.strerror or exc} while writing {where}; {saved}"
    steps, wall = int(st.get("steps") or 0), float(st.get("wall_s") or 0.0)
    return RunResult("failed", str(run_dir), steps=steps, wall_s=wall, steps_per_s=steps / wall if wall > 0 else 0.0,
                     message=msg, scenario=sid, fidelity=fname, failure="os_error")


class LocalExecutor:
    def __init__(self, jobs: int = 1):
        if jobs < 1:
            raise ValueError(f"jobs must be >= 1; got {jobs}")
        self.jobs = jobs

    def map(self, fn: Callable, tasks: Sequence) -> list:
        if self.jobs == 1:
            return [fn(t) for t in tasks]
        with ThreadPoolExecutor(max_workers=self.jobs) as pool:
            return list(pool.map(fn, tasks))


class DaskExecutor:
    def __init__(self, scheduler):
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - depends on the optional extra
            raise ValueError("--scheduler needs Dask: pip install 'ekt-harness[dask]'") from exc
        self._own = not isinstance(scheduler, Client)
        self.client = Client(scheduler) if self._own else scheduler

    def map(self, fn: Callable, tasks: Sequence) -> list:
        try:
            futures = self.client.map(fn, list(tasks), pure=False)
            return self.client.gather(futures)
        finally:
            if self._own:
                self.client.close()


def make_executor(jobs: int = 1, scheduler=None):
    return DaskExecutor(scheduler) if scheduler else LocalExecutor(jobs)


def map_scenarios(tasks: Sequence[RunTask], jobs: int = 1, scheduler=None,
                  fn: Callable[[RunTask], RunResult] = run_task) -> list[RunResult]:
    """Run independent tasks concurrently; results in the order of ``tasks``."""
    return make_executor(jobs, scheduler).map(fn, tasks)
