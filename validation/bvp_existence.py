"""Existence maps of steady EKT solutions by the BVP route (measured, not the paper's claims).

Two maps, both resumable (rows written atomically after every case; a rerun skips cases already
recorded unless ``--force``). Units d = ρ_p = g = 1.

1. Per top closure (default): for every closure of `continuum.boundary.TOP_CLOSURES`
   except ``measured`` (which needs DEM values), e_n ∈ {0.5, 0.6, 0.7} × θ = 18°, 19°, …, 34°,
   no sidewalls, solved by `continuum.bvp.solve` with every documented start — the nearest ok
   neighbour on the (e_n, θ) grid first — so a "no_steady_state" names every start it tried
   (``starts_tried``). A second pass retries each non-ok case from a nearer ok neighbour found
   later. θ_max per (closure, e_n) by continuation in θ from the steepest ok case
   (`continuum.continuation.theta_max`). Writes ``validation/results/existence_bvp_<closure>.csv``
   and ``.json``.
2. Per model variant (``--variants``): the printed model and each named variant at e_n × θ = 22°–30°,
   with and without sidewalls: ``validation/results/bvp_existence_map.csv`` and ``.json``.

Usage: ``python -m validation.bvp_existence [--closures printed,full_pressure] [--en 0.5] [--force]``
       ``python -m validation.bvp_existence --variants default,nu_f=nu_c [--quick]``
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from harness import layout

from continuum import boundary, bvp, continuation
from continuum.model import M_PERIODIC, M_SIDEWALLS, EKTModel
from continuum.fileio import atomic_write_csv, atomic_write_text

OUT = layout.EXISTENCE_DIR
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
    return EKTModel(en=en, theta_deg=float(theta), sidewalls=sidewalls,
                    holdup=M_SIDEWALLS if sidewalls else M_PERIODIC, **changes)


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
    atomic_write_csv(OUT / "bvp_existence_map.csv", rows, COLUMNS, lineterminator="\r\n")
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


# ---------------------------------------------------------------- per-closure maps
THETA_CLOSURE = tuple(range(18, 35))
#: Closures mapped: all but "measured" (it needs a DEM run's top values).
MAP_CLOSURES = tuple(k for k in boundary.TOP_CLOSURES if k != "measured")
CLOSURE_COLUMNS = ("top", "en", "theta", "status", "shape", "h", "nu_b", "nu_max", "nu_t", "T_b", "u_b", "u_top",
                   "Q_b", "nodes", "residual", "branch_end", "reason", "start_ok", "starts", "rhs_evals",
                   "theta_max", "theta_max_limit", "wall_s", "message")
#: Work budget per solve (right-hand-side evaluations); the hang guard is wide (wall-clock).
MAP_BUDGET = 60_000


def closure_path(top: str, ext: str) -> Path:
    return OUT / f"existence_bvp_{top}.{ext}"


def load_closure_rows(top: str) -> dict[tuple[float, float], dict]:
    p = closure_path(top, "json")
    if not p.exists():
        return {}
    return {(float(r["en"]), float(r["theta"])): r for r in json.loads(p.read_text()).get("rows", [])}


def write_closure(top: str, rows: dict[tuple[float, float], dict], extra: dict) -> None:
    ordered = [rows[k] for k in sorted(rows)]
    for r in ordered:
        r["shape"] = shape(r)
    atomic_write_csv(closure_path(top, "csv"), ordered, CLOSURE_COLUMNS, lineterminator="\r\n")
    atomic_write_text(closure_path(top, "json"), json.dumps({"rows": ordered, **extra}, indent=1, default=str) + "\n")


def closure_row(top: str, en: float, theta: float, res, guess_from: tuple | None) -> dict:
    s = res.summary()
    tried = s.get("starts_tried") or []
    ok = [t["start"] for t in tried if t["outcome"] == "ok"]
    return {"top": top, "en": float(en), "theta": float(theta), "status": res.status, "h": s.get("h"), "nu_b": s.get("nu_b"),
            "nu_max": s.get("nu_max"), "nu_t": s.get("nu_t"), "T_b": s.get("T_b"), "u_b": s.get("u_b"),
            "u_top": s.get("u_top"), "Q_b": s.get("Q_b"), "nodes": s.get("nodes"), "residual": s.get("residual"),
            "branch_end": s.get("branch_end"), "reason": s.get("reason"), "start_ok": ok[0] if ok else None,
            "starts": ";".join(f"{t['start']}:{t['outcome']}" for t in tried), "starts_tried": tried,
            "neighbour": list(guess_from) if guess_from else None, "rhs_evals": s.get("rhs_evals"),
            "theta_max": None, "theta_max_limit": None, "wall_s": round(res.wall_time_s, 2), "message": res.message}


def _nearest_ok(rows: dict, en: float, theta: float, profiles: dict):
    """The ok case nearest to (e_n, θ) with a stored profile (θ in degrees, e_n in steps of 0.1 ≈ 1°)."""
    best = None
    for (e, t), r in rows.items():
        if r["status"] != "ok" or (e, t) not in profiles or (e, t) == (en, theta):
            continue
        d = abs(t - theta) + 10.0 * abs(e - en)
        if best is None or d < best[0]:
            best = (d, (e, t))
    return best[1] if best else None


def closure_map(top: str, ens, thetas, force: bool, budget: int, theta_max_stage: bool) -> None:
    """Build (or resume) the map of one closure; see the module docstring."""
    rows = {} if force else load_closure_rows(top)
    profiles: dict[tuple[float, float], object] = {}
    extra = {"units": "d = rho_p = g = 1", "tol": 1e-6, "top": top, "sidewalls": False, "max_rhs_evals": budget,
             "closure": boundary.TOP_CLOSURES[top].description,
             "hypothesis": boundary.TOP_CLOSURES[top].hypothesis,
             "note": "status by continuum.bvp.solve trying every documented start (starts_tried); branch_end = "
                     "smallest factor on the top shear stress s_t with a converged steady solution"}
    t0 = time.perf_counter()

    def run(en, th, guess_key, starts=None):
        m = make_model(en, th, False, {"top": top})
        guess = profiles.get(guess_key) if guess_key else None
        opts = {"tol": 1e-6, "max_rhs_evals": budget}
        if starts is not None:
            opts.update(starts=starts, continuation=False)
        return bvp.solve(m, guess=guess, **opts)

    # pass 1: every case, with the nearest ok neighbour (solved in this run) as guess
    for en in ens:
        for th in thetas:
            key = (float(en), float(th))
            if key in rows and rows[key]["status"] != "ok":
                continue  # resumed: a recorded non-ok verdict stays (pass 2 may revisit it)
            g = _nearest_ok(rows, *key, profiles)
            res = run(en, th, g)
            if res.ok:
                profiles[key] = res
            if key not in rows or res.ok:
                rows[key] = closure_row(top, en, th, res, g)
            print(f"{top:14s} en={en} th={th}: {res.status:16s} h={res.summary()['h']} "
                  f"start={rows[key]['start_ok']} ({res.wall_time_s:.1f}s)", flush=True)
            write_closure(top, rows, extra)
    # pass 2: non-ok cases next to an ok neighbour they were not tried from
    for key in sorted(rows):
        r = rows[key]
        if r["status"] == "ok":
            continue
        g = _nearest_ok(rows, *key, profiles)
        if g is None or abs(g[1] - key[1]) + 10 * abs(g[0] - key[0]) > 1.5 or list(g) == r.get("neighbour"):
            continue
        res = run(key[0], key[1], g, starts=("neighbour",))
        tried = list(r.get("starts_tried") or []) + list(res.extra.get("starts_tried") or [])
        if res.ok:
            profiles[key] = res
            rows[key] = closure_row(top, key[0], key[1], res, g)
        rows[key]["starts_tried"] = tried
        rows[key]["starts"] = ";".join(f"{t['start']}:{t['outcome']}" for t in tried)
        print(f"{top:14s} en={key[0]} th={key[1]} (pass 2 from {g}): {res.status}", flush=True)
        write_closure(top, rows, extra)
    if theta_max_stage:
        for en in ens:
            oks = [k for k in rows if k[0] == float(en) and rows[k]["status"] == "ok"]
            if not oks:
                tm = {"theta_max": None, "limit": "no_solution_on_grid"}
            else:
                start = max(k[1] for k in oks)
                tm = continuation.theta_max(make_model(en, start, False, {"top": top}), route="bvp",
                                            theta_start=start, theta_hi=45.0,
                                            solve_opts={"tol": 1e-6, "max_rhs_evals": budget})
            for k in rows:
                if k[0] == float(en):
                    rows[k]["theta_max"], rows[k]["theta_max_limit"] = tm["theta_max"], tm["limit"]
            extra.setdefault("theta_max", {})[f"en={en}"] = {
                k: tm.get(k) for k in ("theta_max", "limit", "bracket", "message", "at_theta_max")}
            print(f"  theta_max({top}, en={en}) = {tm['theta_max']} ({tm['limit']})", flush=True)
            write_closure(top, rows, extra)
    extra["wall_s_last_run"] = time.perf_counter() - t0
    write_closure(top, rows, extra)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--closures", default=",".join(MAP_CLOSURES),
                    help="per-closure maps (default mode): comma-separated subset of " + ",".join(MAP_CLOSURES))
    ap.add_argument("--force", action="store_true", help="closure maps: recompute recorded cases")
    ap.add_argument("--budget", type=int, default=MAP_BUDGET, help="closure maps: RHS evaluations per solve")
    ap.add_argument("--variants", default=None, help="the variant map instead: comma-separated subset of " + ",".join(VARIANTS))
    ap.add_argument("--quick", action="store_true", help="e_n = 0.5, 0.7 and theta = 24, 28 only")
    ap.add_argument("--time-limit", type=float, default=600.0, help="per-solve wall-clock hang guard (s)")
    ap.add_argument("--no-theta-max", action="store_true")
    ap.add_argument("--sidewalls", choices=("both", "no", "yes"), default="both")
    ap.add_argument("--thetas", default=None, help="comma-separated inclinations overriding the variant grids")
    ap.add_argument("--theta-max-only", action="store_true",
                    help="only compute theta_max for the recorded map's variants (those in --variants)")
    ap.add_argument("--en", default=None, help="comma-separated e_n subset")
    args = ap.parse_args(argv)
    if args.variants is None:
        ens = tuple(float(e) for e in args.en.split(",")) if args.en else EN
        thetas = tuple(float(t) for t in args.thetas.split(",")) if args.thetas else THETA_CLOSURE
        for top in args.closures.split(","):
            if top not in MAP_CLOSURES:
                ap.error(f"--closures: {top!r} is not one of {list(MAP_CLOSURES)}")
            closure_map(top, ens, thetas, args.force, args.budget, not args.no_theta_max)
        return 0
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
