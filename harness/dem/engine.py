"""The DEM core's engine interface: what the run lifecycle needs of an engine, and the parts
every external engine (a binary run as a subprocess) shares.

Units d = ρ_p = g = 1. `Engine` is the interface (`harness.dem.run` uses nothing else):

- ``name`` (results go to ``<root>/<name>/…``), ``checkpoint_suffix``, ``script_name``,
  ``install_hint``, ``threads`` (recorded in the provenance);
- ``available()``, ``version()``;
- ``write_script(path, scenario, fidelity_name, contact) -> sha256`` — the scene's inputs;
- ``run_segment(script, control, workdir, log_path, timeout_s, on_progress) -> SegmentResult``:
  one segment from a checkpoint to a checkpoint, driven by the control dict (``action``
  build|continue, ``load``, ``save``, ``t_end``, ``theta_deg``, ``log_dt``, ``stop_ke``,
  ``min_t``, ``snapshot_dir``, ``snapshot_dt``, ``snapshot_index``, ``energy_csv``,
  ``status_json``, ``progress_s``); it never raises for a failed simulation but classifies it.
- cross-engine starts (optional): ``export_state(checkpoint, out, workdir) -> clock`` writes a
  checkpoint's particles as ``.npz`` (pos, vel, omega, fixed; snapshot frame); an engine with
  ``imports_state`` accepts the control action ``import`` (``state``, ``state_t``, ``state_iter``).

One folder per engine implements it: `harness.dem.yade` and `harness.dem.lammps`.
"""

from __future__ import annotations

import abc
import ctypes
import os
import queue
import re
import shutil
import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

#: Failure classes of a segment. ``startup``: the engine died before its first step for a reason
#: outside the input (e.g. MPI start-up); the lifecycle retries those a bounded number of times.
FAILURES = ("crash", "timeout", "escape", "missing_output", "startup")


@dataclass
class SegmentResult:
    """Outcome of `Engine.run_segment`: ``status`` is the segment's status JSON when ``ok``."""

    ok: bool
    failure: str | None  # None or one of FAILURES
    message: str
    status: dict = field(default_factory=dict)
    returncode: int | None = None
    wall_s: float = 0.0


class Engine(abc.ABC):
    """The interface of a DEM engine (see the module docstring)."""

    name: str = "engine"
    checkpoint_suffix: str = ".ckpt"
    script_name: str = "script"
    install_hint: str = "the DEM engine is not installed"
    threads: int = 1
    #: accepts the control action ``import`` (a state another engine exported)
    imports_state: bool = False

    def export_state(self, checkpoint: Path, out: Path, workdir: Path) -> dict:
        """Write a checkpoint's particles for another engine (see the module docstring)."""
        raise NotImplementedError(f"the {self.name} engine cannot export its checkpoints to another engine")

    @abc.abstractmethod
    def available(self) -> bool:
        """Can this engine run here?"""

    @abc.abstractmethod
    def version(self) -> str:
        """The engine's version string, for the provenance."""

    @abc.abstractmethod
    def write_script(self, path: Path, scenario, fidelity_name: str, contact) -> str:
        """Write the scene's inputs (``path`` and what sits beside it); return their sha256."""

    @abc.abstractmethod
    def run_segment(self, script: Path, control: dict, workdir: Path, log_path: Path,
                    timeout_s: float | None = None,
                    on_progress: Callable[[dict], None] | None = None) -> SegmentResult:
        """Run one segment (see the module docstring); never raises for a failed simulation."""


class ExternalEngine(Engine):
    """An engine that is a binary on PATH: finding it, refusing clearly when it is missing, and
    its version (asked once per engine object).

    Subclasses set ``name``, ``install_hint``, ``executable`` (in ``__init__``), the arguments
    that make the binary print its version (``version_args``) and a regex whose first group is
    the version (``version_pattern``).
    """

    version_args: tuple[str, ...] = ("--version",)
    version_pattern = r"(\S+)"
    executable = ""
    _version: str | None = None

    def path(self) -> str | None:
        return shutil.which(self.executable)

    def available(self) -> bool:
        return self.path() is not None

    def require(self) -> str:
        p = self.path()
        if p is None:
            raise FileNotFoundError(self.install_hint)
        return p

    def version(self) -> str:
        """The binary's version string (asked once per engine object)."""
        p = self.require()
        if self._version is None:
            try:
                out = subprocess.run([p, *self.version_args], capture_output=True, text=True, timeout=60).stdout
                m = re.search(self.version_pattern, out)
                self._version = m.group(1) if m else out.strip().splitlines()[0]
            except Exception as exc:  # noqa: BLE001 - a version probe must not sink a run
                self._version = f"unknown ({exc})"
        return self._version


#: Progress line both engines' generated scripts print (parsed for the live progress display).
PROGRESS = re.compile(r"EKT-PROGRESS t=(\S+) iter=(\d+) sps=(\S+) KE=(\S+) h=(\S+) u=(\S+)")


def log_size(path: Path) -> int:
    """Current size of a log (where the next segment's output will start)."""
    try:
        return Path(path).stat().st_size
    except OSError:
        return 0


def segment_output(path: Path, offset: int) -> list[str]:
    """The non-empty lines a segment appended to the run log after ``offset``."""
    try:
        with open(path, "rb") as fh:
            fh.seek(offset)
            text = fh.read().decode(errors="replace")
    except OSError:
        return []
    return [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("=== segment")]


def progressed(lines: list[str]) -> bool:
    """Did a segment advance, by its own progress lines (``EKT-PROGRESS … iter=N sps=R``, printed
    while it runs, unlike a buffered energy file): two different step counts, or one line with a
    positive rate. Both engines' rate counts the steps of this segment only (YADE: steps since the
    segment started per wall second, printed after its first ``progress_s``; LAMMPS: ``elapsed``
    steps of this run per CPU second, 0 at the setup print), so sps > 0 means it made steps.

    >>> progressed(["EKT-PROGRESS t=10.9 iter=100 sps=1 KE=1 h=1 u=1", "EKT-PROGRESS t=12.8 iter=900 sps=1 KE=1 h=1 u=1"])
    True
    >>> progressed(["EKT-PROGRESS t=11.7 iter=25484 sps=2475.4 KE=63.6 h=16.3 u=0.67", "Killed"])  # one line, killed
    True
    >>> progressed(["EKT-PROGRESS t=10.9 iter=100 sps=0 KE=1 h=1 u=1", "Segmentation fault"])  # the setup print only
    False
    """
    found = [m for m in (PROGRESS.search(ln) for ln in lines) if m]
    if len({m.group(2) for m in found}) > 1:
        return True
    for m in found:
        try:
            if float(m.group(3)) > 0:
                return True
        except ValueError:  # "nan" or a rate LAMMPS could not form: no evidence either way
            continue
    return False


def exit_text(rc: int) -> str:
    """An engine's exit status in words: "exit code 1", or "killed by signal 9" (``rc`` < 0).

    >>> exit_text(-9), exit_text(2)
    ('killed by signal 9 (SIGKILL)', 'exit code 2')
    """
    if rc < 0:
        try:
            name = signal.Signals(-rc).name
        except ValueError:
            return f"killed by signal {-rc}"
        return f"killed by signal {-rc} ({name})"
    return f"exit code {rc}"


def die_with_parent() -> None:  # pragma: no cover - runs in the child
    """Ask Linux to SIGKILL the engine child when the harness dies (a killed run leaves no orphan)."""
    try:
        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:
        pass


def keep_niceness(pid: int) -> None:
    """Give a child started in its own session this process's niceness again.

    Under Linux's scheduler autogroups (``/proc/sys/kernel/sched_autogroup_enabled``) a new
    session is a new group, ranked against the others by the group's own nice value (0), so a
    ``nice -n 19 harness run`` would compete as an equal; writing the niceness to the child's
    ``/proc/<pid>/autogroup`` restores what the user asked for. Best effort: elsewhere a no-op.
    """
    n = os.nice(0)
    if n <= 0:
        return
    try:
        with open(f"/proc/{pid}/autogroup", "w") as fh:
            fh.write(str(n))
    except OSError:
        pass


#: The thread or rank count in an engine command line: YADE ``-jN``, ``mpirun -np N``.
_THREADS_FLAG = re.compile(r"(?:^|\s)(?:-j|-np\s+)(\d+)(?=\s|$)")


def logged_threads(log_path: Path) -> dict[str, int]:
    """Threads (YADE) or MPI ranks (LAMMPS) each segment of a run log ran with, by segment name.

    Read from the ``=== segment NAME: CMD`` lines `run_streaming` writes; a segment started more
    than once (stopped, resumed) counts its last start, the one that finished. A command without a
    flag ran serially (1)."""
    out: dict[str, int] = {}
    try:
        text = Path(log_path).read_text(errors="replace")
    except OSError:
        return out
    for m in re.finditer(r"^=== segment (\S+): (.*)$", text, flags=re.M):
        flag = _THREADS_FLAG.search(m.group(2))
        out[m.group(1)] = int(flag.group(1)) if flag else 1
    return out

def run_streaming(cmd: list[str], cwd: Path, log_path: Path, name: str, timeout_s: float | None,
                  on_progress: Callable[[dict], None] | None, own_session: bool = False) -> tuple[int, float, bool]:
    """Run one engine segment: stream its output into ``log_path``, report progress lines, kill on timeout.

    ``own_session``: start the child in its own session and kill the whole group on timeout
    (``mpirun`` and its ranks); otherwise only the child is killed. Returns (exit code, wall s, timed out).
    """
    t0 = time.monotonic()
    with open(log_path, "a") as log:
        log.write(f"\n=== segment {name}: {' '.join(cmd)}\n")
        log.flush()
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
                                preexec_fn=die_with_parent, start_new_session=own_session)
        if own_session:
            keep_niceness(proc.pid)
        lines: queue.Queue = queue.Queue()

        def reader() -> None:
            for line in proc.stdout:  # type: ignore[union-attr]
                lines.put(line)
            lines.put(None)

        th = threading.Thread(target=reader, daemon=True)
        th.start()
        timed_out = False
        while True:
            remaining = None if timeout_s is None else timeout_s - (time.monotonic() - t0)
            if remaining is not None and remaining <= 0:
                timed_out = True
                try:
                    os.killpg(proc.pid, signal.SIGKILL) if own_session else proc.kill()
                except ProcessLookupError:
                    pass
                break
            try:
                line = lines.get(timeout=0.5 if remaining is None else max(0.01, min(0.5, remaining)))
            except queue.Empty:
                continue
            if line is None:
                break
            log.write(line)
            m = PROGRESS.search(line)
            if m and on_progress:
                try:
                    on_progress(dict(t=float(m.group(1)), iter=int(m.group(2)), sps=float(m.group(3)),
                                     KE=float(m.group(4)), h=float(m.group(5)), u=float(m.group(6))))
                except ValueError:  # a garbled progress line must not end the run
                    pass
        rc = proc.wait()
        th.join(timeout=5)
        while not lines.empty():  # what the reader queued after the loop stopped
            line = lines.get()
            if line:
                log.write(line)
        wall = time.monotonic() - t0
        log.write(f"=== segment {name} exit code {rc}, {wall:.1f} s\n")
    return rc, wall, timed_out
