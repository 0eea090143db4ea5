"""The ``harness functions`` and ``harness solve --route algebraic`` commands, run as a user would."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from continuum import constitutive as c

HARNESS = [str(Path(sys.executable).with_name("harness"))]
if not Path(HARNESS[0]).exists():
    HARNESS = [sys.executable, "-m", "harness.cli"]


def run(*args, check=True):
    env = dict(os.environ)
    env.pop("HARNESS_DEBUG", None)
    p = subprocess.run(HARNESS + list(args), capture_output=True, text=True, env=env, timeout=120)
    if check:
        assert p.returncode == 0, p.stderr
    return p


def test_functions_json_keys_and_values():
    p = run("functions", "--en", "0.7", "--nu", "0.3", "0.5", "0.55", "--json")
    rows = json.loads(p.stdout)
    assert len(rows) == 3
    need = {"nu", "g0", "G", "F", "J", "M", "N", "H", "f0", "f1", "f2", "f3", "f4", "f5", "f1_nu"}
    assert need <= set(rows[0])
    # Reference check value (ekt_equations.md): f1(0.5) = 9.4196 at e_n = 0.7.
    assert rows[1]["f1"] == pytest.approx(9.4196, rel=1e-4)


def test_functions_table_text():
    p = run("functions", "--en", "0.7", "--nu", "0.3")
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
    p = run("solve", "--en", "0.7", "--theta", "50", "--json")
    d = json.loads(p.stdout)
    assert d["status"] == "no_steady_state" and d["h"] is None


@pytest.mark.parametrize("args,field", [
    (["functions", "--en", "0.7", "--nu", "0.6"], "nu"),
    (["functions", "--en", "1.5", "--nu", "0.3"], "en"),
    (["solve", "--en", "0.7", "--theta", "95"], "theta"),
    (["solve", "--en", "0", "--theta", "26"], "en"),
])
def test_bad_input_is_one_line_exit_2(args, field):
    p = run(*args, check=False)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in p.stderr


def test_bad_input_with_json_reports_invalid_input():
    p = run("solve", "--en", "2", "--theta", "26", "--json", check=False)
    assert p.returncode == 2
    assert json.loads(p.stdout)["status"] == "invalid_input"


def test_every_subcommand_has_help():
    import argparse

    from harness.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    names = sorted(sub.choices)
    assert {"functions", "solve"} <= set(names)
    for name in names:
        out = run(name, "--help").stdout
        assert out.startswith("usage: harness " + name), name
