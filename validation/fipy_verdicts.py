"""Verdicts of the FiPy relaxation route at the paper's cases, per top closure →
validation/results/fipy_verdicts.csv.

Usage: ``python -m validation.fipy_verdicts [--cells 200] [--closures printed,full_pressure,...] [--cached-only]
[--out PATH]``.

Rows: closure (`continuum.boundary.TOP_CLOSURES` except ``measured``) × e_n ∈ {0.5, 0.6, 0.7} ×
θ ∈ {24°, 26°, 28°}, periodic hold-up M = 9.163, from the algebraic initial state. The solves are
those of `validation.bvp_vs_fipy` (same cache, same grid and tolerance), so this table and the
BVP-vs-FiPy table describe the same FiPy states. Columns: the case, the closure (``top``; the
former ``top_pressure`` alias where one exists), status and verdict, the evidence (final time,
steps, column acceleration d⟨u⟩/dt and its value at half the final time, mean u, max T, h, ν_t,
T_t, ν_t T_t, whether the closure is met) and the wall time. Units d = ρ_p = g = 1.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from harness import layout

import numpy as np

from continuum.model import EKTModel
from continuum.fileio import atomic_write_csv
from validation import bvp_vs_fipy as V

CASES = V.CASES
COLUMNS = ("en", "theta_deg", "top", "top_pressure", "status", "verdict", "t_final", "steps", "acceleration",
           "acceleration_half_time", "mean_u", "max_T", "h", "u_top", "nu_t", "T_t", "nu_t_T_t", "top_condition_met",
           "cells", "wall_s", "reason")
DEFAULT_OUT = layout.FIPY_VERDICTS
#: Closure → the relaxation route's former ``top_pressure`` alias (`continuum.relaxation.TOP_PRESSURE_ALIASES`;
#: not imported here: importing FiPy parses the command line).
_ALIAS = {"printed": "nuT", "full_pressure": "dilute"}


def verdict_row(en: float, theta: float, top: str, cells: int, cached_only: bool = False) -> dict:
    """One relaxation at (e_n, θ) under closure ``top`` and the evidence of its verdict
    (``cached_only``: a case not solved yet is a row with status "not_run")."""
    m = EKTModel(en=en, theta_deg=theta, top=top)
    if cached_only and not V._cached("fipy", "algebraic", m, cells, V.CACHE):
        return {"en": en, "theta_deg": theta, "top": top, "top_pressure": _ALIAS.get(top, ""), "status": "not_run",
                "cells": cells, "reason": "not solved yet (python -m validation.fipy_verdicts resumes)"}
    rec = V.fipy(m, cells)
    s = rec["summary"]
    prof = rec["profile"]
    series = s.get("series") or {}
    a_half = mean_u = max_T = None
    if series.get("t"):
        t = np.asarray(series["t"])
        a_half = float(np.interp(t[-1] / 2, t, series["acceleration"]))
        mean_u, max_T = series["mean_u"][-1], series["max_T"][-1]
    elif prof.get("z"):
        z, u = np.asarray(prof["z"]), np.asarray(prof["u"])
        nu = np.asarray(prof["nu"])
        # mass-weighted mean velocity and max T of the face profile
        w = 0.5 * (nu[1:] + nu[:-1]) * np.diff(z)
        mean_u = float(np.sum(w * 0.5 * (u[1:] + u[:-1])) / np.sum(w))
        max_T = float(np.max(prof["T"]))
    nu_t = prof["nu"][-1] if prof.get("nu") else None
    T_t = prof["T"][-1] if prof.get("T") else None
    return {
        "en": en, "theta_deg": theta, "top": top, "top_pressure": _ALIAS.get(top, ""), "status": s.get("status"),
        "verdict": s.get("verdict"), "t_final": s.get("t_final"), "steps": s.get("steps"),
        "acceleration": s.get("acceleration"), "acceleration_half_time": a_half, "mean_u": mean_u, "max_T": max_T,
        "h": s.get("h"), "u_top": s.get("u_top"), "nu_t": nu_t, "T_t": T_t,
        "nu_t_T_t": None if nu_t is None else nu_t * T_t, "top_condition_met": s.get("top_condition_met"),
        "cells": cells, "wall_s": s.get("wall_s"), "reason": str(s.get("reason", s.get("message", "")))[:300],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=V.TABLE_CELLS)
    ap.add_argument("--closures", default=",".join(V.CLOSURES))
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--cached-only", action="store_true", help="write from the solved (cached) cases only")
    args = ap.parse_args(argv)
    rows = []
    for top in args.closures.split(","):
        for en, th in CASES:
            row = verdict_row(en, th, top, args.cells, args.cached_only)
            rows.append(row)
            print(f"e_n={en} theta={th} top={top}: {row['status']} ({row.get('verdict')}) h={row.get('h')} "
                  f"wall={row.get('wall_s')}", flush=True)
    atomic_write_csv(args.out, rows, COLUMNS, float_digits=6)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
