"""Accuracy vs cost of the BVP route: one scenario at tolerances 1e-2 … 1e-8 (a benchmark, not a test).

Scenario: e_n = 0.5, θ = 24°, no sidewalls, printed model except the top shear stress s_t × 10
(the relaxed variant on which a steady solution exists; with the printed top there is none).
Each tolerance is solved twice: cold (relaxed start + continuation, what a user gets) and warm
(from the converged tol = 1e-6 solution). Prints wall time, nodes and the change in h, u_top,
ν_b against the tightest converged solve; writes ``benchmarks/results/bvp.json``.

Usage: ``python benchmarks/bench_bvp.py``. Units d = ρ_p = g = 1.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

from continuum import bvp
from continuum.model import EKTModel
from continuum.result import atomic_write_text

TOLS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
OUT = Path(__file__).resolve().parent / "results" / "bvp.json"


def main() -> int:
    m = bvp.with_top_shear_scale(EKTModel(en=0.5, theta_deg=24.0), 10.0)
    ref_guess = bvp.solve(m, tol=1e-6)
    rows = []
    for tol in TOLS:
        for mode in ("cold", "warm"):
            t0 = time.perf_counter()
            r = bvp.solve(m, tol=tol, max_nodes=20000, time_limit_s=120,
                          guess=ref_guess if mode == "warm" else None)
            wall = time.perf_counter() - t0
            s = r.summary()
            rows.append({"tol": tol, "mode": mode, "status": r.status, "wall_s": wall, "nodes": s.get("nodes"),
                         "residual": s.get("residual"), "h": s.get("h"), "u_top": s.get("u_top"), "nu_b": s.get("nu_b")})
    ok = [r for r in rows if r["status"] == "ok"]
    ref = min(ok, key=lambda r: r["tol"])
    print(f"reference: tol = {ref['tol']:g} ({ref['mode']}), h = {ref['h']:.10f}")
    print(f"{'tol':>7s} {'mode':>5s} {'status':>16s} {'wall_s':>7s} {'nodes':>6s} {'dh':>10s} {'du_top':>10s} {'dnu_b':>10s}")
    for r in rows:
        if r["status"] == "ok":
            for k in ("h", "u_top", "nu_b"):
                r["d" + k] = abs(r[k] - ref[k])
            print(f"{r['tol']:7.0e} {r['mode']:>5s} {r['status']:>16s} {r['wall_s']:7.2f} {r['nodes']:6d} "
                  f"{r['dh']:10.2e} {r['du_top']:10.2e} {r['dnu_b']:10.2e}")
        else:
            print(f"{r['tol']:7.0e} {r['mode']:>5s} {r['status']:>16s} {r['wall_s']:7.2f}")
    out = {"scenario": {"en": 0.5, "theta_deg": 24.0, "top_shear_scale": 10.0}, "reference_tol": ref["tol"],
           "reference_mode": ref["mode"], "rows": rows, "python": platform.python_version(),
           "machine": platform.machine()}
    atomic_write_text(OUT, json.dumps(out, indent=1) + "\n")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
