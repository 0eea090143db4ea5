"""Faults, small: the kill-at-random benchmark (`benchmarks/bench_kill_at_random.py`) on a real
LAMMPS smoke run - 3 SIGKILLs of the run at random points, 1 of its export - plus the manifest
check of a committed entry on synthetic files. The large version (20 kills) writes
benchmarks/results/kill_at_random.json."""

from __future__ import annotations

import hashlib
import importlib.util
import json
import shutil
from pathlib import Path

import pytest

from validation import dataset

_path = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_kill_at_random.py"
_spec = importlib.util.spec_from_file_location("bench_kill_at_random", _path)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

needs_lmp = pytest.mark.skipif(shutil.which("lmp") is None, reason="LAMMPS (lmp) not installed")


@needs_lmp
def test_a_run_killed_at_random_moments_resumes_with_its_series_and_window_intact(tmp_path):
    # segments of 4 (d/g)^1/2: half the engine start-ups of the benchmark's 2, kills still land inside them
    doc = bench.campaign(tmp_path, n_kills=3, export_kills=1, seed=11, segment_t=4.0)
    failed = {k: c["detail"] for k, c in doc["checks"].items() if not c["passed"]}
    assert not failed, failed
    assert sum(k["killed"] for k in doc["kills"]) >= 1  # at least one kill landed before the run ended


def _entry(root: Path) -> Path:
    d = dataset.entry_dir(root, "smoke", "lammps", "en0.5-th26")
    d.mkdir(parents=True)
    files = {"provenance.json": b"{}", "status.json": b'{"status": "ok"}', "profiles_w1.csv": b"z,nu\n1.0,0.5\n"}
    for name, data in files.items():
        (d / name).write_bytes(data)
    man = {"key": "k", "payload": {}, "files": {n: hashlib.sha256(b).hexdigest() for n, b in files.items()}}
    (d / "manifest.json").write_text(json.dumps(man))
    return d


def test_manifest_problems_name_the_file_and_the_checksum(tmp_path):
    d = _entry(tmp_path)
    assert dataset.manifest_problems(d) == []
    (d / "profiles_w1.csv").write_bytes(b"z,nu\n1.0,0.6\n")  # one digit changed
    (d / "status.json").unlink()
    probs = dataset.manifest_problems(d)
    assert len(probs) == 2
    assert any("profiles_w1.csv: sha256" in p and "differs from manifest.json" in p for p in probs)
    assert any("status.json: missing" in p for p in probs)
    with pytest.raises(dataset.CorruptEntry, match="profiles_w1.csv: sha256"):
        dataset.load_entry(tmp_path, "smoke", "lammps", "en0.5-th26", strict=True)
    assert dataset.load_entry(tmp_path, "smoke", "lammps", "en0.5-th26") is None
    (d / "manifest.json").write_text("{not json")
    assert "unreadable" in dataset.manifest_problems(d)[0]
