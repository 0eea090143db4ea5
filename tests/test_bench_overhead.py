"""The harness-overhead benchmark runs and writes its JSON (a small version: smoke level, real LAMMPS)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(shutil.which("lmp") is None, reason="LAMMPS (lmp) not installed")
def test_overhead_benchmark_writes_its_json_and_keeps_earlier_labels(tmp_path):
    out = tmp_path / "overhead.json"
    out.write_text(json.dumps({"runs": [{"engine": "lammps", "code_note": "before", "written": "2000",
                                         "median_overhead": 0.1}]}))
    cmd = [sys.executable, "benchmarks/bench_overhead.py", "--fidelity", "smoke", "--scenario", "en0.7-th26-base180",
           "--pairs", "1", "--segments", "2", "--out", str(out), "--label", "after"]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    runs = json.loads(out.read_text())["runs"]
    assert [r["code_note"] for r in runs] == ["before", "after"]  # a measurement before a change is kept
    r = runs[-1]
    assert r["fidelity"] == "smoke" and r["segments_per_attempt"] == 2 and len(r["pairs"]) == 1
    h, b = r["pairs"][0]["harness"], r["pairs"][0]["bare"]
    assert h["steps"] == b["steps"] > 0  # the same steps both ways
    assert 0 < h["engine_wall_s"] < h["wall_s"] and 0 <= h["between_segments_fraction"] < 1
    assert r["median_overhead"] == pytest.approx((h["wall_s"] / h["steps"]) / (b["wall_s"] / b["steps"]) - 1)
