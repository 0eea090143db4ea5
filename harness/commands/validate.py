"""``harness validate``: DEM × BVP × FiPy × algebraic (× baselines) cross-validation and the report."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from continuum import routes
from continuum.boundary import TOP_CLOSURES


def add_common(p: argparse.ArgumentParser) -> None:
    from validation.config import DEFAULT_ENGINE, DEFAULT_FIDELITY, DEFAULT_ROUTES, RESULTS_DIR

    p.add_argument("--fidelity", default=DEFAULT_FIDELITY,
                   help=f"DEM fidelity level (see `harness run --help`; default {DEFAULT_FIDELITY}, the committed data set)")
    p.add_argument("--self-contained", action="store_true",
                   help="embed the figures in index.html (one file to send); default: PNG files beside it")
    p.add_argument("--engine", default=DEFAULT_ENGINE, choices=("yade", "lammps", "both"),
                   help=f"DEM engine (default {DEFAULT_ENGINE}); 'both' adds the engine-agreement table")
    p.add_argument("--top", default="printed", choices=[k for k in TOP_CLOSURES if k != "measured"],
                   help="top closure of the EKT routes (default printed, eqs. 36-38 as printed); the "
                   "full_pressure and DEM-measured tops are always shown as variants")
    p.add_argument("--routes", nargs="+", default=[r for r in DEFAULT_ROUTES if r in routes.ROUTES],
                   choices=sorted(routes.ROUTES), help="continuum routes to run (default: every EKT route and baseline)")
    p.add_argument("--out", default="report", help="report directory (default report/)")
    p.add_argument("--cache", default="runs/validate", help="stage cache directory (default runs/validate)")
    p.add_argument("--dem-root", default="runs", help="root of local DEM run directories (default runs/)")
    p.add_argument("--results-root", default=str(RESULTS_DIR),
                   help="root of the committed DEM data set dem_<fidelity>/<engine>/<scenario>/ (default validation/results)")
    p.add_argument("--no-existence", action="store_true", help="skip the theta_max existence map")
    p.add_argument("--existence-routes", nargs="+", default=["algebraic"], choices=("algebraic", "bvp", "fipy"),
                   help="routes whose theta_max search runs in this sweep (default algebraic; the BVP and FiPy maps "
                   "per closure are committed in validation/results and shown in the report)")
    p.add_argument("--existence-time-limit", type=float, default=900.0,
                   help="wall-clock hang guard (s) of each theta_max search per route and e_n (default 900)")
    p.add_argument("--no-cost", action="store_true", help="skip the accuracy-vs-cost sweeps")
    p.add_argument("--time-limit", type=float, default=None,
                   help="wall-clock limit (s) of each BVP/FiPy solve (default: the route's own)")
    p.add_argument("--json", action="store_true", help="print a JSON summary (report path, claims' verdicts, statuses)")


def register(sub) -> None:
    p = sub.add_parser(
        "validate",
        help="run every route on scenarios (reusing cached and committed results) and write report/index.html",
        description="Compare DEM with the continuum routes on the scenarios and write report/index.html with "
        "figures, CSV/JSON data, the paper's claims table and accuracy vs cost. DEM comes from a local run "
        "(--dem-root) or the committed data set (--results-root); no engine is started unless asked "
        "(--simulate-missing runs scenes without data, --resimulate reruns them all; each prints its predicted "
        "cost first and its progress while it runs). Continuum stages are cached by inputs and code. "
        "Units d = rho_p = g = 1.",
    )
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--all", action="store_true", help="every paper scenario")
    g.add_argument("scenarios", nargs="*", default=[], help="scenario ids (others are read from the cache only)")
    add_common(p)
    p.add_argument("--jobs", type=int, default=2, help="DEM scenarios run side by side (default 2, one per core)")
    p.add_argument("--max-particles", type=int, default=4000,
                   help="skip DEM scenes with more flowing spheres than this at the chosen fidelity (default 4000)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address for DEM runs (default: local processes)")
    p.add_argument("--simulate-missing", action="store_true",
                   help="run the DEM of scenes that have no local or committed data at this fidelity and engine")
    p.add_argument("--resimulate", action="store_true",
                   help="run the DEM of every selected scene even where data exists (continuum stages stay cached)")
    p.add_argument("--force", action="store_true", help="recompute everything, DEM included (implies --resimulate)")
    p.add_argument("--no-dem", action="store_true", help="never start a DEM engine (the default unless asked otherwise)")
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace):
    from validation import report
    from validation.config import ValidateConfig

    report.EMBED_FIGURES = bool(getattr(args, "self_contained", False))
    if getattr(args, "jobs", 1) < 1:
        raise ValueError(f"--jobs must be >= 1; got {args.jobs}")
    if getattr(args, "max_particles", 1) < 1:
        raise ValueError(f"--max-particles must be >= 1; got {args.max_particles}")
    if not args.existence_time_limit > 0:
        raise ValueError(f"--existence-time-limit must be > 0 seconds; got {args.existence_time_limit}")
    from harness.dem import fidelity as fid

    fid.get(args.fidelity)  # one-line error naming the allowed levels
    return ValidateConfig(
        fidelity=args.fidelity, routes=tuple(args.routes), jobs=getattr(args, "jobs", 1),
        scheduler=getattr(args, "scheduler", None), force=getattr(args, "force", False),
        resimulate=getattr(args, "resimulate", False), simulate_missing=getattr(args, "simulate_missing", False),
        dem=not getattr(args, "no_dem", False), engine=args.engine, existence=not args.no_existence,
        cost=not args.no_cost, out=Path(args.out), cache_root=Path(args.cache), dem_root=Path(args.dem_root),
        results_root=Path(args.results_root), max_particles=getattr(args, "max_particles", 4000),
        route_options=_route_options(args), existence_time_limit_s=args.existence_time_limit,
        existence_routes=tuple(args.existence_routes), top=args.top,
    )


def _route_options(args: argparse.Namespace) -> dict:
    if args.time_limit is not None and not args.time_limit > 0:
        raise ValueError(f"--time-limit must be > 0 seconds; got {args.time_limit}")
    extra = {} if args.time_limit is None else {"time_limit_s": args.time_limit}
    return {"bvp": dict(extra), "fipy": dict(extra)}


def run(args: argparse.Namespace) -> int:
    import time

    from validation import assemble, pipeline

    if not args.all and not args.scenarios:
        raise ValueError("give --all or one or more scenario ids")
    t0 = time.perf_counter()
    cfg = config_from_args(args)
    results = pipeline.run_validate(None if args.all else list(args.scenarios), cfg)
    results["wall_s"] = time.perf_counter() - t0
    index = assemble.build(results, cfg.out)
    summary = json.loads((cfg.out / "summary.json").read_text())
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"report: {index}")
        for c in summary["claims"]:
            print(f"  claim {c['id']}: {c['verdict']}")
    return 0
