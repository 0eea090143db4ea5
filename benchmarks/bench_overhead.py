"""What the harness costs on top of the engine: a segmented `harness run` against one bare engine run.

Units d = rho_p = g = 1 (times in (d/g)^1/2). Scene: a committed steady paper-level entry
(default LAMMPS en0.7-th26, 3630 flowing spheres, k_n = 2e5, dt = t_c/50), started from its end
checkpoint both ways, side by side in alternating pairs (absolute rates drift by +-25 % within
minutes on this machine; the ratio of a pair is measured under the same conditions):

- **harness**: ``harness run ID --fidelity paper --from-dir ENTRY`` - every segment a fresh engine
  process that reads the previous checkpoint and writes the next one, its energy log, the end
  state's layering input, then the harness's steady test, layering check and state write - stopped
  (SIGKILL) as soon as its saved state lists ``--segments`` segments; its cost is the wall time from
  the command's start to that moment, the steps those segments advanced.
- **bare**: one engine process from the same checkpoint to the same simulated end time, logging
  the energy at the same interval, nothing else.

overhead = (harness wall / harness steps) / (bare wall / bare steps) - 1, per pair (which of the two
runs first alternates from pair to pair); the median of the pairs is reported (target <= 5 %).
Beside it, the harness's own share of its wall time, between the engine processes
(``between_segments_fraction`` = 1 - engine wall / harness wall), which a drift of the machine's
speed between the two runs of a pair does not change. A continued run starts in the flow phase (no snapshots);
the averaging phase's extra cost, the snapshots (dump every ``snapshot_dt``, conversion to .npz), is
measured the same way on one engine segment with and without snapshots (``snapshot_overhead``).

Writes benchmarks/results/overhead.json. Not a test. Run from the repository root:

    nice -n 5 .venv/bin/python benchmarks/bench_overhead.py [--pairs 2] [--segments 3] [--engine lammps]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from continuum.fileio import atomic_write_text  # noqa: E402
from harness import scenarios  # noqa: E402
from harness.dem import fidelity  # noqa: E402
from harness.dem.contact import ContactParameters  # noqa: E402

OUT = ROOT / "benchmarks" / "results" / "overhead.json"
HARNESS = [sys.executable, "-m", "harness.cli"]


def _engine(name: str):
    if name == "lammps":
        from harness.dem.lammps import LammpsEngine
        return LammpsEngine()
    from harness.dem.yade import YadeEngine
    return YadeEngine(threads=1)


def harness_attempt(sid: str, entry: Path, engine: str, n_segments: int, root: Path, guard_s: float,
                    level: str = "paper", segment_t: float | None = None) -> dict:
    """`harness run --from-dir` until its state lists ``n_segments`` segments; then SIGKILL."""
    run_dir = root / engine / sid / level
    cmd = HARNESS + ["run", sid, "--fidelity", level, "--engine", engine, "--from-dir", str(entry),
                     "--root", str(root), "--quiet"] + ([] if segment_t is None else ["--segment-t", f"{segment_t:g}"])
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    st = {}
    while time.monotonic() - t0 < guard_s:
        try:
            st = json.loads((run_dir / "state.json").read_text())
        except (OSError, ValueError):
            st = {}
        if len(st.get("segments") or []) >= n_segments:
            break
        if proc.poll() is not None:
            raise RuntimeError(f"harness run ended before {n_segments} segments: {proc.stderr.read()[-800:]}")
        time.sleep(0.02)
    wall = time.monotonic() - t0
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate()
    segs = st["segments"][:n_segments]
    return {"wall_s": wall, "steps": int(sum(s["steps"] for s in segs)), "t_end": float(segs[-1]["t_end"]),
            "segments": len(segs), "engine_wall_s": float(sum(s["wall_s"] for s in segs)),
            "phases": sorted({s["phase"] for s in segs})}


def bare(engine, script: Path, ck: Path, theta: float, t_end: float, log_dt: float, work: Path,
         snapshot_dt: float | None = None) -> dict:
    """One engine process from checkpoint ``ck`` to ``t_end`` (optionally with snapshots)."""
    work.mkdir(parents=True, exist_ok=True)
    (work / "segments").mkdir(exist_ok=True)
    ctl = {"segment": "bare", "action": "continue", "load": str(ck), "reset_contacts": False,
           "theta_deg": theta, "t_end": t_end, "log_dt": log_dt, "progress_s": 1e9,
           "energy_csv": str(work / "e.csv"), "status_json": str(work / "s.json"),
           "save": str(work / f"end{engine.checkpoint_suffix}")}
    if snapshot_dt is not None:
        (work / "snapshots").mkdir(exist_ok=True)
        ctl.update(snapshot_dir=str(work / "snapshots"), snapshot_dt=snapshot_dt, snapshot_index=0)
    t0 = time.monotonic()
    res = engine.run_segment(script, ctl, work, work / "run.log", None, None)
    wall = time.monotonic() - t0
    if not res.ok:
        raise RuntimeError(f"{engine.name} bare run: {res.failure}: {res.message}")
    return {"wall_s": wall, "steps": int(res.status["steps"]),
            "snapshots": len(list((work / "snapshots").glob("snap_*.npz"))) if snapshot_dt else 0}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="en0.7-th26")
    ap.add_argument("--engine", default="lammps", choices=("lammps", "yade"))
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--segments", type=int, default=3, help="harness segments per attempt (default 3)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--fidelity", default="paper", help="level of the committed entry started from (default paper; "
                    "smoke: the test of this script)")
    ap.add_argument("--segment-t", type=float, default=None,
                    help="segment length in (d/g)^1/2 (default: the level's); shorter segments bound the fixed "
                    "cost of a segment from above for a slow engine (YADE at paper level: ~10 min per 10 (d/g)^1/2)")
    ap.add_argument("--label", default="",
                    help="what code was measured (e.g. a fix); the file keeps one run per engine and label, so a "
                    "measurement before a change stays beside the one after it")
    a = ap.parse_args(argv)
    from validation import dataset

    fid = fidelity.get(a.fidelity)
    entry = dataset.entry_dir(dataset.RESULTS_DIR, fid.name, a.engine, a.scenario)
    prov = json.loads((entry / "provenance.json").read_text())
    sc = fid.apply(scenarios.get(a.scenario))
    contact = ContactParameters.from_restitution(sc.en, sc.kn, sc.mu, sc.mu_wall)
    eng = _engine(a.engine)
    ck = next(entry.glob("checkpoint*"))
    t_start = float(prov["t_end"])
    seg_t = float(a.segment_t or fid.segment_t)
    pairs = []
    with tempfile.TemporaryDirectory(prefix="ekt-bench-overhead-") as tmp:
        tmp = Path(tmp)
        script = tmp / getattr(eng, "script_name", "script.py")
        eng.write_script(script, sc, fid.name, contact)
        t_end = None
        for k in range(a.pairs):
            # alternate which of the two runs first, so that a drift of the machine's speed within a
            # pair does not always favour the same side
            order = ("harness", "bare") if k % 2 == 0 else ("bare", "harness")
            res = {}
            for which in order:
                if which == "harness":
                    root = tmp / f"h{k}"
                    res["harness"] = harness_attempt(a.scenario, entry, a.engine, a.segments, root, guard_s=4 * 3600,
                                                    level=fid.name, segment_t=seg_t)
                    shutil.rmtree(root, ignore_errors=True)
                    if t_end is None:
                        hh = res["harness"]["t_end"]
                        t_end = hh if hh > t_start else t_start + hh
                else:
                    if t_end is None:  # the bare run needs the harness's end time: one harness run first
                        t_end = t_start + a.segments * seg_t
                    res["bare"] = bare(eng, script, ck, sc.theta, t_end, fid.log_dt, tmp / f"b{k}")
                    shutil.rmtree(tmp / f"b{k}", ignore_errors=True)
            h, b = res["harness"], res["bare"]
            h["between_segments_fraction"] = 1.0 - h["engine_wall_s"] / h["wall_s"]
            ratio = (h["wall_s"] / h["steps"]) / (b["wall_s"] / b["steps"])
            pairs.append({"harness": h, "bare": b, "overhead": ratio - 1.0})
            print(f"pair {k}: harness {h['steps']} steps in {h['wall_s']:.1f} s ({h['segments']} segments, "
                  f"engine {h['engine_wall_s']:.1f} s), bare {b['steps']} steps in {b['wall_s']:.1f} s: "
                  f"overhead {100 * (ratio - 1):+.1f} %", flush=True)
        # snapshots: one segment of the level's length with and without them, alternating
        snap = []
        for k in range(a.pairs):
            w = bare(eng, script, ck, sc.theta, t_start + seg_t, fid.log_dt, tmp / f"s{k}", fid.snapshot_dt)
            n = bare(eng, script, ck, sc.theta, t_start + seg_t, fid.log_dt, tmp / f"n{k}")
            snap.append({"with": w, "without": n, "overhead": (w["wall_s"] / w["steps"]) / (n["wall_s"] / n["steps"]) - 1})
            print(f"snapshots pair {k}: {w['snapshots']} snapshots {w['wall_s']:.1f} s vs none {n['wall_s']:.1f} s: "
                  f"{100 * snap[-1]['overhead']:+.1f} %", flush=True)
    doc = {"benchmark": "harness overhead: segmented harness run vs one bare engine process (side by side)",
           "units": "d = rho_p = g = 1; wall_s in wall-clock seconds",
           "scenario": a.scenario, "engine": a.engine, "engine_version": eng.version(), "fidelity": fid.name,
           "n_flowing": sc.n_flowing, "segment_t": seg_t, "level_segment_t": fid.segment_t, "log_dt": fid.log_dt,
           "snapshot_dt": fid.snapshot_dt, "segments_per_attempt": a.segments, "start": str(entry.relative_to(ROOT)),
           "median_overhead": statistics.median(p["overhead"] for p in pairs),
           # the harness's own time between engine processes (start-up, state, checks), a fraction of its
           # wall time that does not depend on the machine's speed drifting between the two runs
           "median_between_segments_fraction": statistics.median(p["harness"]["between_segments_fraction"]
                                                                for p in pairs),
           "median_snapshot_overhead": statistics.median(p["overhead"] for p in snap),
           # the fixed cost of one segment (harness wall minus the bare run's time for the same steps,
           # per segment) and the overhead it implies at the level's own segment length
           "median_fixed_s_per_segment": statistics.median(
               (p["harness"]["wall_s"] - p["bare"]["wall_s"] * p["harness"]["steps"] / p["bare"]["steps"])
               / p["harness"]["segments"] for p in pairs),
           "target": 0.05, "pairs": pairs, "snapshot_pairs": snap, "code_note": a.label,
           "command": f"benchmarks/bench_overhead.py --engine {a.engine} --fidelity {fid.name} --pairs {a.pairs} "
                      f"--segments {a.segments}" + (f" --segment-t {a.segment_t:g}" if a.segment_t else "")
                      + (f" --label '{a.label}'" if a.label else ""),
           "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    out = a.out
    bare_s_per_t = statistics.median(p["bare"]["wall_s"] / (a.segments * seg_t) for p in pairs)
    doc["overhead_at_level_segment_t"] = doc["median_fixed_s_per_segment"] / (bare_s_per_t * fid.segment_t)
    if out.exists():  # one file, one entry per engine and label (a change measured before and after)
        old = json.loads(out.read_text())
        runs = {(r["engine"], r.get("code_note", "")): r for r in old.get("runs", [])}
    else:
        runs = {}
    runs[(a.engine, a.label)] = doc
    ordered = sorted(runs.values(), key=lambda r: (r["engine"], r.get("written", "")))
    atomic_write_text(out, json.dumps({"runs": ordered}, indent=1) + "\n")
    print(f"median harness overhead {100 * doc['median_overhead']:+.1f} %, snapshots "
          f"{100 * doc['median_snapshot_overhead']:+.1f} %; wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
