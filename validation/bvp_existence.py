"""Existence map of steady EKT solutions by the BVP route (measured, not the paper's claims).

For e_n ∈ {0.5, 0.6, 0.7} × θ ∈ {22°, …, 30°}, with and without sidewalls, the printed model and
each named variant is solved by `continuum.bvp.solve`; every row records the status, h, ν_b,
u_b, Q_b, and for non-ok cases the evidence (branch end in the top shear factor σ, reason).
θ_max is computed by continuation in θ (`continuum.continuation.theta_max`) for every
(variant, e_n, sidewalls) with at least one "ok" on the grid, started from its steepest "ok".

Writes ``validation/results/bvp_existence_map.csv`` and ``.json`` (atomically, after every case,
so an interrupted run leaves a usable partial map; rows of an earlier run for cases not run now
are kept, so the map can be built in several runs). Units d = ρ_p = g = 1.

Usage: ``python -m validation.bvp_existence [--quick] [--variants default,nu_f,...]``
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import time
from pathlib import Path

from continuum import bvp, continuation
from continuum.model import M_PERIODIC, M_SIDEWALLS, EKTModel
from continuum.result import atomic_write_text

OUT = Path(__file__).resolve().parent / "results"
EN = (0.5, 0.6, 0.7)
THETA_FULL = tuple(range(22, 31))
THETA_VARIANT = (22, 24, 26, 28, 30)

#: Named variants: (label, model changes, θ grid). Each is an effect a scenario can switch on.
VARIANTS = {
    "default": ({}, THETA_FULL),
    "top_shear_scale=5": ({"top_shear_scale": 5.0}, THETA_VARIANT),
    "L_floor=1": ({"L_floor": 1.0}, THETA_VARIANT),
    "nu_f=nu_c": ({"nu_f": 0.59}, THETA_VARIANT),
    "richman_P=rederived": ({"richman_P": "rederived"}, THETA_VARIANT),
    "top_scale=5": ({"top_scale": 5.0}, THETA_VARIANT),
    "classic_kt": ({"correlation": False}, THETA_VARIANT),
    # the paper's Fig. 8: DEM-measured base values, e_n = 0.7, θ = 26° only
    "base=measured(Fig8)": ({"base": "measured", "u_b_measured": 2.26, "Q_b_measured": -0.13}, (26,)),
}
#: Variants run at one e_n only (the paper's measured base values are for e_n = 0.7).
ONLY_EN = {"base=measured(Fig8)": (0.7,)}
COLUMNS = ("variant", "en", "theta", "sidewalls", "status", "shape", "h", "nu_b", "nu_max", "u_b", "Q_b", "u_top",
           "nodes", "residual", "branch_end", "reason", "theta_max", "theta_max_limit", "wall_s", "message")


def make_model(en: float, theta: float, sidewalls: bool, changes: dict) -> EKTModel:
    changes = dict(changes)
    sigma = changes.pop("top_shear_scale", None)
    m = EKTModel(en=en, theta_deg=float(theta), sidewalls=sidewalls,
                 holdup=M_SIDEWALLS if sidewalls else M_PERIODIC, **changes)
    return bvp.with_top_shear_scale(m, sigma) if sigma is not None else m


def row_of(variant: str, en: float, theta: float, sidewalls: bool, res) -> dict:
    s = res.summary()
    return {"variant": variant, "en": en, "theta": theta, "sidewalls": sidewalls, "status": res.status,
            "h": s.get("h"), "nu_b": s.get("nu_b"), "nu_max": s.get("nu_max"), "u_b": s.get("u_b"),
            "Q_b": s.get("Q_b"), "u_top": s.get("u_top"), "nodes": s.get("nodes"), "residual": s.get("residual"),
            "branch_end": s.get("branch_end"), "reason": s.get("reason"), "theta_max": None,
            "theta_max_limit": None, "wall_s": round(res.wall_time_s, 2), "message": res.message}


def _key(r: dict) -> tuple:
    return (r["variant"], float(r["en"]), float(r["theta"]), bool(r["sidewalls"]))


def merged(rows: list[dict]) -> list[dict]:
    """This run's rows plus the rows of an earlier run (same file) for cases not run now."""
    path = OUT / "bvp_existence_map.json"
    if not path.exists():
        return rows
    mine = {_key(r) for r in rows}
    old = [r for r in json.loads(path.read_text()).get("rows", []) if _key(r) not in mine]
    return old + rows


def shape(r: dict) -> str | None:
    """Kind of an "ok" profile: "dense_core" (ν_max ≥ 0.5, the paper's shape) or "dilute" (no dense core)."""
    if r["status"] != "ok":
        return None
    return "dense_core" if r["nu_max"] >= 0.5 else "dilute"


def write(rows: list[dict], extra: dict) -> None:
    rows = merged(rows)
    for r in rows:
        r["shape"] = shape(r)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS)
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k) for k in COLUMNS})
    atomic_write_text(OUT / "bvp_existence_map.csv", buf.getvalue())
    atomic_write_text(OUT / "bvp_existence_map.json", json.dumps({"rows": rows, **extra}, indent=1, default=str) + "\n")


def theta_max_stage(variants: list[str], time_limit: float, only_en=None, only_sw=None) -> None:
    """θ_max for every (variant, e_n, sidewalls) of the recorded map with an "ok" row, from its steepest "ok"."""
    path = OUT / "bvp_existence_map.json"
    data = json.loads(path.read_text())
    rows = data["rows"]
    groups = {(r["variant"], float(r["en"]), bool(r["sidewalls"])) for r in rows if r["variant"] in variants}
    for variant, en, sw in sorted(groups):
        if (only_en and en not in only_en) or (only_sw is not None and sw != only_sw):
            continue
        mine = [r for r in rows if (r["variant"], float(r["en"]), bool(r["sidewalls"])) == (variant, en, sw)]
        oks = [r for r in mine if r["status"] == "ok"]
        if not oks:
            tm = {"theta_max": None, "limit": "no_solution_on_grid"}
        else:
            start = max(float(r["theta"]) for r in oks)
            tm = continuation.theta_max(make_model(en, start, sw, VARIANTS[variant][0]), route="bvp",
                                        theta_start=start, solve_opts={"time_limit_s": time_limit},
                                        time_limit_s=600.0)
        for r in mine:
            r["theta_max"], r["theta_max_limit"] = tm["theta_max"], tm["limit"]
        data.setdefault("theta_max", {})[f"{variant}|en={en}|sidewalls={sw}"] = {
            k: tm.get(k) for k in ("theta_max", "limit", "bracket", "message", "at_theta_max")}
        print(f"  theta_max({variant}, en={en}, sw={sw}) = {tm['theta_max']} ({tm['limit']})", flush=True)
        extra = {k: v for k, v in data.items() if k != "rows"}
        write(rows, extra)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated subset of " + ",".join(VARIANTS))
    ap.add_argument("--quick", action="store_true", help="e_n = 0.5, 0.7 and theta = 24, 28 only")
    ap.add_argument("--time-limit", type=float, default=40.0, help="per-solve wall-clock limit (s)")
    ap.add_argument("--no-theta-max", action="store_true")
    ap.add_argument("--sidewalls", choices=("both", "no", "yes"), default="both")
    ap.add_argument("--thetas", default=None, help="comma-separated inclinations overriding the variant grids")
    ap.add_argument("--theta-max-only", action="store_true",
                    help="only compute theta_max for the recorded map's variants (those in --variants)")
    ap.add_argument("--en", default=None, help="with --theta-max-only: comma-separated e_n subset")
    args = ap.parse_args(argv)
    if args.theta_max_only:
        only_en = tuple(float(e) for e in args.en.split(",")) if args.en else None
        only_sw = {"both": None, "no": False, "yes": True}[args.sidewalls]
        theta_max_stage(args.variants.split(","), args.time_limit, only_en, only_sw)
        return 0
    t0 = time.perf_counter()
    rows: list[dict] = []
    extra = {"units": "d = rho_p = g = 1", "tol": 1e-6,
             "note": "status measured by continuum.bvp.solve; branch_end = smallest factor sigma on the "
                     "top shear stress s_t (eq. 37) with a converged steady solution"}
    for variant in args.variants.split(","):
        changes, thetas = VARIANTS[variant]
        ens = ONLY_EN.get(variant, (0.5, 0.7) if args.quick else EN)
        if args.quick:
            thetas = (24, 28)
        if args.thetas:
            thetas = tuple(float(t) for t in args.thetas.split(","))
        for sidewalls in {"both": (False, True), "no": (False,), "yes": (True,)}[args.sidewalls]:
            for en in ens:
                for th in thetas:
                    m = make_model(en, th, sidewalls, changes)
                    res = bvp.solve(m, tol=1e-6, time_limit_s=args.time_limit)
                    rows.append(row_of(variant, en, th, sidewalls, res))
                    print(f"{variant:22s} en={en} th={th} sw={sidewalls}: {res.status:16s} "
                          f"branch_end={res.extra.get('branch_end')} ({res.wall_time_s:.1f}s)", flush=True)
                    write(rows, extra)
                if args.no_theta_max:
                    continue
                oks = [r for r in rows if r["variant"] == variant and r["en"] == en
                       and r["sidewalls"] == sidewalls and r["status"] == "ok"]
                if not oks:
                    tm = {"theta_max": None, "limit": "no_solution_on_grid"}
                else:
                    start = max(r["theta"] for r in oks)
                    tm = continuation.theta_max(make_model(en, start, sidewalls, changes), route="bvp",
                                                theta_start=start, solve_opts={"time_limit_s": args.time_limit},
                                                time_limit_s=300.0)
                for r in rows:
                    if r["variant"] == variant and r["en"] == en and r["sidewalls"] == sidewalls:
                        r["theta_max"], r["theta_max_limit"] = tm["theta_max"], tm["limit"]
                print(f"  theta_max({variant}, en={en}, sw={sidewalls}) = {tm['theta_max']} ({tm['limit']})", flush=True)
                write(rows, extra)
    extra["wall_s_total"] = time.perf_counter() - t0
    write(rows, extra)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
