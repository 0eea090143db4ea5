"""End to end: ``harness validate`` from a committed-like DEM data set, and with live DEM.

Default run: one real LAMMPS smoke run (seconds of engine time) is exported with ``harness
dem-export`` into a temporary results root — a committed-like entry made from a real run — and
``harness validate`` builds the report from it with no DEM engine on PATH, so any attempt to
start one would fail the test. The continuum BVP gets a short time limit: the point here is the
pipeline (a route that times out must appear in the report as a classified result).

``-m slow`` adds the live-DEM paths (``--simulate-missing`` with YADE: kill and resume of a
sweep; ``--engine both``): ``pytest tests/test_validate_e2e.py -m slow``.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

HARNESS = [str(Path(sys.executable).with_name("harness"))]
A, B = "en0.7-th26", "en0.5-th28"
needs_lmp = pytest.mark.skipif(shutil.which("lmp") is None, reason="lmp not on PATH (apt-get install lammps; "
                               "./scripts/test does it)")
needs_yade = pytest.mark.skipif(shutil.which("yade") is None, reason="yade not on PATH (apt-get install yade)")


def _env(no_engines: bool = False) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    if no_engines:  # only the venv's own scripts: neither `lmp` nor `yade` can be started
        env["PATH"] = str(Path(sys.executable).parent)
    return env


def _harness(*args: str, env=None, timeout: float = 600) -> subprocess.CompletedProcess:
    p = subprocess.run(HARNESS + list(args), capture_output=True, text=True, timeout=timeout, env=env or _env())
    assert p.returncode == 0, p.stderr[-3000:]
    return p


def _validate_args(tmp: Path, results: Path, *extra: str, routes=("algebraic", "bvp", "mu_i")) -> list[str]:
    return ["validate", A, "--fidelity", "smoke", "--engine", "lammps", "--routes", *routes, "--time-limit", "5",
            "--no-existence", "--no-cost", "--out", str(tmp / "report"), "--cache", str(tmp / "cache"),
            "--dem-root", str(tmp / "runs"), "--results-root", str(results), "--json", *extra]


class _Collect(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs, self.links, self.rows = [], [], 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a.get("src", ""))
        if tag == "a":
            self.links.append(a.get("href", ""))
        if tag == "tr":
            self.rows += 1


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """A committed-like data set: a real LAMMPS smoke run of A, exported by `harness dem-export`."""
    if shutil.which("lmp") is None:
        pytest.skip("lmp not on PATH (apt-get install lammps)")
    tmp = tmp_path_factory.mktemp("dataset")
    p = subprocess.run(HARNESS + ["run", A, "--fidelity", "smoke", "--engine", "lammps", "--root", str(tmp / "dem"),
                                  "--quiet", "--json"], capture_output=True, text=True, timeout=600, env=_env())
    assert p.returncode == 0, p.stderr[-3000:]
    _harness("dem-export", str(tmp / "dem" / "lammps" / A / "smoke"), "--dest", str(tmp / "results"))
    return tmp / "results"


@pytest.fixture(scope="module")
def sweep(dataset, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("validate")
    p = _harness(*_validate_args(tmp, dataset), env=_env(no_engines=True))
    return tmp, json.loads(p.stdout), p.stderr


def test_export_writes_the_committed_layout(dataset):
    d = dataset / "dem_smoke" / "lammps" / A
    man = json.loads((d / "manifest.json").read_text())
    names = set(man["files"])
    assert {"provenance.json", "status.json", "verdicts.json", "energy.csv", "profiles_w1.csv", "profiles_w1_raw.csv",
            "profiles_w01.csv"} <= names
    ck = [n for n in names if n.startswith("checkpoint")]
    assert len(ck) == 1 and (d / ck[0]).stat().st_size < 2_000_000  # the small end state, not a series
    # never the snapshots: the only array file is the window's per-snapshot slab profiles (no particles)
    assert [n for n in os.listdir(d) if n.endswith(".npz")] == ["slab_series.npz"]
    with np.load(d / "slab_series.npz") as f:
        assert set(f.files) == {"z", "t", "h_com", "nu", "u", "T"} and f["u"].shape[1] == len(f["z"])
    assert (d / "slab_series.npz").stat().st_size < 200_000
    header = (d / "profiles_w1.csv").read_text().splitlines()[0].split(",")
    assert {"z", "nu", "T", "vx", "s", "nu_se", "T_se", "vx_se"} <= set(header)


def test_report_from_committed_data_starts_no_engine(sweep):
    tmp, summary, _ = sweep
    assert summary["scenarios"][A]["dem"] in ("ok", "not_steady")  # smoke: either verdict is legitimate
    assert not (tmp / "runs").exists()  # nothing simulated: PATH had no engine, and none was asked for
    status = {r["scenario"]: r for r in json.loads((tmp / "report" / "status.json").read_text())}
    assert status[A]["DEM source"] == "committed"
    assert status[B]["DEM"] == "not_run"  # no data for it: shown as not yet computed, not simulated


def test_report_parses_and_every_figure_exists(sweep):
    tmp, _, _ = sweep
    index = tmp / "report" / "index.html"
    parser = _Collect()
    parser.feed(index.read_text())
    # figures are PNG files beside index.html, linked relatively (an unchanged figure is stored once)
    assert parser.imgs and all(src.startswith("figures/") and src.endswith(".png") for src in parser.imgs)
    for src in parser.imgs:
        assert (index.parent / src).exists(), src
    for href in parser.links:
        if not href.startswith("#"):
            assert (index.parent / href).exists(), href  # the CSV beside every figure
    figs = sorted((tmp / "report" / "figures").glob("*.png"))
    assert any(f.name == f"profiles_{A}.png" for f in figs)
    for f in figs:
        assert f.with_suffix(".csv").exists()
    text = index.read_text()
    for title in ("DEM fidelity ladder", "energy budget", "Eqs. 36–38 against DEM", "Numerical stability"):
        assert title in text


def test_claims_table_has_a_verdict_per_row(sweep):
    tmp, _, _ = sweep
    rows = json.loads((tmp / "report" / "claims.json").read_text())
    assert len(rows) >= 9
    assert all(r["verdict"] in ("reproduced", "not reproduced", "not tested") for r in rows)
    assert all(r["why"] for r in rows)


def test_statuses_are_classified(sweep):
    _, summary, _ = sweep
    st = summary["scenarios"][A]
    assert st["algebraic"] == "ok"
    assert st["bvp"] in ("ok", "no_steady_state", "diverged")  # classified, never a traceback
    assert st["mu_i"] in ("ok", "no_steady_state")


def test_rerun_reuses_the_cache(sweep, dataset):
    tmp, _, _ = sweep
    man = tmp / "cache" / A / "algebraic" / "manifest.json"
    before = man.stat().st_mtime_ns
    p = _harness(*_validate_args(tmp, dataset), env=_env(no_engines=True))
    assert man.stat().st_mtime_ns == before  # nothing recomputed
    assert f"{A} algebraic:" not in p.stderr  # a solve logs its verdict; a cache hit does not


def test_corrupted_committed_entry_is_not_used(dataset, tmp_path):
    bad = tmp_path / "results"
    shutil.copytree(dataset, bad)
    with open(bad / "dem_smoke" / "lammps" / A / "profiles_w1.csv", "a") as fh:
        fh.write("1,2,3\n")
    p = _harness(*_validate_args(tmp_path, bad, routes=("algebraic",)), env=_env(no_engines=True))
    assert json.loads(p.stdout)["scenarios"][A]["dem"] == "not_run"  # checksum mismatch: not evidence


@pytest.mark.slow
@needs_yade
def test_killed_sweep_resumes_without_redoing_finished_work(tmp_path):
    args = HARNESS + ["validate", A, B, "--fidelity", "smoke", "--engine", "yade", "--routes", "algebraic",
                      "--no-existence", "--no-cost", "--jobs", "1", "--simulate-missing", "--out",
                      str(tmp_path / "report"), "--cache", str(tmp_path / "cache"), "--dem-root", str(tmp_path / "runs"),
                      "--results-root", str(tmp_path / "none"), "--json"]
    p = subprocess.run(args[:3] + args[4:], capture_output=True, text=True, timeout=900, env=_env())  # A alone
    assert p.returncode == 0, p.stderr[-3000:]
    assert "predicted" in p.stderr  # the predicted cost is printed before the run starts
    done_manifest = tmp_path / "cache" / A / "dem_yade_smoke" / "manifest.json"
    before = done_manifest.stat().st_mtime_ns
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_env(),
                            start_new_session=True)
    state_path = tmp_path / "runs" / "yade" / B / "smoke" / "state.json"

    def has_committed_checkpoint() -> bool:
        # A checkpoint file alone is not resumable until state.json records it (and its sha256).
        try:
            return json.loads(state_path.read_text()).get("checkpoint") is not None
        except (OSError, ValueError):
            return False

    deadline = time.time() + 600  # hang guard only: the verdict below does not depend on it
    while time.time() < deadline and not has_committed_checkpoint():
        time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGKILL)  # kill the whole sweep, YADE included, mid-run of B
    proc.wait()
    p = subprocess.run(args, capture_output=True, text=True, timeout=900, env=_env())
    assert p.returncode == 0, p.stderr[-3000:]
    assert json.loads(p.stdout)["scenarios"][B]["dem"] in ("ok", "not_steady")
    assert done_manifest.stat().st_mtime_ns == before  # A was not redone
    assert json.loads(state_path.read_text()).get("resumes", 0) >= 1  # B continued from its checkpoint


@pytest.mark.slow
@needs_lmp
@needs_yade
def test_engine_both_puts_yade_and_lammps_side_by_side(tmp_path):
    args = HARNESS + ["validate", A, "--engine", "both", "--fidelity", "smoke", "--routes", "algebraic",
                      "--no-existence", "--no-cost", "--jobs", "1", "--simulate-missing", "--out", str(tmp_path / "report"),
                      "--cache", str(tmp_path / "cache"), "--dem-root", str(tmp_path / "runs"),
                      "--results-root", str(tmp_path / "none"), "--json"]
    p = subprocess.run(args, capture_output=True, text=True, timeout=900, env=_env())
    assert p.returncode == 0, p.stderr[-3000:]
    rows = json.loads((tmp_path / "report" / "engine_agreement.json").read_text())
    assert {r["quantity"] for r in rows} == {"nu_core", "u_core", "T_core", "u_b", "Q_b", "h"}
    for r in rows:
        assert {"lammps", "yade", "sigma", "z", "steady"} <= set(r)
    # Same scene, same statistics: the dense core's ν must agree within 3 combined standard errors
    # plus 0.01 (smoke flows are still accelerating, so the two chaotic runs are not yet stationary).
    nu = next(r for r in rows if r["quantity"] == "nu_core")
    assert abs(nu["difference"]) <= 3 * nu["sigma"] + 0.01
    cost = json.loads((tmp_path / "report" / "engine_cost.json").read_text())
    assert {c["engine"] for c in cost} == {"yade", "lammps"} and all(c["steps_per_s"] > 0 for c in cost)
    csv = (tmp_path / "report" / "figures" / f"profiles_{A}.csv").read_text()
    assert "DEM (yade)" in csv and "DEM (lammps)" in csv
