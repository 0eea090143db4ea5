"""BVP ⇄ FiPy cross-validation of the continuum routes, FiPy's grid-refinement study and FiPy's
existence maps per top closure (units d = ρ_p = g = 1).

Usage::

    python -m validation.bvp_vs_fipy refine     # FiPy grid error → validation/results/fipy_refinement.csv
    python -m validation.bvp_vs_fipy table      # → validation/results/bvp_vs_fipy.csv/.json
    python -m validation.bvp_vs_fipy existence  # → validation/results/existence_fipy_<closure>.csv

Every solve is cached as one JSON file under ``runs/bvp_vs_fipy/`` (written atomically, keyed by
route, start, case, closure and grid), so a killed run resumes where it stopped and one failing
case never sinks the others (its row records the error).

- ``refine``: FiPy's own steady state (``full_pressure`` closure, algebraic start) at the nine
  paper cases on 50/100/200/400 cells. The differences between successive grids give the
  observed order p = log2(d_{50,100}/d_{100,200}) (three-grid study) and Roache's grid
  convergence index of the 200-cell solution, GCI₂₀₀ = F_s r^p d_{200,400}/(r^p − 1) with r = 2
  and F_s = 1.25 (the safety factor for a three-grid study with observed order): a band that
  contains the 200-cell grid error. The BVP-vs-FiPy tolerance of each field ν, T, u is its
  largest GCI₂₀₀ over the cases (plus the BVP's collocation tolerance), derived, not picked; a
  pair agrees when every field is within its tolerance.
- ``table``: for every case × closure where either route is ok, the other route is run from that
  state and from its own default start; each row compares a FiPy and a BVP state: both
  verdicts, h, ν_b, u_b, u_top, T_b, and the max relative difference of ν, T, u on a common grid
  of the normalised height ξ = (z − z_b)/(h − z_b) (relative to each field's maximum), against
  the derived tolerance.
- ``existence``: FiPy's verdict over θ = 18°…34° (1°) for e_n 0.5, 0.6, 0.7 per closure, from the
  algebraic start.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import traceback
from pathlib import Path
from typing import Any, Callable

from harness import layout

import numpy as np

from continuum import routes
from continuum.boundary import TOP_CLOSURES
from continuum.model import EKTModel
from continuum.fileio import atomic_write_csv, atomic_write_text
from continuum.result import SolveResult

RESULTS = layout.EXISTENCE_DIR
CACHE = Path(__file__).resolve().parents[1] / "runs" / "bvp_vs_fipy"
#: The paper's nine no-sidewall cases (e_n, θ in degrees).
CASES = [(en, th) for en in (0.5, 0.6, 0.7) for th in (24.0, 26.0, 28.0)]
#: Closures with a model of their own (``measured`` needs a DEM profile's top values).
CLOSURES = tuple(k for k in TOP_CLOSURES if k != "measured")
GRIDS = (50, 100, 200, 400)
#: FiPy grid of the comparison table; its error is the GCI of this grid from the refinement study.
TABLE_CELLS = 200
#: FiPy steady tolerance (relative rate per unit time) of every run here: the steady-state
#: error it leaves is far below the grid error of the finest grid (checked in the refinement).
FIPY_TOL = 1e-8
#: BVP collocation tolerance (relative), added to the FiPy grid error in the tolerance.
BVP_TOL = 1e-6
#: Roache's safety factor for a three-grid study with observed order.
GCI_FS = 1.25
FIELDS = ("nu", "T", "u")
EXIST_THETAS = tuple(float(t) for t in range(18, 35))
EXIST_CELLS = 50


# ---------------------------------------------------------------- comparison on a common grid
def profile_difference(a: dict, b: dict, n: int = 401) -> dict[str, float]:
    """Max |q_a − q_b| / max|q_b| for q in ν, T, u on n points of ξ = (z − z_b)/(h − z_b) ∈ [0, 1].

    >>> z = np.linspace(1.5, 11.5, 11)
    >>> a = {"z": z, "nu": 0.5 + 0 * z, "T": z / 10, "u": z}
    >>> b = dict(a, u=1.01 * z)
    >>> {k: round(v, 6) for k, v in profile_difference(a, b).items()}
    {'nu': 0.0, 'T': 0.0, 'u': 0.009901}
    """
    xi = np.linspace(0.0, 1.0, n)
    out = {}
    za, zb = np.asarray(a["z"], float), np.asarray(b["z"], float)
    xa = (za - za[0]) / (za[-1] - za[0])
    xb = (zb - zb[0]) / (zb[-1] - zb[0])
    for k in FIELDS:
        qa = np.interp(xi, xa, np.asarray(a[k], float))
        qb = np.interp(xi, xb, np.asarray(b[k], float))
        out[k] = float(np.max(np.abs(qa - qb)) / max(float(np.max(np.abs(qb))), 1e-300))
    return out


def gci(d_coarse: float, d_fine: float, r: float = 2.0, fs: float = GCI_FS) -> dict[str, float | None]:
    """Observed order p = ln(d_coarse/d_fine)/ln r and GCI = F_s r^p d_fine/(r^p − 1) of the medium grid.

    ``d_coarse``, ``d_fine``: differences between grids (h, h/r) and (h/r, h/r²); the GCI bounds the
    error of the h/r solution. p is clipped to [1, 3] (the scheme is second order; a ratio outside
    that range is not in the asymptotic range and the clipped order is the conservative choice).

    >>> g = gci(4e-3, 1e-3)
    >>> round(g["order"], 6), round(g["gci"], 6)
    (2.0, 0.001667)
    """
    if not (d_coarse > 0 and d_fine > 0):
        return {"order": None, "order_used": 2.0, "gci": fs * r**2 * d_fine / (r**2 - 1)}
    p = math.log(d_coarse / d_fine) / math.log(r)
    pu = min(max(p, 1.0), 3.0)
    return {"order": p, "order_used": pu, "gci": fs * r**pu * d_fine / (r**pu - 1)}


# ---------------------------------------------------------------- cached solves
def _key(route: str, start: str, en: float, theta: float, closure: str, cells: int | None) -> str:
    return f"{route}_{start}_en{en}_th{theta:g}_{closure}" + (f"_n{cells}" if cells else "")


def _load(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def cached_solve(route: str, start: str, model: EKTModel, cells: int | None, run: Callable[[], SolveResult],
                 cache: Path = CACHE) -> dict:
    """The summary and profile of one solve, from ``cache`` or by calling ``run`` (then cached).

    A solve that raises is recorded as status "error" with its message (and cached, so it is not
    retried on resume; delete the file to retry).
    """
    key = _key(route, start, model.en, model.theta_deg, model.top, cells)
    path = cache / f"{key}.json"
    rec = _load(path)
    if rec is not None:
        return rec
    try:
        r = run()
        s = r.summary()
        rec = {"key": key, "summary": s,
               "profile": {k: np.asarray(v, float).tolist() for k, v in (r.profile or {}).items()}}
    except Exception as exc:  # one failing case never sinks the others
        rec = {"key": key, "summary": {"status": "error", "message": f"{type(exc).__name__}: {exc}",
                                       "traceback": traceback.format_exc()[-2000:]}, "profile": {}}
    atomic_write_text(path, json.dumps(rec, default=float) + "\n")
    return rec


def fipy(model: EKTModel, cells: int, start: str = "algebraic", state: dict | None = None, cache: Path = CACHE) -> dict:
    """FiPy steady state of ``model`` (cached); ``state``: a profile dict to start from."""
    def run():
        opts = {"cells": cells, "tol": FIPY_TOL}
        if state is not None:
            opts["start"] = state
        return routes.solve("fipy", model, **opts)
    return cached_solve("fipy", start, model, cells, run, cache)


def bvp(model: EKTModel, start: str = "default", state: dict | None = None, cache: Path = CACHE) -> dict:
    """BVP steady state of ``model`` (cached); ``state``: a profile dict to start from."""
    def run():
        opts: dict[str, Any] = {"tol": BVP_TOL}
        if state is not None:
            opts["start"] = state
        return routes.solve("bvp", model, **opts)
    return cached_solve("bvp", start, model, None, run, cache)


def _ok(rec: dict) -> bool:
    return rec["summary"].get("status") == "ok" and len(rec["profile"].get("z", ())) >= 2


def _prof(rec: dict) -> dict:
    return {k: np.asarray(v, float) for k, v in rec["profile"].items()}


# ---------------------------------------------------------------- refinement
def refinement(grids=GRIDS, cases=CASES, closure: str = "full_pressure", cache: Path = CACHE) -> dict:
    """FiPy's grid convergence at ``cases`` (see the module docstring) and the derived tolerance."""
    rows, per_case = [], []
    for en, th in cases:
        m = EKTModel(en=en, theta_deg=th, top=closure)
        recs = {n: fipy(m, n, cache=cache) for n in grids}
        for n, r in recs.items():
            s = r["summary"]
            rows.append({"en": en, "theta_deg": th, "closure": closure, "cells": n, "status": s.get("status"),
                         "verdict": s.get("verdict"), "h": s.get("h"), "nu_b": s.get("nu_b"), "u_b": s.get("u_b"),
                         "u_top": s.get("u_top"), "T_b": s.get("T_b"), "steps": s.get("steps"),
                         "sweeps": s.get("sweeps"), "wall_s": s.get("wall_s")})
            print(f"refine e_n={en} theta={th} cells={n}: {s.get('status')} h={s.get('h')} wall={s.get('wall_s')}",
                  flush=True)
        if not all(_ok(recs[n]) for n in grids):
            per_case.append({"en": en, "theta_deg": th, "all_ok": False})
            continue
        diffs = [profile_difference(_prof(recs[grids[i]]), _prof(recs[grids[i + 1]])) for i in range(len(grids) - 1)]
        entry: dict[str, Any] = {"en": en, "theta_deg": th, "all_ok": True,
                                 "diff_successive": {f"{grids[i]}-{grids[i + 1]}": diffs[i] for i in range(len(diffs))}}
        i200 = list(grids).index(TABLE_CELLS)
        for k in FIELDS:
            g = gci(diffs[i200 - 1][k], diffs[i200][k])
            entry[f"order_{k}"], entry[f"gci200_{k}"] = g["order"], g["gci"]
        for q in ("h", "u_top", "nu_b", "T_b"):
            v = [recs[n]["summary"][q] for n in grids]
            d1, d2 = abs(v[i200] - v[i200 - 1]), abs(v[i200 + 1] - v[i200])
            g = gci(d1 / abs(v[-1]), d2 / abs(v[-1]))
            entry[f"order_{q}"], entry[f"gci200_{q}"] = g["order"], g["gci"]
        per_case.append(entry)
    ok_cases = [c for c in per_case if c["all_ok"]]
    tols = None
    if ok_cases:
        tols = {k: max(c[f"gci200_{k}"] for c in ok_cases) + BVP_TOL for k in FIELDS}
    return {"closure": closure, "grids": list(grids), "fipy_tol": FIPY_TOL, "gci_fs": GCI_FS, "rows": rows,
            "cases": per_case, "tolerances": tols, "tolerance": None if tols is None else max(tols.values()),
            "tolerance_rule": f"per field (nu, T, u): max over the cases of the GCI of the {TABLE_CELLS}-cell FiPy "
                              f"solution (Roache, F_s = {GCI_FS}, observed order clipped to [1, 3]) + BVP tol "
                              f"{BVP_TOL:g}; 'tolerance' is the largest of the three"}


# ---------------------------------------------------------------- BVP vs FiPy table
TABLE_COLUMNS = ("en", "theta_deg", "closure", "pair", "fipy_start", "fipy_status", "fipy_verdict", "bvp_start",
                 "bvp_status", "h_fipy", "h_bvp", "nu_b_fipy", "nu_b_bvp", "u_b_fipy", "u_b_bvp", "u_top_fipy",
                 "u_top_bvp", "T_b_fipy", "T_b_bvp", "d_nu", "d_T", "d_u", "d_max", "tol_nu", "tol_T", "tol_u",
                 "tolerance", "agree",
                 "wall_s_fipy", "wall_s_bvp", "note")


def _row(en, th, closure, pair, f: dict, fstart: str, b: dict, bstart: str, tol: dict | None) -> dict:
    fs, bs = f["summary"], b["summary"]
    row = {"en": en, "theta_deg": th, "closure": closure, "pair": pair, "fipy_start": fstart,
           "fipy_status": fs.get("status"), "fipy_verdict": fs.get("verdict"), "bvp_start": bstart,
           "bvp_status": bs.get("status"), "wall_s_fipy": fs.get("wall_s"), "wall_s_bvp": bs.get("wall_s"), "note": ""}
    for q in ("h", "nu_b", "u_b", "u_top", "T_b"):
        row[f"{q}_fipy"], row[f"{q}_bvp"] = fs.get(q), bs.get(q)
    if _ok(f) and _ok(b):
        d = profile_difference(_prof(f), _prof(b))
        row.update({f"d_{k}": d[k] for k in FIELDS})
        row["d_max"] = max(d.values())
        row["tolerance"] = None if tol is None else max(tol.values())
        row.update({f"tol_{k}": (None if tol is None else tol[k]) for k in FIELDS})
        row["agree"] = None if tol is None else all(d[k] <= tol[k] for k in FIELDS)
    else:
        row["agree"] = None
        bad = [(r, s) for r, s in (("fipy", fs), ("bvp", bs)) if s.get("status") != "ok"]
        row["note"] = "; ".join(f"{r}: {str(s.get('message', ''))[:160]}" for r, s in bad)
    return row


def _cached(route: str, start: str, m: EKTModel, cells: int | None, cache: Path) -> bool:
    return (cache / f"{_key(route, start, m.en, m.theta_deg, m.top, cells)}.json").exists()


def table(tol: dict | None, cases=CASES, closures=CLOSURES, cache: Path = CACHE, cached_only: bool = False) -> list[dict]:
    """Rows of the BVP-vs-FiPy table (see the module docstring); with ``cached_only`` a case whose
    default solves are not both cached yet is one row with pair "not_run"."""
    rows = []
    for closure in closures:
        for en, th in cases:
            try:
                m = EKTModel(en=en, theta_deg=th, top=closure)
                if cached_only and not (_cached("fipy", "algebraic", m, TABLE_CELLS, cache)
                                        and _cached("bvp", "default", m, None, cache)):
                    rows.append({"en": en, "theta_deg": th, "closure": closure, "pair": "not_run",
                                 "note": "not solved yet (python -m validation.bvp_vs_fipy table resumes)"})
                    continue
                f0 = fipy(m, TABLE_CELLS, cache=cache)
                b0 = bvp(m, cache=cache)
                rows.append(_row(en, th, closure, "defaults", f0, "algebraic", b0, "default", tol))
                if _ok(f0) and not (cached_only and not _cached("bvp", "fipy", m, None, cache)):
                    b1 = bvp(m, "fipy", state=f0["profile"], cache=cache)
                    rows.append(_row(en, th, closure, "bvp_from_fipy", f0, "algebraic", b1, "fipy_state", tol))
                if _ok(b0) and not (cached_only and not _cached("fipy", "bvp", m, TABLE_CELLS, cache)):
                    f1 = fipy(m, TABLE_CELLS, "bvp", state=b0["profile"], cache=cache)
                    rows.append(_row(en, th, closure, "fipy_from_bvp", f1, "bvp_state", b0, "default", tol))
            except Exception as exc:  # one failing case never sinks the others
                rows.append({"en": en, "theta_deg": th, "closure": closure, "pair": "error",
                             "note": f"{type(exc).__name__}: {exc}"})
            for r in rows[-3:]:
                if r.get("en") == en and r.get("theta_deg") == th and r.get("closure") == closure:
                    print(f"table {closure} e_n={en} theta={th} {r['pair']}: fipy {r.get('fipy_status')} "
                          f"bvp {r.get('bvp_status')} d_max={r.get('d_max')} agree={r.get('agree')}", flush=True)
    return rows


# ---------------------------------------------------------------- existence
EXIST_COLUMNS = ("en", "theta_deg", "closure", "status", "verdict", "h", "nu_b", "u_b", "u_top", "T_b", "nu_t_T_t",
                 "top_condition_met", "t_final", "steps", "cells", "wall_s", "reason")


def existence(closure: str, ens=(0.5, 0.6, 0.7), thetas=EXIST_THETAS, cells: int = EXIST_CELLS,
              cache: Path = CACHE, cached_only: bool = False) -> list[dict]:
    """FiPy's verdicts over θ for each e_n under ``closure`` (algebraic start); with
    ``cached_only`` a point not yet solved is a row with status "not_run"."""
    rows = []
    for en in ens:
        for th in thetas:
            m = EKTModel(en=en, theta_deg=th, top=closure)
            if cached_only and _load(cache / f"{_key('fipy', 'algebraic', en, th, closure, cells)}.json") is None:
                rows.append({"en": en, "theta_deg": th, "closure": closure, "status": "not_run", "cells": cells,
                             "reason": "not solved yet (python -m validation.bvp_vs_fipy existence resumes)"})
                continue
            s = fipy(m, cells, cache=cache)["summary"]
            rows.append({"en": en, "theta_deg": th, "closure": closure, "status": s.get("status"),
                         "verdict": s.get("verdict"), "h": s.get("h"), "nu_b": s.get("nu_b"), "u_b": s.get("u_b"),
                         "u_top": s.get("u_top"), "T_b": s.get("T_b"), "nu_t_T_t": s.get("nu_t_T_t"),
                         "top_condition_met": s.get("top_condition_met"), "t_final": s.get("t_final"),
                         "steps": s.get("steps"), "cells": cells, "wall_s": s.get("wall_s"),
                         "reason": str(s.get("reason", s.get("message", "")))[:300]})
            print(f"existence {closure} e_n={en} theta={th}: {s.get('status')} ({s.get('verdict')}) "
                  f"wall={s.get('wall_s')}", flush=True)
    return rows


# ---------------------------------------------------------------- output
def write_csv(path: Path, rows: list[dict], columns) -> None:
    """Rows as CSV (floats to 6 significant digits), written atomically."""
    atomic_write_csv(path, rows, columns, float_digits=6)


def _code_version() -> str:
    src = Path(routes.__file__).parent / "relaxation"
    h = hashlib.sha256()
    for p in sorted(src.glob("*.py")):
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stage", choices=("refine", "table", "existence", "all"))
    ap.add_argument("--closures", default=",".join(CLOSURES), help="comma-separated closures (table, existence)")
    ap.add_argument("--step", type=float, default=1.0, help="existence: θ step, degrees (1 or 2)")
    ap.add_argument("--cache", type=Path, default=CACHE)
    ap.add_argument("--cached-only", action="store_true", help="table, existence: write from the solved (cached) points only")
    args = ap.parse_args(argv)
    closures = [c for c in args.closures.split(",") if c]
    for c in closures:
        if c not in CLOSURES:
            print(f"--closures: {c!r} is not one of {list(CLOSURES)}", file=sys.stderr)
            return 2
    if args.step not in (1.0, 2.0):
        print(f"--step must be 1 or 2 degrees; got {args.step}", file=sys.stderr)
        return 2
    ref_path = RESULTS / "fipy_refinement.json"
    if args.stage in ("refine", "all"):
        ref = refinement(cache=args.cache)
        ref["code_version"] = _code_version()
        atomic_write_text(ref_path, json.dumps(ref, indent=1, default=float) + "\n")
        write_csv(RESULTS / "fipy_refinement.csv", ref["rows"], list(ref["rows"][0]))
        print(f"derived tolerances {ref['tolerances']}", flush=True)
    if args.stage in ("table", "all"):
        ref = _load(ref_path)
        tol = None if ref is None else ref.get("tolerances")
        rows = table(tol, closures=closures, cache=args.cache, cached_only=args.cached_only)
        write_csv(RESULTS / "bvp_vs_fipy.csv", rows, TABLE_COLUMNS)
        both = [r for r in rows if r.get("fipy_status") == "ok" and r.get("bvp_status") == "ok"]
        out = {"units": "d = rho_p = g = 1", "tolerances": tol,
               "tolerance": None if tol is None else max(tol.values()), "tolerance_source": str(ref_path.name),
               "fipy_cells": TABLE_CELLS, "fipy_tol": FIPY_TOL, "bvp_tol": BVP_TOL,
               "comparison": "max |q_fipy - q_bvp| / max|q_bvp| on 401 points of xi = (z - z_b)/(h - z_b)",
               "closures": closures, "not_run": {"measured": "needs a DEM profile's top values (model.top_measured)"},
               "counts": {"rows": len(rows), "both_ok": len(both), "agree": sum(1 for r in both if r.get("agree")),
                          "not_run": sum(1 for r in rows if r.get("pair") == "not_run")},
               "rows": rows, "code_version": _code_version()}
        atomic_write_text(RESULTS / "bvp_vs_fipy.json", json.dumps(out, indent=1, default=float) + "\n")
        print(f"table: {out['counts']}", flush=True)
    if args.stage in ("existence", "all"):
        thetas = tuple(float(t) for t in np.arange(18.0, 34.0 + 1e-9, args.step))
        for c in closures:
            rows = existence(c, thetas=thetas, cache=args.cache, cached_only=args.cached_only)
            write_csv(RESULTS / f"existence_fipy_{c}.csv", rows, EXIST_COLUMNS)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
