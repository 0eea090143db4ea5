"""Faults at scale: a real DEM run killed with SIGKILL at random moments resumes every time.

Units d = rho_p = g = 1 (times in (d/g)^1/2). One scene (default en0.5-th26 at the smoke level, LAMMPS,
segments of 2 (d/g)^1/2 so that a kill can land in many segments) is run twice:

- **reference**: uninterrupted, ``harness run`` once;
- **killed**: ``harness run`` started again and again, its whole process group (harness and engine)
  SIGKILLed at a random moment of each attempt, ``--kills`` times; then run once more to the end.

Kill moments (``numpy`` generator ``--seed``): ``--kills`` simulated times drawn uniformly over the
reference run, sorted; attempt k waits until the run's saved state has reached the k-th, then a
random fraction of one segment's wall time more, and kills (so kills land inside segments, in
snapshot conversion, in writes, and in start-ups when two targets fall in one segment). The
schedule is wall-clock; the checks below are not - they must hold whatever the moment.
Each kill records what the run was doing (the phase of its saved state, whether engine dumps were
waiting to be converted into snapshots, the segment). After the last attempt the killed run must

1. have finished (``status.json``, state phase "done"), with the reference's status;
2. have an energy series that is **continuous**: times strictly increasing, every step between
   0.5 and 1.5 log intervals (no gap, no duplicate from a replayed segment);
3. list every segment once, contiguous, the steps being their sum (no replayed segment counted
   twice);
4. have an **intact averaging window**: snapshots ``snap_000000 ...`` contiguous, as many as the
   status reports, their times increasing by the level's snapshot interval, none before the window's
   start; the same number of steps as the reference (segments have fixed step counts, a killed one
   is replayed from its checkpoint).

Then the export (``harness dem-export``) of the killed run is itself killed ``--export-kills``
times and rerun: the entry must match a clean export of the same run directory file by file
(sha256 of every profile and of cg_attrs.json), and no partial entry may be left behind. Last, one
byte of the exported profile is flipped: reading the entry must fail with a message that names
the file and the checksum (``validation.dataset.load_entry(..., strict=True)``).

Writes ``benchmarks/results/kill_at_random.json`` (every kill, every check). Run from the
repository root (LAMMPS must be installed):

    nice -n 5 .venv/bin/python benchmarks/bench_kill_at_random.py --kills 20 --export-kills 3

The small version (3 kills, 1 export kill) is tests/test_kill_at_random.py.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
HARNESS = [sys.executable, "-m", "harness.cli"]
RESULT = ROOT / "benchmarks" / "results" / "kill_at_random.json"


def _run_cmd(scenario: str, fidelity: str, engine: str, root: Path, segment_t: float) -> list[str]:
    return HARNESS + ["run", scenario, "--fidelity", fidelity, "--engine", engine, "--root", str(root),
                      "--segment-t", str(segment_t), "--quiet", "--json"]


def _start(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _kill_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.communicate()


def _what(run_dir: Path) -> dict[str, Any]:
    """What the run was doing, read from its files right after the kill."""
    out: dict[str, Any] = {"phase": None, "segment": None, "dumps_pending": False}
    try:
        st = json.loads((run_dir / "state.json").read_text())
        out.update(phase=st.get("phase"), segment=st.get("segment"), t=st.get("t"))
    except (OSError, ValueError):
        out["phase"] = "no state yet"
    work = run_dir / "lammps_work"
    out["dumps_pending"] = work.is_dir() and any(work.glob("atoms.*.dump"))
    return out


def run_to_end(cmd: list[str], guard_s: float) -> tuple[int, str, str]:
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=guard_s)
    return p.returncode, p.stdout, p.stderr


def _state_t(run_dir: Path) -> float:
    try:
        return float(json.loads((run_dir / "state.json").read_text()).get("t") or 0.0)
    except (OSError, ValueError, TypeError):
        return 0.0


def killed_attempts(cmd: list[str], run_dir: Path, targets: np.ndarray, delays: np.ndarray,
                    guard_s: float) -> list[dict]:
    """One attempt per kill: start ``cmd``, wait until its saved state has reached the simulated time
    ``targets[k]`` (already reached: at once), then ``delays[k]`` wall seconds more (a random point
    inside the following segment, conversion or write), then SIGKILL the process group. An attempt
    that ends by itself is recorded as finished (not killed) and the schedule stops."""
    rows = []
    for k, (target, delay) in enumerate(zip(targets, delays)):
        proc = _start(cmd)
        t0 = time.monotonic()
        while proc.poll() is None and _state_t(run_dir) < target and time.monotonic() - t0 < guard_s:
            time.sleep(0.02)
        deadline = time.monotonic() + float(delay)
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        if proc.poll() is not None:
            proc.communicate()
            rows.append({"kill": k, "target_t": round(float(target), 3), "at_s": round(time.monotonic() - t0, 3),
                         "killed": False, "rc": proc.returncode, **_what(run_dir)})
            break
        _kill_group(proc)
        rows.append({"kill": k, "target_t": round(float(target), 3), "at_s": round(time.monotonic() - t0, 3),
                     "killed": True, **_what(run_dir)})
    return rows


def _snapshot_time(path: Path) -> float:
    with np.load(path) as f:
        if "time" in f.files:
            return float(f["time"])
        return float(json.loads(str(f["meta"]))["time"])


def check_run(run_dir: Path, ref_dir: Path, log_dt: float, snapshot_dt: float) -> dict[str, Any]:
    """The checks 1, 2 and 4 of the module docstring; each is (passed, detail)."""
    checks: dict[str, Any] = {}
    st = json.loads((run_dir / "state.json").read_text())
    status = json.loads((run_dir / "status.json").read_text()) if (run_dir / "status.json").exists() else {}
    ref = json.loads((ref_dir / "status.json").read_text())
    checks["finished"] = (st.get("phase") == "done" and status.get("status") == ref["status"],
                          f"phase {st.get('phase')}, status {status.get('status')} (reference {ref['status']})")
    e = np.genfromtxt(run_dir / "energy.csv", delimiter=",", names=True)
    dt = np.diff(e["t"])
    ok = bool(dt.size and np.all(dt > 0.5 * log_dt) and np.all(dt < 1.5 * log_dt))
    checks["energy_continuous"] = (ok, f"{e.size} rows, steps between samples {dt.min():.4g}..{dt.max():.4g} "
                                       f"(log interval {log_dt:g})")
    snaps = sorted((run_dir / "snapshots").glob("snap_*.npz"))
    names_ok = [p.name for p in snaps] == [f"snap_{i:06d}.npz" for i in range(len(snaps))]
    times = np.array([_snapshot_time(p) for p in snaps])
    sd = np.diff(times)
    # snapshot times come from the engine's clock, an integer number of steps: within 1 % of the interval
    spacing_ok = bool(sd.size == 0 or np.all(np.abs(sd - snapshot_dt) < 0.01 * snapshot_dt))
    t_avg0 = st.get("t_avg0")
    start_ok = bool(times.size == 0 or (t_avg0 is not None and times[0] >= t_avg0 - 1e-9))
    n_ok = len(snaps) == status.get("n_snapshots") == st.get("snapshot_index")
    checks["window_intact"] = (names_ok and spacing_ok and start_ok and n_ok,
                               f"{len(snaps)} snapshots (status {status.get('n_snapshots')}, state "
                               f"{st.get('snapshot_index')}), contiguous names {names_ok}, spacing "
                               f"{'ok' if spacing_ok else sd.tolist()}, first at {times[0] if times.size else None} "
                               f">= window start {t_avg0}")
    checks["same_steps_as_reference"] = (status.get("steps") == ref.get("steps"),
                                         f"{status.get('steps')} steps (reference {ref.get('steps')})")
    return checks


def _entry_hashes(entry: Path) -> dict[str, str]:
    from validation.cache import sha256_bytes

    return {p.name: sha256_bytes(p.read_bytes())
            for p in sorted(entry.iterdir()) if p.name.startswith("profiles_") or p.name == "cg_attrs.json"}


def export_checks(run_dir: Path, work: Path, n_kills: int, rng: np.random.Generator, guard_s: float) -> dict[str, Any]:
    """Export killed ``n_kills`` times then completed, against a clean export; then a flipped byte."""
    from validation import dataset

    clean, killed = work / "export_clean", work / "export_killed"
    cmd = HARNESS + ["dem-export", str(run_dir), "--json"]
    t0 = time.monotonic()
    rc, out, err = run_to_end(cmd + ["--dest", str(clean)], guard_s)
    wall = time.monotonic() - t0
    if rc != 0:
        return {"clean_export": (False, err[-500:])}
    kills = killed_attempts(cmd + ["--dest", str(killed)], run_dir, np.zeros(n_kills),
                            rng.uniform(0.05, 0.95, n_kills) * wall, guard_s)
    rc, out, err = run_to_end(cmd + ["--dest", str(killed)], guard_s)
    # after the rerun: no staging folder of a killed export may remain beside the entry
    leftovers = [str(p.relative_to(killed)) for p in killed.rglob("*") if p.is_dir() and not (p / "manifest.json").exists()
                 and any(f.is_file() for f in p.iterdir())] if killed.exists() else []
    rel = run_dir.relative_to(run_dir.parents[2])  # <engine>/<scenario>/<fidelity>
    eng, sid, fid = rel.parts
    e_clean = dataset.entry_dir(clean, fid, eng, sid)
    e_killed = dataset.entry_dir(killed, fid, eng, sid)
    checks: dict[str, Any] = {"export_kills": kills}
    checks["no_partial_entry_after_kills"] = (not leftovers, f"non-empty directories without a manifest: {leftovers}")
    same = rc == 0 and _entry_hashes(e_clean) == _entry_hashes(e_killed)
    checks["export_matches_clean"] = (same, f"rc {rc}; {len(_entry_hashes(e_clean))} files compared")
    # a flipped byte in a committed profile must be named, not silently skipped
    victim = e_killed / "profiles_w1.csv"
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0x01
    victim.write_bytes(bytes(data))
    try:
        dataset.load_entry(killed, fid, eng, sid, strict=True)
        checks["corruption_detected"] = (False, "load_entry(strict=True) accepted a corrupted profile")
    except dataset.CorruptEntry as exc:
        msg = str(exc)
        checks["corruption_detected"] = ("profiles_w1.csv" in msg and "sha256" in msg, msg[:300])
    checks["corrupt_entry_not_used"] = (dataset.load_entry(killed, fid, eng, sid) is None,
                                        "load_entry (default) returns None for the corrupted entry")
    return checks


def campaign(work: Path, n_kills: int, export_kills: int, seed: int, scenario: str = "en0.5-th26",
             fidelity: str = "smoke", engine: str = "lammps", segment_t: float = 2.0,
             guard_s: float = 1800.0) -> dict[str, Any]:
    from harness.dem import fidelity as fid_mod

    level = fid_mod.get(fidelity)
    rng = np.random.default_rng(seed)
    work.mkdir(parents=True, exist_ok=True)
    ref_root, kill_root = work / "reference", work / "killed"
    t0 = time.monotonic()
    rc, out, err = run_to_end(_run_cmd(scenario, fidelity, engine, ref_root, segment_t), guard_s)
    ref_wall = time.monotonic() - t0
    if rc != 0:
        raise RuntimeError(f"reference run failed (rc {rc}): {err[-1000:]}")
    ref_dir = ref_root / engine / scenario / fidelity
    run_dir = kill_root / engine / scenario / fidelity
    cmd = _run_cmd(scenario, fidelity, engine, kill_root, segment_t)
    ref_state = json.loads((ref_dir / "state.json").read_text())
    seg_wall = ref_wall / max(1, int(ref_state.get("segment") or 1))  # wall time of one segment
    targets = np.sort(rng.uniform(0.0, float(ref_state["t"]), n_kills))
    kills = killed_attempts(cmd, run_dir, targets, rng.uniform(0.0, 1.0, n_kills) * seg_wall, guard_s)
    rc, out, err = run_to_end(cmd, guard_s)
    checks: dict[str, Any] = {"final_attempt_rc": (rc == 0, f"rc {rc} {err[-300:] if rc else ''}")}
    checks.update(check_run(run_dir, ref_dir, level.log_dt, level.snapshot_dt))
    st = json.loads((run_dir / "state.json").read_text())
    names = [g["name"] for g in st.get("segments", [])]
    contiguous = names == [f"seg_{i:04d}" for i in range(1, len(names) + 1)]
    summed = int(sum(g["steps"] for g in st.get("segments", []))) == int(st.get("steps") or -1)
    # a resume is recorded when the resumed run first saves its state: one killed before that
    # leaves no trace, so the count is at most the number of kills (and at least 1)
    checks["segments_contiguous_once_each"] = (contiguous and summed and 1 <= int(st.get("resumes", 0)) <= len(kills),
                                               f"{len(names)} segments seg_0001..{names[-1] if names else None} "
                                               f"(contiguous {contiguous}), steps = sum of the segments' {summed}, "
                                               f"{st.get('resumes', 0)} recorded resumes for "
                                               f"{sum(k['killed'] for k in kills)} kills")
    exp = export_checks(run_dir, work, export_kills, rng, guard_s) if export_kills >= 0 else {}
    export_kill_rows = exp.pop("export_kills", [])
    checks.update(exp)
    return {
        "benchmark": "SIGKILL at random moments: resume and export integrity (real engine)",
        "units": "d = rho_p = g = 1; times in (d/g)^1/2; at_s in wall-clock seconds after the attempt's start",
        "scenario": scenario, "fidelity": fidelity, "engine": engine, "segment_t": segment_t, "seed": seed,
        "reference_wall_s": round(ref_wall, 2), "kills": kills, "export_kills": export_kill_rows,
        "kills_by_phase": {ph: sum(1 for k in kills if k["killed"] and k["phase"] == ph)
                           for ph in sorted({str(k["phase"]) for k in kills})},
        "kills_with_dumps_pending": sum(1 for k in kills if k["killed"] and k["dumps_pending"]),
        "checks": {k: {"passed": bool(v[0]), "detail": v[1]} for k, v in checks.items()},
        "all_passed": all(bool(v[0]) for v in checks.values()),
        "command": " ".join(["benchmarks/bench_kill_at_random.py", "--kills", str(n_kills), "--export-kills",
                             str(export_kills), "--seed", str(seed)]),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=20, help="SIGKILLs of the run (default 20)")
    ap.add_argument("--export-kills", type=int, default=3, help="SIGKILLs of the export (default 3)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--scenario", default="en0.5-th26")
    ap.add_argument("--engine", default="lammps", choices=("lammps", "yade"))
    ap.add_argument("--work", type=Path, default=None, help="scratch directory (default: a new one in /tmp, removed)")
    ap.add_argument("--out", type=Path, default=RESULT)
    a = ap.parse_args(argv)
    if a.kills < 1 or a.export_kills < 0:
        ap.error("--kills must be >= 1 and --export-kills >= 0")
    import tempfile

    work = a.work or Path(tempfile.mkdtemp(prefix="kill_at_random."))
    try:
        doc = campaign(work, a.kills, a.export_kills, a.seed, a.scenario, engine=a.engine)
    finally:
        if a.work is None:
            shutil.rmtree(work, ignore_errors=True)
    from continuum.fileio import atomic_write_text

    atomic_write_text(a.out, json.dumps(doc, indent=2, default=str) + "\n")
    for name, c in doc["checks"].items():
        print(f"{'PASS' if c['passed'] else 'FAIL'} {name}: {c['detail']}")
    print(f"kills by phase {doc['kills_by_phase']}, with dumps pending {doc['kills_with_dumps_pending']}")
    return 0 if doc["all_passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
