"""Verdicts of the FiPy relaxation route at the paper's cases → validation/results/fipy_verdicts.csv.

Usage: ``python -m validation.fipy_verdicts [--cells 50] [--time-limit 60] [--out PATH]``.

Rows: e_n ∈ {0.5, 0.6, 0.7} × θ ∈ {24°, 26°, 28°}, periodic hold-up M = 9.163, the printed model
(top condition ν_t T_t = 0.039, ``top_pressure="nuT"``) and the dilute-pressure variant of the top
(``top_pressure="dilute"``, p_t = 0.039), each from the algebraic initial state. Columns: the
case, status and verdict, the evidence (final time, steps, column acceleration d⟨u⟩/dt and its
value at half the final time, mean u, max T, h, ν_t, T_t, ν_t T_t, whether eq. 36 is met) and the
wall time. Units d = ρ_p = g = 1.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path

import numpy as np

from continuum import relaxation
from continuum.model import EKTModel
from continuum.result import atomic_write_text

CASES = [(en, th) for en in (0.5, 0.6, 0.7) for th in (24.0, 26.0, 28.0)]
COLUMNS = ("en", "theta_deg", "top_pressure", "status", "verdict", "t_final", "steps", "acceleration",
           "acceleration_half_time", "mean_u", "max_T", "h", "nu_t", "T_t", "nu_t_T_t", "top_condition_met",
           "cells", "wall_s", "reason")
DEFAULT_OUT = Path(__file__).parent / "results" / "fipy_verdicts.csv"


def verdict_row(en: float, theta: float, top_pressure: str, cells: int, time_limit_s: float) -> dict:
    """One relaxation at (e_n, θ) and the evidence of its verdict."""
    model = EKTModel(en=en, theta_deg=theta)
    run = relaxation.relax(model, cells=cells, time_limit_s=time_limit_s, top_pressure=top_pressure)
    s = run.series
    t = np.asarray(s["t"])
    a_half = float(np.interp(run.t / 2, t, s["acceleration"]))
    status, verdict, _ = relaxation.classify(run)
    return {
        "en": en, "theta_deg": theta, "top_pressure": top_pressure, "status": status, "verdict": verdict,
        "t_final": run.t, "steps": run.steps, "acceleration": run.acceleration, "acceleration_half_time": a_half,
        "mean_u": s["mean_u"][-1], "max_T": s["max_T"][-1], "h": s["h"][-1], "nu_t": s["nu_t"][-1],
        "T_t": s["T_t"][-1], "nu_t_T_t": s["nu_t"][-1] * s["T_t"][-1], "top_condition_met": bool(run.d.top_met),
        "cells": cells, "wall_s": run.wall_s, "reason": run.reason,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=50)
    ap.add_argument("--time-limit", type=float, default=60.0, help="wall-clock limit per case, s")
    ap.add_argument("--top", choices=("nuT", "dilute", "both"), default="both")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    modes = ("nuT", "dilute") if args.top == "both" else (args.top,)
    rows = []
    for mode in modes:
        for en, th in CASES:
            row = verdict_row(en, th, mode, args.cells, args.time_limit)
            rows.append(row)
            print(f"e_n={en} theta={th} top={mode}: {row['status']} ({row['verdict']}) a={row['acceleration']:.3g} "
                  f"t={row['t_final']:.4g} nu_t T_t={row['nu_t_T_t']:.3g} wall={row['wall_s']:.1f}s", flush=True)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    atomic_write_text(args.out, buf.getvalue())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
