"""Bad input, counted: every scenario field x invalid value, corrupt snapshots,
missing engines, a full disk, a closed output pipe, and (``-m slow``, real YADE) an engine
killed mid-segment and a truncated checkpoint.

The contract under test (README, "Bad input"): one line naming the field or the file (and the
allowed range for a value), exit code 2 for bad input; nothing already written is lost; a
rerun completes. The table of cases and their observed outcomes is docs/bad_input.md;
``python tests/test_bad_input.py`` prints the scenario-matrix part of it.

Default run: the scenario matrix and CLI cases run in-process (no engine); the few real
subprocess cases start only Python. Slow (real YADE, ~2 min):
``pytest tests/test_bad_input.py -m slow``.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from harness import cli
from harness import scenarios as sc_mod

HARNESS = [str(Path(sys.executable).with_name("harness"))]
if not Path(HARNESS[0]).exists():
    HARNESS = [sys.executable, "-m", "harness.cli"]

# ---------------------------------------------------------------------- the scenario matrix
#: A valid scenario using every table (the paper's sidewall case, shrunk so it loads quickly).
BASE = {
    "id": "bad-input-base",
    "description": "base case of tests/test_bad_input.py",
    "en": 0.5, "theta": 24.0, "mu": 0.45, "kn": 2.0e5, "seed": 1,
    "geometry": {"lx": 20.0, "ly": 10.0, "lz": 80.0, "n_flowing": 2000, "n_base": 180, "edge_gap": 0.4},
    "sidewalls": {"mu_wall": 0.35, "mu_w_effective": 0.15},
    "output": {"stresses": True},
}
REQUIRED = {"id", "en", "theta"}

# field -> (name the message must contain, [(kind, TOML literal), ...]); the out-of-range values sit
# just outside the documented ranges of harness.scenarios.Scenario.
_NUM = [("string", '"abc"'), ("bool", "true"), ("nan", "nan"), ("inf", "inf"), ("-inf", "-inf"), ("array", "[1.0]")]
_INT = [("string", '"abc"'), ("bool", "true"), ("float", "3.5"), ("nan", "nan"), ("array", "[1]")]
FIELDS: dict[tuple[str, str], tuple[str, list[tuple[str, str]]]] = {
    ("", "id"): ("id", [("int", "5"), ("bad characters", '"Bad ID!"'), ("empty", '""')]),
    ("", "description"): ("description", [("int", "5"), ("table", "{a = 1}")]),
    ("", "en"): ("en", _NUM + [("below", "0.0"), ("above", "1.0001")]),
    ("", "theta"): ("theta", _NUM + [("below", "0.0"), ("above", "90.0")]),
    ("", "mu"): ("mu", _NUM + [("below", "-0.1"), ("above", "10.5")]),
    ("", "kn"): ("kn", _NUM + [("below", "0.5"), ("above", "2e8")]),
    ("", "seed"): ("seed", _INT + [("below", "-1"), ("above", "2147483648")]),
    ("geometry", "lx"): ("geometry.lx", _NUM + [("below", "1.0"), ("above", "1001.0")]),
    ("geometry", "ly"): ("geometry.ly", _NUM + [("below", "1.0"), ("above", "1001.0")]),
    ("geometry", "lz"): ("geometry.lz", _NUM + [("below", "4.0"), ("above", "10001.0")]),
    ("geometry", "n_flowing"): ("geometry.n_flowing", _INT + [("below", "0"), ("above", "10000001"),
                                                              ("does not fit", "100000")]),
    ("geometry", "n_base"): ("geometry.n_base", _INT + [("below", "-1"), ("above", "10000001"),
                                                        ("does not fit", "300")]),
    ("geometry", "edge_gap"): ("geometry.edge_gap", _NUM + [("below", "-0.1"), ("above", "0.8")]),
    ("sidewalls", "mu_wall"): ("sidewalls.mu_wall", _NUM + [("below", "-0.1"), ("above", "10.5")]),
    ("sidewalls", "mu_w_effective"): ("sidewalls.mu_w_effective", _NUM + [("below", "-0.1"), ("above", "2.5")]),
    ("output", "stresses"): ("stresses", [("string", '"yes"'), ("int", "1"), ("float", "1.0")]),
}
UNKNOWN = [("", "colour", "colour"), ("geometry", "lw", "geometry.lw"), ("sidewalls", "mu", "sidewalls.mu"),
           ("output", "forces", "output.forces")]
TABLES_WRONG_TYPE = ["geometry", "sidewalls", "output"]


def _lit(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    return repr(v)


def toml_text(data: dict, raw: dict[tuple[str, str], str] | None = None, drop: tuple[str, str] | None = None) -> str:
    """TOML for ``data`` with some values replaced by raw literals and one key dropped."""
    raw = raw or {}
    top, tables = [], []
    keys = {("", k) for k, v in data.items() if not isinstance(v, dict)}
    keys |= {(t, k) for t, v in data.items() if isinstance(v, dict) for k in v}
    keys |= set(raw)
    for t in [""] + [t for t, v in data.items() if isinstance(v, dict)]:
        lines = []
        for (tt, k) in sorted(keys, key=lambda x: x[1]):
            if tt != t or (tt, k) == drop:
                continue
            val = raw[(tt, k)] if (tt, k) in raw else _lit(data[k] if not tt else data[tt][k])
            lines.append(f"{k} = {val}")
        if t == "":
            top = lines
        else:
            tables.append(f"\n[{t}]\n" + "\n".join(lines))
    return "\n".join(top) + "\n" + "\n".join(tables) + "\n"


def matrix() -> list[dict]:
    """Every invalid-scenario case: label, TOML text, and the name the message must carry."""
    cases = []
    for (t, k), (name, bads) in FIELDS.items():
        for kind, lit in bads:
            cases.append({"field": name, "kind": kind, "value": lit, "text": toml_text(BASE, raw={(t, k): lit})})
        if k in REQUIRED:
            cases.append({"field": name, "kind": "missing", "value": "(absent)", "text": toml_text(BASE, drop=(t, k))})
    for t, k, name in UNKNOWN:
        cases.append({"field": name, "kind": "unknown key", "value": "1", "text": toml_text(BASE, raw={(t, k): "1"})})
    for t in TABLES_WRONG_TYPE:
        data = {kk: v for kk, v in BASE.items() if kk != t}
        cases.append({"field": t, "kind": "table is a number", "value": "5",
                      "text": toml_text(data, raw={("", t): "5"})})
    good = toml_text(BASE)
    cases.append({"field": "file", "kind": "truncated (invalid TOML)", "value": "first 60 % of the file",
                  "text": good[: int(0.6 * len(good))].rstrip() + " = "})
    cases.append({"field": "id", "kind": "id differs from the file name", "value": '"other-id"',
                  "text": toml_text(BASE, raw={("", "id"): '"other-id"'})})
    return cases


def load_case(case: dict, directory: Path) -> tuple[str, str]:
    """Write the case as ``<id>.toml`` and load it through the CLI (``harness scenarios --dir``),
    in process. Returns (outcome, message)."""
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "bad-input-base.toml"
    path.write_text(case["text"])
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = cli.main(["scenarios", "--dir", str(directory)])
        except Exception as exc:  # a traceback: the contract is broken
            return "traceback", f"{type(exc).__name__}: {exc}"
    msg = err.getvalue()
    if rc == 0:
        return "accepted", ""
    return f"exit {rc}", msg


def judge(case: dict, outcome: str, msg: str) -> list[str]:
    """What is wrong with the outcome (empty = pass)."""
    probs = []
    if outcome != "exit 2":
        probs.append(f"outcome {outcome} (want exit 2)")
        return probs
    lines = msg.strip().splitlines()
    if len(lines) != 1:
        probs.append(f"{len(lines)} lines on stderr (want 1)")
    if case["field"] != "file" and case["field"] not in msg:
        probs.append(f"message does not name {case['field']!r}")
    if "bad-input-base.toml" not in msg:
        probs.append("message does not name the file")
    if case["kind"] in ("below", "above", "nan", "inf", "-inf") and "must" not in msg:
        probs.append("message gives no allowed range")
    return probs


MATRIX = matrix()


def _known(reason: str):
    """A defect found here in a file this test does not own, reported with its fix. strict: the
    day it is fixed the test XPASSes, which fails, so the marker is removed then."""
    return pytest.mark.xfail(strict=True, reason=reason)




def _matrix_params():
    return [pytest.param(c, id=f"{c['field']}-{c['kind']}", marks=[])
            for c in MATRIX]


@pytest.mark.parametrize("case", _matrix_params())
def test_invalid_scenario_is_one_line_naming_the_field(case, tmp_path):
    outcome, msg = load_case(case, tmp_path)
    probs = judge(case, outcome, msg)
    assert not probs, f"{case['field']} = {case['value']} ({case['kind']}): {'; '.join(probs)}; stderr: {msg!r}"


def test_base_scenario_is_valid(tmp_path):
    # the matrix is only meaningful if the unmodified base loads; this fails if BASE goes stale
    (tmp_path / "bad-input-base.toml").write_text(toml_text(BASE))
    sc = sc_mod.load(tmp_path / "bad-input-base.toml")
    assert sc.sidewalls and sc.n_flowing == 2000


@pytest.mark.parametrize("key", sorted((t, k) for t, k in FIELDS if k not in REQUIRED))
def test_missing_optional_field_takes_its_default(key, tmp_path):
    t, k = key
    (tmp_path / "bad-input-base.toml").write_text(toml_text(BASE, drop=key))
    sc = sc_mod.load(tmp_path / "bad-input-base.toml")
    assert sc.id == "bad-input-base"


def test_run_rejects_a_bad_scenario_before_any_engine_starts(tmp_path, capsys):
    # `harness run FILE.toml` goes through the same loader; no run directory may appear
    (tmp_path / "bad-input-base.toml").write_text(toml_text(BASE, raw={("geometry", "lx"): "-3.0"}))
    rc = cli.main(["run", str(tmp_path / "bad-input-base.toml"), "--fidelity", "smoke", "--root", str(tmp_path / "runs")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "geometry.lx" in err[0]
    assert not (tmp_path / "runs").exists()


def test_one_bad_file_among_good_ones_is_named(tmp_path, capsys):
    for sid in ("good-a", "good-b"):
        (tmp_path / f"{sid}.toml").write_text(toml_text({**BASE, "id": sid}))
    (tmp_path / "bad-c.toml").write_text(toml_text({**BASE, "id": "bad-c"}, raw={("", "en"): "nan"}))
    assert cli.main(["scenarios", "--dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "bad-c.toml" in err and "en" in err and len(err.strip().splitlines()) == 1


# ---------------------------------------------------------------------- continuum CLI values
SOLVE_BAD = [
    (["--en", "nan", "--theta", "26"], "en"),
    (["--en", "0", "--theta", "26"], "en"),
    (["--en", "0.7", "--theta", "nan"], "theta"),
    (["--en", "0.7", "--theta", "90"], "theta"),
    (["--en", "0.7", "--theta", "26", "--mu", "-1"], "mu"),
    (["--en", "0.7", "--theta", "26", "--mu", "nan"], "mu"),
    (["--en", "0.7", "--theta", "26", "--holdup", "0"], "holdup"),
    (["--en", "0.7", "--theta", "26", "--holdup", "inf"], "holdup"),
    (["--en", "0.7", "--theta", "26", "--nu-c", "0.3"], "nu_c"),
    (["--en", "0.7", "--theta", "26", "--nu-f", "nan"], "nu_f"),
    (["--en", "0.7", "--theta", "26", "--sidewalls", "--mu-w", "-0.1"], "mu_w"),
    (["--en", "0.7", "--theta", "26", "--sidewalls", "--l-y", "0"], "l_y"),
    (["--en", "0.7", "--theta", "26", "--L-floor", "0"], "L_floor"),
    (["--en", "0.7", "--theta", "26", "--top-scale", "nan"], "top_scale"),
    (["--en", "0.7", "--theta", "26", "--base", "measured"], "measured"),
    (["--en", "0.7", "--theta", "26", "--base", "measured", "--u-b", "nan", "--Q-b", "0.1"], "u_b"),
    (["--en", "0.7", "--theta", "26", "--base", "measured", "--u-b", "0.5", "--Q-b", "inf"], "Q_b"),
    (["--en", "1", "--theta", "26", "--mu", "0"], "restitution"),
    (["--route", "bvp", "--en", "0.7", "--theta", "26", "--tol", "0"], "tol"),
    (["--route", "bvp", "--en", "0.7", "--theta", "26", "--time-limit", "-1"], "time-limit"),
    (["--route", "fipy", "--en", "0.7", "--theta", "26", "--cells", "2"], "cells"),
    (["--route", "fipy", "--en", "0.7", "--theta", "26", "--tol", "nan"], "tol"),
]


@pytest.mark.parametrize("argv,field", [
    pytest.param(a, f, id=" ".join(a), marks=[]) for a, f in SOLVE_BAD])
def test_solve_bad_value_is_one_line_exit_2(argv, field, capsys):
    rc = cli.main(["solve", *argv])
    cap = capsys.readouterr()
    # a bad model value raises (stderr); a bad solver option comes back from the route as an
    # "invalid_input" result, which `harness solve` prints on stdout: either way, one line
    lines = cap.err.strip().splitlines() or cap.out.strip().splitlines()
    assert rc == 2, f"exit {rc}; stderr {cap.err!r}; stdout {cap.out!r}"
    assert len(lines) == 1 and field in lines[0], lines


@pytest.mark.parametrize("argv,name", [
    (["solve", "--en", "abc", "--theta", "26"], "--en"),
    (["solve", "--en", "0.7"], "--theta"),
    (["solve", "--en", "0.7", "--theta", "26", "--route", "nope"], "--route"),
    (["functions", "--en", "0.7"], "--nu"),
])
def test_argparse_errors_name_the_option(argv, name, capsys):
    with pytest.raises(SystemExit) as ex:
        cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert ex.value.code == 2 and name in err[-1]  # argparse: a usage line, then one error line


def test_solve_json_reports_invalid_input_with_exit_2(capsys):
    rc = cli.main(["solve", "--en", "0.7", "--theta", "95", "--json"])
    out = capsys.readouterr()
    assert rc == 2 and json.loads(out.out)["status"] == "invalid_input" and "theta" in out.err


# ---------------------------------------------------------------------- corrupt snapshots (harness cg)
def _snapshot(path: Path, n: int = 40) -> Path:
    import numpy as np

    from harness.snapshot import write_snapshot

    rng = np.random.default_rng(3)
    pos = np.column_stack([rng.uniform(0, 10, n), rng.uniform(0, 10, n), rng.uniform(2, 12, n)])
    return write_snapshot(path, time=1.0, box=np.array([10.0, 10.0, 20.0]), periodic=np.array([True, True, False]),
                          pos=pos, vel=rng.normal(size=(n, 3)), omega=np.zeros((n, 3)), radius=np.full(n, 0.5),
                          mass=np.full(n, np.pi / 6), fixed=np.zeros(n, bool))


def _corrupt(kind: str, good: Path, bad: Path) -> None:
    data = good.read_bytes()
    if kind == "truncated half":
        bad.write_bytes(data[: len(data) // 2])
    elif kind == "truncated 100 bytes":
        bad.write_bytes(data[:100])
    elif kind == "empty":
        bad.write_bytes(b"")
    elif kind == "text":
        bad.write_text("not a snapshot\n")
    elif kind == "bit flips":
        b = bytearray(data)
        for i in range(200, len(b) - 200, 97):  # inside the members, not the zip directory
            b[i] ^= 0xFF
        bad.write_bytes(bytes(b))


SNAP_KINDS = ["truncated half", "truncated 100 bytes", "empty", "text", "bit flips"]


@pytest.mark.parametrize("kind", [pytest.param(k, marks=[]) for k in SNAP_KINDS])
def test_corrupt_snapshot_is_one_line_naming_the_file(kind, tmp_path, capsys):
    good = _snapshot(tmp_path / "good.npz")
    bad = tmp_path / "bad.npz"
    _corrupt(kind, good, bad)
    out = tmp_path / "prof.csv"
    out.write_text("previous result\n")
    try:
        rc = cli.main(["cg", str(bad), "--w", "1", "--out", str(out)])
    except Exception as exc:
        pytest.fail(f"{kind}: traceback {type(exc).__name__}: {exc}")
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "bad.npz" in err[0], (rc, err)
    assert out.read_text() == "previous result\n"  # nothing lost


def test_missing_snapshot_is_named(tmp_path, capsys):
    rc = cli.main(["cg", str(tmp_path / "nope.npz"), "--w", "1", "--out", str(tmp_path / "o.csv")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "nope.npz" in err[0]


# ---------------------------------------------------------------------- missing engine binary
def _env_without_engines(tmp_path: Path) -> dict:
    """PATH holding only a python (no yade, no lmp, no mpirun); engine overrides removed."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(exist_ok=True)
    for name in ("python", "python3"):
        if not (bin_dir / name).exists():
            (bin_dir / name).symlink_to(sys.executable)
    env = {k: v for k, v in os.environ.items() if k not in ("EKT_YADE", "EKT_LAMMPS", "HARNESS_DEBUG")}
    env["PATH"] = str(bin_dir)
    return env


def test_missing_engine_binary_real_entry_point(tmp_path):
    # as a user meets it: the installed `harness` with a PATH that has no yade
    env = _env_without_engines(tmp_path)
    p = subprocess.run(HARNESS + ["run", "en0.5-th26", "--fidelity", "smoke", "--root", str(tmp_path / "runs")],
                       capture_output=True, text=True, env=env, timeout=120)
    err = p.stderr.strip().splitlines()
    assert p.returncode not in (0, 1), p.stderr  # 1 is Python's code for an uncaught exception
    assert len(err) == 1 and "yade" in err[0] and "Traceback" not in p.stderr, p.stderr


@pytest.mark.parametrize("engine,name", [("yade", "yade"), ("lammps", "lmp")])
def test_missing_engine_binary_is_one_line(engine, name, tmp_path, monkeypatch, capsys):
    env = _env_without_engines(tmp_path)
    for k in ("EKT_YADE", "EKT_LAMMPS"):
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("PATH", env["PATH"])
    rc = cli.main(["run", "en0.5-th26", "--fidelity", "smoke", "--engine", engine, "--root", str(tmp_path / "runs")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc not in (0, 1) and len(err) == 1 and name in err[0], (rc, err)


def test_missing_engine_with_json_still_prints_json(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("EKT_YADE", raising=False)
    monkeypatch.setenv("PATH", _env_without_engines(tmp_path)["PATH"])
    rc = cli.main(["run", "en0.5-th26", "--fidelity", "smoke", "--root", str(tmp_path / "r"), "--json"])
    out = capsys.readouterr().out
    assert rc not in (0, 1)
    doc = json.loads(out)
    row = doc[0] if isinstance(doc, list) else doc
    assert row["status"] in ("failed", "invalid_input") and "yade" in row["message"]


# ---------------------------------------------------------------------- full disk
def _solve_out(out: Path, en: str) -> int:
    return cli.main(["solve", "--route", "algebraic", "--en", en, "--theta", "26", "--out", str(out)])


def test_full_disk_patched_writer_one_line_nothing_lost(tmp_path, capsys, monkeypatch):
    out = tmp_path / "res"
    assert _solve_out(out, "0.7") == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()

    def full(fd):  # fsync is where a full disk surfaces for buffered writes
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    rc = _solve_out(out, "0.6")
    monkeypatch.undo()
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and "No space left on device" in err[0], err
    assert str(out) in err[0], f"the message does not name the file or directory: {err[0]}"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # old results intact, no temp files


def _can_mount_tmpfs() -> bool:
    return sys.platform.startswith("linux") and hasattr(os, "geteuid") and os.geteuid() == 0 and shutil.which("mount")


@pytest.mark.skipif(not _can_mount_tmpfs(), reason="needs root to mount a small tmpfs")
def test_full_disk_real_tmpfs(tmp_path, capsys):
    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("mount -t tmpfs failed here (container without CAP_SYS_ADMIN)")
    try:
        out = mnt / "res"
        assert _solve_out(out, "0.7") == 0
        before = {p.name: p.read_bytes() for p in out.iterdir()}
        with open(mnt / "fill", "wb", buffering=0) as fh:  # fill the rest of the file system
            try:
                while True:
                    fh.write(b"\0" * 4096)
            except OSError:
                pass
        capsys.readouterr()
        rc = _solve_out(out, "0.6")
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 1 and len(err) == 1 and "No space left on device" in err[0], err
        assert str(out) in err[0], f"the message does not name the file or directory: {err[0]}"
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before
        (mnt / "fill").unlink()
        assert _solve_out(out, "0.6") == 0  # with space again the same command completes
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


@pytest.mark.skipif(not _can_mount_tmpfs(), reason="needs root to mount a small tmpfs")
@pytest.mark.skipif(shutil.which("lmp") is None, reason="LAMMPS (lmp) not installed")
def test_a_dem_run_on_a_full_disk_stops_with_its_state_and_resumes(tmp_path):
    # A real LAMMPS smoke run in a 400 kB tmpfs: the first segment's checkpoint (~90 kB) fits, the
    # second segment's files do not. The run must stop with exit 1 and one message that says the
    # disk is full, where, and what the saved state holds (its steps, not 0); after the file system
    # is enlarged the same command resumes from that state and completes.
    mnt = tmp_path / "small"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=400k", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("mount -t tmpfs failed here (container without CAP_SYS_ADMIN)")
    cmd = HARNESS + ["run", "en0.5-th26", "--fidelity", "smoke", "--engine", "lammps", "--root", str(mnt),
                     "--segment-t", "2", "--json", "--quiet"]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        assert p.returncode == 1, p.stderr[-2000:]
        out = json.loads(p.stdout)
        assert out["status"] == "failed" and out["failure"] == "os_error", out
        assert "No space left on device" in out["message"] and str(mnt) in out["message"], out["message"]
        assert "run again to resume" in out["message"] and out["steps"] > 0, out
        run_dir = mnt / "lammps" / "en0.5-th26" / "smoke"
        saved = json.loads((run_dir / "state.json").read_text())
        assert out["steps"] == saved["steps"]
        subprocess.run(["mount", "-o", "remount,size=64m", str(mnt)], check=True)
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
        assert p.returncode == 0, p.stderr[-2000:]
        done = json.loads(p.stdout)
        assert done["status"] in ("ok", "not_steady")
        st = json.loads((run_dir / "state.json").read_text())
        assert st["phase"] == "done" and st["resumes"] >= 1
        assert not list(run_dir.rglob("*.tmp")), "temporary files left behind"
        # nothing counted twice: the segment cut by the full disk was redone once, and the steps
        # reported are the listed segments' (each name once)
        names = [s["name"] for s in st["segments"]]
        assert len(names) == len(set(names))
        assert done["steps"] == st["steps"] == sum(s["steps"] for s in st["segments"])
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


# ---------------------------------------------------------------------- a closed output pipe
def _closed_pipe_run(argv: list[str]) -> tuple[int, str]:
    r, w = os.pipe()
    os.close(r)
    try:
        env = {k: v for k, v in os.environ.items() if k != "HARNESS_DEBUG"}
        p = subprocess.run(HARNESS + argv, stdout=w, stderr=subprocess.PIPE, text=True, env=env, timeout=120)
    finally:
        os.close(w)
    return p.returncode, p.stderr


def test_closed_pipe_exits_quietly_real_entry_point():
    # the installed console script, whose interpreter flushes stdout once more at exit
    rc, err = _closed_pipe_run(["scenarios"])
    assert err == "" and rc == cli.EXIT_BROKEN_PIPE, (rc, err)


class _ClosedPipeStdout:
    """sys.stdout replaced by the write end of a pipe whose read end is closed."""

    def __enter__(self):
        r, w = os.pipe()
        os.close(r)
        self.fh, self.real = os.fdopen(w, "w"), sys.stdout
        sys.stdout = self.fh
        return self

    def __exit__(self, *exc):
        sys.stdout = self.real
        try:
            self.fh.close()
        except OSError:
            pass


@pytest.mark.parametrize("argv", [["scenarios"], ["scenarios", "--json"], ["functions", "--en", "0.7", "--nu", "0.3"],
                                  ["solve", "--en", "0.7", "--theta", "26", "--json"],
                                  ["solve", "--en", "0.7", "--theta", "26"]],
                         ids=["scenarios", "scenarios-json", "functions", "solve-json", "solve-text"])
def test_closed_pipe_exits_quietly(argv, capsys):
    with _ClosedPipeStdout():
        rc = cli.main(argv)
    assert rc == cli.EXIT_BROKEN_PIPE and capsys.readouterr().err == ""


def test_closed_pipe_help_of_every_subcommand(capsys):
    # --help of the top level and of each subcommand exercises every parser's output path
    import argparse

    sub = next(a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    names = sorted(sub.choices)
    assert {"scenarios", "solve", "run", "cg"} <= set(names)
    with _ClosedPipeStdout():
        for argv in [["--help"]] + [[n, "--help"] for n in names]:
            try:
                rc = cli.main(argv)
            except SystemExit as ex:
                rc = ex.code
            assert rc in (0, cli.EXIT_BROKEN_PIPE), (argv, rc)
    assert capsys.readouterr().err == ""


def test_broken_pipe_not_on_stdout_is_an_error(monkeypatch, capsys):
    # a pipe to a child process that breaks is a failure to report, not a quiet exit
    import harness.commands.scenarios as scmd

    def boom(args):
        raise BrokenPipeError(errno.EPIPE, "Broken pipe")

    monkeypatch.setattr(scmd, "run", boom)  # register() binds the module's `run` when main builds the parser
    rc = cli.main(["scenarios"])
    assert rc == 1 and "broken pipe" in capsys.readouterr().err.lower()


# ---------------------------------------------------------------------- real engine (slow)
def _yade_ok() -> bool:
    return shutil.which("yade") is not None


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(x) for x in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (0 if it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.slow
@pytest.mark.yade
@pytest.mark.skipif(not _yade_ok(), reason="yade not on PATH (sudo apt-get install yade)")
def test_engine_killed_mid_segment_then_truncated_checkpoint_resumes(tmp_path):
    """Kill YADE mid-segment: the run fails with one line saying so; truncate the checkpoint it
    would resume from: the rerun falls back to an intact one and completes."""
    root = tmp_path / "runs"
    cmd = HARNESS + ["run", "en0.5-th26", "--fidelity", "smoke", "--root", str(root), "--json", "--quiet"]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    run_dir = root / "yade" / "en0.5-th26" / "smoke"
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    killed = None
    for _ in range(2400):  # poll (up to ~20 min on a loaded machine) for a segment in progress
        time.sleep(0.25)
        if proc.poll() is not None:
            break
        try:
            state = json.loads((run_dir / "state.json").read_text())
        except (OSError, ValueError):
            continue
        if not (state.get("checkpoint") and state.get("segment", 0) >= 1):
            continue
        kids = _children(proc.pid)
        if not kids:
            continue
        # mid-segment = the engine has worked well past its start-up (~2-3 s of CPU for YADE);
        # measured in the child's CPU time, so a loaded machine only makes the wait longer
        if _cpu_seconds(kids[0]) >= 6.0:
            os.kill(kids[0], 9)
            killed = kids[0]
            break
    out, err = proc.communicate(timeout=600)
    assert killed is not None, f"no engine child to kill; rc {proc.returncode}: {err[-500:]}"
    state = json.loads((run_dir / "state.json").read_text())
    # only a segment that dies before its first step is retried; this one had made steps
    assert proc.returncode != 0, f"the killed segment was not reported as failed; retries: {state.get('retries')}"
    status = json.loads((run_dir / "status.json").read_text())
    assert status["status"] == "failed" and "\n" not in status["message"]
    assert "-9" in status["message"] or "signal" in status["message"].lower() or "killed" in status["message"].lower()
    state = json.loads((run_dir / "state.json").read_text())
    ck = run_dir / state["checkpoint"]
    ck.write_bytes(ck.read_bytes()[: ck.stat().st_size // 3])
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=1200)
    doc = json.loads(p.stdout)
    row = doc[0] if isinstance(doc, list) else doc
    assert row["status"] in ("ok", "not_steady"), row
    assert "fell back" in row["message"] or "checkpoint" in row["message"], row["message"]


if __name__ == "__main__":  # print the scenario-matrix table of docs/bad_input.md
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        rows = []
        for i, c in enumerate(MATRIX):
            outcome, msg = load_case(c, Path(d) / str(i))
            probs = judge(c, outcome, msg)
            rows.append((c, outcome, msg.strip().replace(d + "/" + str(i) + "/", ""), probs))
    print("| field | invalid value | outcome | message | verdict |")
    print("|---|---|---|---|---|")
    for c, outcome, msg, probs in rows:
        m = msg.replace("|", "\\|")
        if len(m) > 140:
            m = m[:137] + "..."
        print(f"| {c['field']} | {c['kind']}: `{c['value']}` | {outcome} | {m} | {'pass' if not probs else 'FAIL: ' + '; '.join(probs)} |")
    print(f"\n{sum(1 for r in rows if not r[3])} of {len(rows)} pass")


@pytest.mark.parametrize("argv, says", [
    (["--engine", "lammps", "--from-engine", "lammps"], "own engine"),
    (["--from-dir", "x", "--from-scenario", "en0.5-th26"], "cannot be combined"),
    (["--segment-t", "0"], "--segment-t must be > 0"),
])
def test_contradictory_start_options_are_refused_before_anything_runs(tmp_path, capsys, argv, says):
    from harness import cli

    rc = cli.main(["run", "en0.7-th26", "--fidelity", "smoke", "--root", str(tmp_path / "runs"), *argv])
    assert rc == 2 and says in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


def test_dem_finish_of_a_directory_without_a_run_names_it(tmp_path, capsys):
    from harness import cli

    rc = cli.main(["dem-finish", str(tmp_path)])
    assert rc == 2 and f"run_dir: {tmp_path} holds no run" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # nothing written where there is no run
