"""Strong scaling of LAMMPS over MPI ranks on the paper's full sidewall scene, and what a
paper-level run of it would cost on N ranks.

Units d = rho_p = g = 1. Scene: ``--scenario`` (default en0.7-th26-walls-base1320: 30 x 66 d,
27 500 flowing spheres between flat frictional sidewalls, over 1320 glued spheres whose mean edge
gap is the paper's 0.4 d) at ``--fidelity`` (default standard: the paper's tile and particles,
k_n = 2e4 m g/d). The scene is built once and run tilted for an untimed ``--t-warm``
(a loose lattice falling into a dense flow, on R ranks); then timed segments of ``--t`` (d/g)^1/2 from that
checkpoint alternate 1 rank, R ranks, 1 rank, ... (``--pairs``), each a fresh ``mpirun -np R lmp``
through the engine interface (process start and checkpoint read included, as in a run's segments).
Ranks run LAMMPS's own spatial domain decomposition. The reported speed-up is the median of the
per-pair ratios (absolute rates drift by tens of per cent within minutes on this machine);
efficiency = speed-up / R.

The prediction for N ranks uses Amdahl's law fitted to the measured R-rank speed-up
(serial fraction f = (R/S - 1)/(R - 1)), a model, stated as such: on a cluster the
communication cost per rank also depends on the network, which two ranks on one machine do not
measure. The paper-level steps are the scene's particle-steps predicted by `harness.dem.cost`
(committed runs' median steps to steady state and averaging) at k_n = 2e5 (dt = t_c/50, 3.2x
more steps per (d/g)^1/2 than standard).

Run on an otherwise idle machine (stop other jobs for the few minutes it takes): on two cores,
two ranks beside a running job measure the job, not the scaling. Writes
benchmarks/results/mpi_scaling.json. Not a test.

    .venv/bin/python benchmarks/bench_mpi_scaling.py [--ranks 2] [--pairs 3] [--t 0.5]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from harness import scenarios
from harness.dem import cost, fidelity
from harness.dem.contact import ContactParameters
from harness.dem.lammps import LammpsEngine

import bench_lammps  # noqa: E402 - the sibling benchmark's scene build and warm-up

OUT = Path(__file__).resolve().parent / "results" / "mpi_scaling.json"


def prepare(engine, sc, fid_name, contact, t_warm, root: Path) -> tuple[Path, Path, float]:
    """Build the scene and run it tilted for ``t_warm`` (untimed, `bench_lammps.prepare`):
    (script, checkpoint, wall s)."""
    t0 = time.monotonic()
    script, ck = bench_lammps.prepare(engine, sc, fid_name, contact, t_warm, root)
    return script, ck, time.monotonic() - t0


def one(engine, script: Path, ck: Path, theta: float, t_warm: float, t: float, n: int, tag: str) -> dict:
    """One timed segment of ``t`` (d/g)^1/2 from the warm checkpoint with ``engine``'s ranks."""
    d = script.parent.parent / tag
    (d / "segments").mkdir(parents=True, exist_ok=True)
    ctl = {"segment": "bench", "action": "continue", "load": str(ck), "reset_contacts": False,
           "theta_deg": theta, "t_end": t_warm + t, "log_dt": 0.2, "progress_s": 1e9,
           "energy_csv": str(d / "e.csv"), "status_json": str(d / "s.json"),
           "save": str(d / f"end{engine.checkpoint_suffix}")}
    t0 = time.monotonic()
    res = engine.run_segment(script, ctl, d, d / "run.log", None, None)
    wall = time.monotonic() - t0
    if not res.ok:
        raise RuntimeError(f"{engine.ranks} ranks: {res.failure}: {res.message}")
    s = res.status
    return {"ranks": engine.ranks, "steps": s["steps"], "wall_s": wall, "steps_per_s": s["steps"] / wall,
            "particle_steps_per_s": s["steps"] * n / wall, "KE_end": s.get("KE")}


def amdahl(speedup: float, r: int) -> float:
    """Serial fraction f of Amdahl's law S(R) = 1 / (f + (1 - f)/R) from one measured S(R)."""
    return (r / speedup - 1.0) / (r - 1.0)


def predicted(f: float, n: int) -> float:
    return 1.0 / (f + (1.0 - f) / n)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="en0.7-th26-walls-base1320")
    ap.add_argument("--fidelity", default="standard")
    ap.add_argument("--ranks", type=int, default=2, help="ranks compared with one")
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--t", type=float, default=0.5, help="timed simulated time per segment, (d/g)^1/2")
    ap.add_argument("--t-warm", type=float, default=8.0,
                    help="untimed tilted flow from the loose lattice first (on R ranks), so that the timed part is "
                         "a dense flow")
    ap.add_argument("--out", default=str(OUT), help=f"result JSON (default {OUT})")
    a = ap.parse_args()
    if a.ranks < 2:
        raise SystemExit("--ranks must be >= 2 (it is compared with one rank)")
    fid = fidelity.get(a.fidelity)
    full = scenarios.get(a.scenario)
    sc = fid.apply(full)
    c = ContactParameters.from_restitution(sc.en, sc.kn, sc.mu, sc.mu_wall)
    one_rank, many = LammpsEngine(ranks=1), LammpsEngine(ranks=a.ranks)
    rows = []
    with tempfile.TemporaryDirectory(prefix="ekt-bench-mpi-") as tmp:
        script, ck, warm_s = prepare(many, sc, fid.name, c, a.t_warm, Path(tmp))
        print(f"built and warmed {sc.n_flowing} spheres in {warm_s:.0f} s")
        for k in range(a.pairs):
            r1 = one(one_rank, script, ck, sc.theta, a.t_warm, a.t, sc.n_flowing, f"r1_{k}")
            rn = one(many, script, ck, sc.theta, a.t_warm, a.t, sc.n_flowing, f"r{a.ranks}_{k}")
            rows.append({"one": r1, "many": rn, "speedup": rn["steps_per_s"] / r1["steps_per_s"]})
            print(f"pair {k}: 1 rank {r1['steps_per_s']:.1f} steps/s, {a.ranks} ranks {rn['steps_per_s']:.1f} "
                  f"steps/s, speed-up {rows[-1]['speedup']:.2f}")
    s = statistics.median(r["speedup"] for r in rows)
    f = min(max(amdahl(s, a.ranks), 0.0), 1.0)
    rate1 = statistics.median(r["one"]["steps_per_s"] for r in rows)
    # a paper-level run of the full scene: the committed runs' particle-steps model at k_n = 2e5
    pred = cost.predict_cost(full, "paper", "lammps")
    steps = pred.get("steps")
    # the measured rate is at standard k_n (the same work per step: a step's cost does not depend on k_n)
    cluster = []
    for n in (1, 2, 4, 8, 16, 32, 64):
        sp = predicted(f, n)
        cluster.append({"ranks": n, "speedup_amdahl": sp, "efficiency": sp / n,
                        "paper_run_h": (steps / (rate1 * sp) / 3600.0) if steps else None})
    doc = {"scenario": full.id, "fidelity": fid.name, "n_flowing": sc.n_flowing, "n_base": sc.n_base,
           "lx": sc.lx, "ly": sc.ly, "kn_mgd": sc.kn, "dt": c.dt, "t_simulated": a.t, "t_warm": a.t_warm,
           "lammps_version": one_rank.version(), "cpu_count": os.cpu_count(), "ranks": a.ranks,
           "median_steps_per_s": {"1": rate1, str(a.ranks): statistics.median(r["many"]["steps_per_s"] for r in rows)},
           "median_speedup": s, "efficiency": s / a.ranks, "amdahl_serial_fraction": f,
           "paper_level_prediction": {"steps": steps, "basis": pred, "per_ranks": cluster,
                                      "model": "Amdahl's law with the serial fraction from the measured speed-up; "
                                               "a step costs the same at k_n = 2e5 as at 2e4, paper needs more steps"},
           "note": "timed: fresh engine process per segment from one warm checkpoint (start-up and checkpoint read "
                   "included); 1-rank and R-rank segments alternate; the speed-up is the median of the pair ratios",
           "pairs": rows, "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp_out = out.with_suffix(".json.tmp")
    tmp_out.write_text(json.dumps(doc, indent=1, default=str) + "\n")
    tmp_out.replace(out)
    print(f"speed-up {s:.2f} on {a.ranks} ranks (efficiency {s / a.ranks:.2f}, serial fraction {f:.3f}); wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
