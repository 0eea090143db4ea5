"""End to end: ``harness validate`` at the smoke level with the real YADE binary.

One module-scoped sweep (one scenario) feeds several checks; a second scenario is killed mid-run
and resumed. The continuum BVP gets a short time limit: the point here is the pipeline (a route
that times out must appear in the report as a classified result), not the BVP's verdict.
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

import pytest

pytestmark = [pytest.mark.yade, pytest.mark.skipif(shutil.which("yade") is None, reason="yade not on PATH "
                                                   "(apt-get install yade; ./scripts/setup does it)")]

HARNESS = [str(Path(sys.executable).with_name("harness"))]
A, B = "en0.5-th26", "en0.5-th28"


def _args(tmp: Path, *ids: str) -> list[str]:
    return HARNESS + ["validate", *ids, "--fidelity", "smoke", "--routes", "algebraic", "bvp", "--time-limit", "10",
                      "--jobs", "1", "--out", str(tmp / "report"), "--cache", str(tmp / "cache"),
                      "--dem-root", str(tmp / "runs"), "--json"]


def _run(tmp: Path, *ids: str, timeout: float = 900) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    p = subprocess.run(_args(tmp, *ids), capture_output=True, text=True, timeout=timeout, env=env)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout)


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
def sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("validate")
    t0 = time.perf_counter()
    summary = _run(tmp, A)
    return tmp, summary, time.perf_counter() - t0


def test_report_parses_and_every_figure_exists(sweep):
    tmp, summary, _ = sweep
    index = tmp / "report" / "index.html"
    parser = _Collect()
    parser.feed(index.read_text())
    assert parser.imgs and all(src.startswith("data:image/png;base64,") for src in parser.imgs)
    for href in parser.links:
        if not href.startswith("#"):
            assert (index.parent / href).exists(), href  # the CSV beside every figure
    figs = sorted((tmp / "report" / "figures").glob("*.png"))
    assert any(f.name == f"profiles_{A}.png" for f in figs)
    for f in figs:
        assert f.with_suffix(".csv").exists()


def test_claims_table_has_a_verdict_per_row(sweep):
    tmp, summary, _ = sweep
    rows = json.loads((tmp / "report" / "claims.json").read_text())
    assert len(rows) >= 6
    assert all(r["verdict"] in ("reproduced", "not reproduced", "not tested") for r in rows)
    assert all(r["why"] for r in rows)


def test_statuses_are_classified(sweep):
    _, summary, _ = sweep
    st = summary["scenarios"][A]
    assert st["dem"] in ("ok", "not_steady")  # smoke runs are short: either verdict is legitimate
    assert st["algebraic"] == "ok"
    assert st["bvp"] in ("ok", "no_steady_state", "diverged")  # classified, never a traceback


def test_rerun_reuses_the_cache(sweep):
    tmp, _, first_wall = sweep
    man = tmp / "cache" / A / "dem_yade_smoke" / "manifest.json"
    before = man.stat().st_mtime_ns
    t0 = time.perf_counter()
    _run(tmp, A)
    assert man.stat().st_mtime_ns == before  # nothing recomputed
    # Reading the cache and redrawing is far cheaper than a DEM run plus solves.
    assert time.perf_counter() - t0 < first_wall


def test_corrupted_cache_entry_is_recomputed(sweep):
    tmp, _, _ = sweep
    d = tmp / "cache" / A / "dem_yade_smoke"
    (d / "w1.csv").write_text("garbage\n")
    _run(tmp, A)
    man = json.loads((d / "manifest.json").read_text())
    assert "garbage" not in (d / "w1.csv").read_text() and "w1.csv" in man["files"]


def test_killed_sweep_resumes_without_redoing_finished_work(sweep):
    tmp, _, _ = sweep
    done_manifest = tmp / "cache" / A / "dem_yade_smoke" / "manifest.json"
    before = done_manifest.stat().st_mtime_ns
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen(_args(tmp, A, B), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
                            start_new_session=True)
    state_path = tmp / "runs" / "yade" / B / "smoke" / "state.json"

    def has_committed_checkpoint() -> bool:
        # A checkpoint file alone is not resumable until state.json records it (and its sha256);
        # killing in between legitimately restarts from scratch, so wait for the recorded one.
        try:
            return json.loads(state_path.read_text()).get("checkpoint") is not None
        except (OSError, ValueError):
            return False

    deadline = time.time() + 600
    while time.time() < deadline and not has_committed_checkpoint():
        time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGKILL)  # kill the whole sweep, YADE included, mid-run of B
    proc.wait()
    summary = _run(tmp, A, B)
    assert summary["scenarios"][B]["dem"] in ("ok", "not_steady")
    assert done_manifest.stat().st_mtime_ns == before  # A was not redone
    state = json.loads((tmp / "runs" / "yade" / B / "smoke" / "state.json").read_text())
    assert state.get("resumes", 0) >= 1  # B continued from its checkpoint, not from scratch


@pytest.mark.skipif(shutil.which("lmp") is None, reason="lmp not on PATH (apt-get install lammps; ./scripts/test does it)")
def test_engine_both_puts_yade_and_lammps_side_by_side(tmp_path):
    args = HARNESS + ["validate", A, "--engine", "both", "--fidelity", "smoke", "--routes", "algebraic",
                      "--no-existence", "--no-cost", "--jobs", "1", "--out", str(tmp_path / "report"),
                      "--cache", str(tmp_path / "cache"), "--dem-root", str(tmp_path / "runs"), "--json"]
    p = subprocess.run(args, capture_output=True, text=True, timeout=900, env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))
    assert p.returncode == 0, p.stderr[-3000:]
    rows = json.loads((tmp_path / "report" / "engine_agreement.json").read_text())
    assert {r["quantity"] for r in rows} == {"nu_core", "u_core", "T_core", "u_b", "Q_b"}
    for r in rows:
        assert {"lammps", "yade", "sigma", "z"} <= set(r)
    # Same scene, same statistics: the dense core's ν must agree within 3 combined standard errors
    # plus 0.01 (smoke flows are still accelerating, so the two chaotic runs are not yet stationary).
    nu = next(r for r in rows if r["quantity"] == "nu_core")
    assert abs(nu["difference"]) <= 3 * nu["sigma"] + 0.01
    cost = json.loads((tmp_path / "report" / "engine_cost.json").read_text())
    assert {c["engine"] for c in cost} == {"yade", "lammps"} and all(c["steps_per_s"] > 0 for c in cost)
    csv = (tmp_path / "report" / "figures" / f"profiles_{A}.csv").read_text()
    assert "DEM (yade)" in csv and "DEM (lammps)" in csv
