"""``harness solve``: one continuum solve of steady chute flow by a chosen route."""

from __future__ import annotations

import argparse
import json
import sys

from continuum import routes
from continuum.result import SolveResult

from ._model_args import add_model_args, model_from_args

#: The former FiPy-only ``--top-pressure`` values → top closures (`continuum.boundary.TOP_CLOSURES`).
TOP_PRESSURE_ALIASES = {"nuT": "printed", "dilute": "full_pressure"}


def register(sub) -> None:
    p = sub.add_parser(
        "solve",
        help="solve steady chute flow by one route (algebraic, bvp, fipy, mu_i, ngf)",
        description="Solve steady, fully developed EKT chute flow. Units d = rho_p = g = 1: z and h "
        "in d, u in (g d)^1/2, T in g d, s and p in rho_p g d, Q in rho_p (g d)^3/2. The JSON "
        "object has status ('ok' | 'no_steady_state' | 'diverged' | 'invalid_input'), route, h, "
        "nu_b, nu_max, T_b, u_b, u_top, s_b (basal shear stress s(z_b)), top (the top closure), wall_s "
        "(wall-clock seconds) and route extras; the bvp route adds starts_tried (each start's outcome).",
    )
    p.add_argument("--route", choices=sorted(routes.ROUTES), default="algebraic", help="continuum route")
    add_model_args(p)
    p.add_argument("--inversion", choices=("dense", "full"), default="dense",
                   help="algebraic route: nu from eq. 45 (dense) or the full s/p relation")
    p.add_argument("--tol", type=float, default=None, help="bvp/fipy: solver tolerance (route default if unset)")
    p.add_argument("--cells", type=int, default=None, help="fipy: number of cells")
    p.add_argument("--time-limit", type=float, default=None,
                   help="bvp/fipy: wall-clock hang guard of the solve, s (route default); the verdict is "
                   "budgeted in work, running out of the guard is status diverged, reason budget_exhausted")
    p.add_argument("--max-nodes", type=int, default=None, help="bvp: largest collocation mesh (default 5000)")
    p.add_argument("--start", default=None, metavar="DIR",
                   help="bvp: start from a result directory with profile.csv (any route's --out, e.g. fipy)")
    p.add_argument("--top-pressure", choices=sorted(TOP_PRESSURE_ALIASES), default=None,
                   help="former FiPy option, an alias of --top: nuT = printed, dilute = full_pressure")
    p.add_argument("--params", default="fit", metavar="NAME",
                   help="mu_i/ngf: baseline parameter set of the local rheology (default 'fit')")
    p.add_argument("--base-slip", type=float, default=None, metavar="U_B",
                   help="mu_i/ngf: slip velocity at the base, (g d)^1/2 (default: the parameter set's, else 0)")
    p.add_argument("--ngf-A", type=float, default=None, help="ngf: nonlocal amplitude A (overrides the parameter set)")
    p.add_argument("--ngf-form", choices=("kh2015", "hk2013"), default=None, help="ngf: form of the fluidity equation")
    p.add_argument("--ngf-base-bc", choices=("zero", "local", "wall"), default=None,
                   help="ngf: fluidity condition at the base")
    p.add_argument("--ngf-g-wall", type=float, default=None, help="ngf: base fluidity with --ngf-base-bc wall")
    p.add_argument("--all-states", action="store_true",
                   help="bvp: also search for every other verified steady state (a top-down scan in nu_t, "
                   "continuum.bvp_states); the JSON adds solutions (each state's scalars and found_by), "
                   "n_solutions and unique; the top-level values stay the route's own answer")
    p.add_argument("--states-scan", type=int, default=None, metavar="N",
                   help="bvp --all-states: points of the scan in ln nu_t (default 240)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--out", default=None, help="directory for profile.csv (z, nu, s, u, Q, T, p) and result.json")
    p.set_defaults(func=run)


def _options(args: argparse.Namespace) -> dict:
    if args.route == "algebraic":
        return {"inversion": args.inversion}
    opts = {}
    if args.route in routes.PARAM_ROUTES:
        from validation.baseline_fit import load_sets

        opts["params"] = args.params
        opts["param_sets"] = load_sets()
    if args.tol is not None:
        opts["tol"] = args.tol
    if args.time_limit is not None:
        if not args.time_limit > 0:
            raise ValueError(f"--time-limit must be > 0 seconds; got {args.time_limit}")
        opts["time_limit_s"] = args.time_limit
    if args.route == "bvp" and args.max_nodes is not None:
        opts["max_nodes"] = args.max_nodes
    if args.route == "bvp" and args.start is not None:
        opts["start"] = args.start
    if args.route == "fipy" and args.cells is not None:
        opts["cells"] = args.cells
    if args.route in routes.PARAM_ROUTES and args.base_slip is not None:
        opts["base_slip"] = args.base_slip
    if args.route == "ngf":
        for flag, key in (("ngf_A", "A"), ("ngf_form", "form"), ("ngf_base_bc", "base_bc"), ("ngf_g_wall", "g_wall")):
            if getattr(args, flag) is not None:
                opts[key] = getattr(args, flag)
    return opts


def run(args: argparse.Namespace) -> int:
    try:
        if args.top_pressure is not None:
            alias = TOP_PRESSURE_ALIASES[args.top_pressure]
            if args.top not in ("printed", alias):
                raise ValueError(f"--top-pressure {args.top_pressure} means --top {alias}; got --top {args.top}")
            args.top = alias
        model = model_from_args(args)
    except ValueError as exc:
        if not args.json:
            raise
        res = SolveResult("invalid_input", str(exc), args.route)
        print(json.dumps(res.summary(), indent=2))
        print(f"harness solve: error: {exc}", file=sys.stderr)
        return 2
    msg = ""
    if (args.all_states or args.states_scan is not None) and args.route != "bvp":
        msg = f"--all-states and --states-scan are options of the bvp route; got --route {args.route}"
    elif args.states_scan is not None and not (3 <= args.states_scan <= 100_000):
        msg = f"--states-scan must satisfy 3 <= N <= 100000; got {args.states_scan}"
    if msg:
        if not args.json:
            raise SystemExit(f"harness solve: error: {msg}")
        print(json.dumps(SolveResult("invalid_input", msg, args.route).summary(), indent=2))
        return 2
    res = routes.solve(args.route, model, **_options(args))
    states = None
    if args.all_states and res.status != "invalid_input":
        from continuum.bvp_states import N_SCAN, find_states

        opts = {k: v for k, v in _options(args).items() if k in ("tol", "max_nodes")}
        states = find_states(model, n_scan=args.states_scan or N_SCAN, primary=res, **opts)
        res.extra.update(states.summary())
    if args.out:
        res.write(args.out)
    if args.json:
        print(json.dumps(res.summary(), indent=2))
    else:
        s = res.summary()
        print(f"{s['route']}: {s['status']} - {s['message']}")
        if s["h"] is not None and s["status"] == "ok":
            print("  " + "  ".join(f"{k}={s[k]:.5g}" for k in ("h", "nu_b", "nu_max", "T_b", "u_b", "u_top", "s_b", "wall_s")))
        if states is not None:
            print(f"  {states.summary()['n_solutions']} verified steady state(s) found"
                  + ("" if states.unique or not states.states else " - the answer is not unique:"))
            for st in states.summary()["solutions"]:
                print(f"    h={st['h']:.5g} nu_max={st['nu_max']:.4g} nu_t={st['nu_t']:.4g}  ({st['found_by']})")
        hint = closures_with_states(model, args.route) if s["status"] == "no_steady_state" else None
        if hint:
            print(f"  hint: {hint}")
    return 2 if res.status == "invalid_input" else 0


def closures_with_states(model, route: str) -> str | None:
    """For a model without a steady state at a case of the committed existence maps
    (validation/results/existence_<route>_<closure>.csv), the other top closures that have one
    there, as a one-line hint; None when the maps do not cover the case or none has."""
    from validation.claims import EXISTENCE_CLOSURES, EXISTENCE_DIR, _existence_map

    key = (round(float(model.en), 3), round(float(model.theta_deg), 3))
    found, covered = [], False
    for closure in EXISTENCE_CLOSURES:
        if closure == model.top:
            continue
        for r in ("bvp", "fipy"):
            m = _existence_map(r, closure, EXISTENCE_DIR)
            if m and key in m:
                covered = True
                if m[key] == "ok":
                    found.append(f"--top {closure} ({r})")
    if not covered or not found:
        return None
    return ("the committed existence maps have steady states at e_n = %g, theta = %g deg with "
            % key + ", ".join(dict.fromkeys(found)) + " (validation/results/existence_*.csv)")
