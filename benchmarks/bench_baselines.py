"""Baseline routes μ(I) and NGF: cost, accuracy against the DEM, steady θ range (a benchmark, not a test).

For every committed no-sidewall DEM profile (`validation.baseline_fit.discover`): each baseline
route and parameter set ("fit", "jop2006"; NGF also "fit_wall") with the DEM's base slip u(z_b),
and the algebraic EKT route for reference (Richman's base slip, and the DEM's u_b as the
baselines get); region errors (base / core / top rms of ν and u, `validation.compare`).
Cost: wall time per solve (median of repeats) against grid size. Steady range: θ scanned from
10° to 40° in 0.25° steps (no sidewalls, e_n = 0.7), first and last θ with status "ok".
Writes ``benchmarks/results/baselines.json``. Usage: ``python benchmarks/bench_baselines.py``.
Units d = ρ_p = g = 1.
"""

from __future__ import annotations

import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from continuum import algebraic, mu_i, ngf
from validation import baseline_fit as rf
from continuum.model import EKTModel
from continuum.fileio import atomic_write_text
from validation.compare import region_errors

OUT = Path(__file__).resolve().parent / "results" / "baselines.json"
SOLVERS = {"mu_i": mu_i.solve, "ngf": ngf.solve}
#: the committed parameter sets the named sets ("fit", "jop2006") are looked up in
SETS = rf.load_sets()


def _timed(fn, repeats=5):
    times, r = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = fn()
        times.append(time.perf_counter() - t0)
    return r, statistics.median(times)


def accuracy() -> list[dict]:
    rows = []
    for scen, d in sorted(rf.discover().items()):
        prof = rf.read_dem_profile(d["path"])
        pt = rf.dem_points(prof, d["theta"])
        dem = {"z": prof["z"], "nu": prof["nu"], "vx": prof["u"]}
        model = EKTModel(en=d["en"], theta_deg=d["theta"])
        cases = [(route, ps) for route in SOLVERS for ps in ("fit", "jop2006")] + [("ngf", "fit_wall")]
        measured = model.with_(base="measured", u_b_measured=pt["u_b"], Q_b_measured=0.0)
        for route, ps in cases + [("algebraic", "ekt"), ("algebraic", "ekt_dem_u_b")]:
            if route == "algebraic":
                r, wall = _timed(lambda: algebraic.solve(model if ps == "ekt" else measured))
            else:
                r, wall = _timed(lambda: SOLVERS[route](model, params=ps, param_sets=SETS, base_slip=pt["u_b"]))
            row = {"scenario": scen, "level": d["level"], "route": route, "params": ps, "status": r.status,
                   "wall_s": wall}
            if r.ok:
                err = region_errors(dem, r.profile, z_b=model.z_b, fields=("nu", "u"))
                row.update({f"{reg}_{f}_rms": err[reg][f]["rms"] for reg in err for f in err[reg]})
                row["h"] = float(r.profile["z"][-1])
            rows.append(row)
    return rows


def cost() -> list[dict]:
    m = EKTModel(en=0.7, theta_deg=26.0)
    rows = []
    for n in (51, 101, 201, 401, 801, 1601):
        for route in SOLVERS:
            r, wall = _timed(lambda: SOLVERS[route](m, params="jop2006", param_sets=SETS, n=n))
            rows.append({"route": route, "n": n, "wall_s": wall, "u_top": float(r.profile["u"][-1]),
                         "status": r.status})
    ref = {route: [r for r in rows if r["route"] == route][-1]["u_top"] for route in SOLVERS}
    for r in rows:
        r["u_top_change_vs_finest"] = abs(r["u_top"] - ref[r["route"]])
    return rows


def theta_range() -> list[dict]:
    rows = []
    thetas = np.arange(10.0, 40.0 + 1e-9, 0.25)
    for route, ps in [(r, ps) for r in SOLVERS for ps in ("fit", "jop2006")] + [("ngf", "fit_wall")]:
        if True:
            if route == "ngf" and ps == "fit" and ngf.resolve_set("fit", sets=SETS)[1] == 0.0:
                note = "A = 0: identical to mu_i"
            else:
                note = ""
            ok = [float(t) for t in thetas
                  if SOLVERS[route](EKTModel(en=0.7, theta_deg=float(t)), params=ps, param_sets=SETS).ok]
            rows.append({"route": route, "params": ps, "theta_min_ok": min(ok) if ok else None,
                         "theta_max_ok": max(ok) if ok else None, "n_ok": len(ok), "note": note,
                         "law_range_deg": mu_i.steady_theta_range(mu_i.resolve_params(ps, SETS))})
    return rows


def main() -> int:
    out = {"machine": platform.platform(), "python": platform.python_version(),
           "accuracy": accuracy(), "cost": cost(), "theta_range": theta_range()}
    atomic_write_text(OUT, json.dumps(out, indent=2, default=float) + "\n")
    for r in out["accuracy"]:
        print(r["scenario"], r["route"], r["params"], r["status"], f"{r['wall_s'] * 1e3:.1f} ms",
              " ".join(f"{k}={r[k]:.3f}" for k in r if k.endswith("_rms")))
    for r in out["cost"]:
        print(r["route"], r["n"], f"{r['wall_s'] * 1e3:.2f} ms", f"du_top={r['u_top_change_vs_finest']:.2e}")
    for r in out["theta_range"]:
        print(r)
    print("->", OUT)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
