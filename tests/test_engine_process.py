"""The engine child process: a `nice`d harness keeps its niceness under scheduler autogroups.

Linux puts each session in its own scheduler autogroup, ranked by the group's nice value, not
the process's; an engine segment started in its own session (both engines do, so a timeout can
kill the whole group) would otherwise compete at nice 0 however the harness was started.
"""

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

AUTOGROUP = Path("/proc/sys/kernel/sched_autogroup_enabled")


@pytest.mark.skipif(not AUTOGROUP.exists() or AUTOGROUP.read_text().strip() != "1",
                    reason="scheduler autogroups not enabled here")
def test_a_segment_in_its_own_session_gets_the_harness_niceness(tmp_path):
    # The child waits before reading its group's nice value: keep_niceness writes it just after
    # the child starts. A harness 7 nicer than the test runner (in a fresh process, so the runner keeps
    # its own niceness, which need not be 0: the suite may itself run under `nice`).
    child = "import time; time.sleep(0.5); print(open('/proc/self/autogroup').read().strip(), flush=True)"
    code = textwrap.dedent(f"""
        import os, sys
        from pathlib import Path
        from harness.dem.engine import run_streaming
        me = os.nice(7)
        log = Path(sys.argv[1])
        rc, wall, timed_out = run_streaming([sys.executable, "-c", {child!r}], log.parent, log, "t", 30.0, None,
                                            own_session=True)
        print(rc, timed_out, me)
    """)
    log = tmp_path / "seg.log"
    p = subprocess.run([sys.executable, "-c", code, str(log)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    rc, timed_out, me = p.stdout.split()
    assert (rc, timed_out) == ("0", "False") and int(me) >= 7
    group = [ln for ln in log.read_text().splitlines() if ln.startswith("/autogroup-")]
    assert len(group) == 1 and group[0].endswith(f"nice {me}"), log.read_text()


@pytest.mark.parametrize("engine", ["yade", "lammps"])
def test_both_engines_start_segments_in_their_own_session(engine, tmp_path, monkeypatch):
    """Each engine asks run_streaming for its own session (checked without the binary: the call is
    intercepted; what happens in a real session is the test above)."""
    import importlib

    mod = importlib.import_module(f"harness.dem.{engine}.engine")
    seen = {}

    def fake(cmd, cwd, log_path, name, timeout_s, on_progress, own_session=False):
        seen["own_session"] = own_session
        raise RuntimeError("stop here")

    from harness import scenarios
    from harness.dem import fidelity
    from harness.dem.contact import ContactParameters

    monkeypatch.setattr(mod, "run_streaming", fake)
    eng = mod.YadeEngine() if engine == "yade" else mod.LammpsEngine()
    monkeypatch.setattr(eng, "require", lambda: "/bin/true")
    sc = fidelity.get("smoke").apply(scenarios.get("en0.5-th26"))
    script = tmp_path / getattr(eng, "script_name", "script.py")
    eng.write_script(script, sc, "smoke", ContactParameters.from_restitution(sc.en, sc.kn, sc.mu, sc.mu_wall))
    ctl = {"segment": "s", "status_json": str(tmp_path / "s.json"), "theta_deg": 0.0, "t_end": 1.0, "log_dt": 0.1,
           "action": "build", "energy_csv": str(tmp_path / "e.csv"), "save": str(tmp_path / "ck")}
    with pytest.raises(RuntimeError, match="stop here"):
        eng.run_segment(script, ctl, tmp_path, tmp_path / "run.log", None, None)
    assert seen == {"own_session": True}


def test_the_run_log_tells_each_segment_its_thread_count(tmp_path):
    # Written by the real segment runner: a segment started twice (stopped, resumed with another
    # thread count) counts the start that finished, the last one; a command without -j / -np is serial.
    from harness.dem.engine import logged_threads, run_streaming

    from harness.dem.lammps import LammpsEngine
    from harness.dem.yade import YadeEngine

    # the command lines the engines build (run here as arguments of a no-op Python, not executed)
    yade = lambda n: YadeEngine(threads=n).command(tmp_path / "script.py", tmp_path / "control.json")
    lmp = lambda n: LammpsEngine(ranks=n).command(tmp_path / "in.lmp", tmp_path / "lammps.log")
    log = tmp_path / "run.log"
    py = [sys.executable, "-c", "pass"]
    for name, cmd in (("seg_0001", yade(1)), ("seg_0002", yade(1)), ("seg_0002", yade(3)),
                      ("seg_0003", lmp(1)), ("seg_0004", lmp(2))):
        rc, _, _ = run_streaming(py + cmd, tmp_path, log, name, 30.0, None)
        assert rc == 0
    assert logged_threads(log) == {"seg_0001": 1, "seg_0002": 3, "seg_0003": 1, "seg_0004": 2}
    assert logged_threads(tmp_path / "missing.log") == {}
