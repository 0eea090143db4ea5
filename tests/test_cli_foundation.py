"""The ``harness functions`` and ``harness solve --route algebraic`` commands, run as a user would."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest


HARNESS = [str(Path(sys.executable).with_name("harness"))]
if not Path(HARNESS[0]).exists():
    HARNESS = [sys.executable, "-m", "harness.cli"]


class _Done:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def run_in(*args, check=True):
    """The CLI in-process (same parser and exit codes as the command; ~10 s cheaper per call on a
    busy machine than a subprocess, whose start-up the subprocess tests already cover)."""
    import contextlib
    import io

    from harness.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(list(args))
        except SystemExit as exc:  # argparse errors
            rc = exc.code
    p = _Done(rc, out.getvalue(), err.getvalue())
    if check:
        assert p.returncode == 0, p.stderr
    return p


def run(*args, check=True):
    env = dict(os.environ)
    env.pop("HARNESS_DEBUG", None)
    p = subprocess.run(HARNESS + list(args), capture_output=True, text=True, env=env, timeout=120)
    if check:
        assert p.returncode == 0, p.stderr
    return p


def test_functions_json_keys_and_values():
    p = run_in("functions", "--en", "0.7", "--nu", "0.3", "0.5", "0.55", "--json")
    rows = json.loads(p.stdout)
    assert len(rows) == 3
    need = {"nu", "g0", "G", "F", "J", "M", "N", "H", "f0", "f1", "f2", "f3", "f4", "f5", "f1_nu"}
    assert need <= set(rows[0])
    # Reference check value (ekt_equations.md): f1(0.5) = 9.4196 at e_n = 0.7.
    assert rows[1]["f1"] == pytest.approx(9.4196, rel=1e-4)


def test_functions_table_text():
    p = run_in("functions", "--en", "0.7", "--nu", "0.3")
    assert "g0" in p.stdout and "f1_nu" in p.stdout and "2.4781" in p.stdout


def test_solve_algebraic_json_contract(tmp_path):
    p = run("solve", "--route", "algebraic", "--en", "0.7", "--theta", "26", "--json", "--out", str(tmp_path))
    d = json.loads(p.stdout)
    for k in ("status", "route", "h", "nu_b", "nu_max", "T_b", "u_b", "u_top", "wall_s"):
        assert k in d
    assert d["status"] == "ok" and d["route"] == "algebraic"
    assert d["nu_b"] == pytest.approx(0.5305, abs=5e-5)  # eq. 45 check value
    header = (tmp_path / "profile.csv").read_text().splitlines()[0]
    assert header == "z,nu,s,u,Q,T,p"
    assert json.loads((tmp_path / "result.json").read_text())["status"] == "ok"


def test_solve_no_steady_state_is_not_an_error():
    p = run_in("solve", "--en", "0.7", "--theta", "50", "--json")
    d = json.loads(p.stdout)
    assert d["status"] == "no_steady_state" and d["h"] is None


@pytest.mark.parametrize("args,field", [
    (["functions", "--en", "0.7", "--nu", "0.6"], "nu"),
    (["functions", "--en", "1.5", "--nu", "0.3"], "en"),
    (["solve", "--en", "0.7", "--theta", "95"], "theta"),
    (["solve", "--en", "0", "--theta", "26"], "en"),
])
def test_bad_input_is_one_line_exit_2(args, field):
    p = run_in(*args, check=False)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in p.stderr


def test_bad_input_with_json_reports_invalid_input():
    p = run_in("solve", "--en", "2", "--theta", "26", "--json", check=False)
    assert p.returncode == 2
    assert json.loads(p.stdout)["status"] == "invalid_input"


def test_every_subcommand_has_help():
    import argparse

    from harness.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    names = sorted(sub.choices)
    assert {"functions", "solve"} <= set(names)
    # in-process (one subprocess per subcommand costs ~5-20 s each on a busy machine); the
    # command itself, as a user runs it, is exercised by test_solve_algebraic_json_contract
    for name in names:
        out = sub.choices[name].format_help()
        assert out.startswith("usage: harness " + name), name
        assert len(out.splitlines()) > 3, name


def test_solve_help_lists_the_new_options():
    out = run_in("solve", "--help").stdout
    assert out.startswith("usage: harness solve") and "--top" in out and "--start" in out


def test_summary_wall_s_is_seconds_and_s_b_the_basal_shear_stress():
    # wall_s meant the basal shear stress in SolveResult.summary; it is wall-clock seconds
    import numpy as np

    from continuum.result import SolveResult

    z = np.linspace(1.5, 5.0, 5)
    prof = {"z": z, "nu": np.full(5, 0.5), "s": 3.0 - 0.1 * z, "u": z, "Q": 0 * z, "T": np.ones(5), "p": np.ones(5)}
    d = SolveResult("ok", "x", "test", {"top": "full_pressure"}, prof, wall_time_s=1.25).summary()
    assert d["wall_s"] == 1.25 and d["wall_time_s"] == 1.25
    assert d["s_b"] == pytest.approx(3.0 - 0.15)
    assert d["top"] == "full_pressure"


def test_solve_records_the_top_closure_and_rejects_unknown_ones():
    d = json.loads(run_in("solve", "--route", "algebraic", "--en", "0.7", "--theta", "26", "--top", "mfp_ballistic",
                       "--json").stdout)
    assert d["top"] == "mfp_ballistic" and d["model"]["top"] == "mfp_ballistic"
    assert d["wall_s"] < 60 and d["s_b"] > 0  # seconds and a stress, not one for the other
    p = run_in("solve", "--en", "0.7", "--theta", "26", "--top", "nope", check=False)
    assert p.returncode == 2 and "--top" in p.stderr
    p = run_in("solve", "--en", "0.7", "--theta", "26", "--top", "measured", check=False)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "top_measured" in p.stderr
    p = run_in("solve", "--en", "0.7", "--theta", "26", "--top", "measured", "--top-measured", "p_t=-1", check=False)
    assert p.returncode == 2 and "p_t" in p.stderr
