"""``harness validate``: DEM × BVP × FiPy × algebraic cross-validation and the report."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from continuum import routes


def add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fidelity", default="quick", help="DEM fidelity level (see `harness run --help`; default quick)")
    p.add_argument("--engine", default="yade", choices=("yade", "lammps", "both"),
                   help="DEM engine (default yade); 'both' runs YADE and LAMMPS and adds the engine-agreement table")
    p.add_argument("--routes", nargs="+", default=["algebraic", "bvp", "fipy"], choices=sorted(routes.ROUTES),
                   help="continuum routes to run (default: all)")
    p.add_argument("--out", default="report", help="report directory (default report/)")
    p.add_argument("--cache", default="runs/validate", help="stage cache directory (default runs/validate)")
    p.add_argument("--dem-root", default="runs", help="root of DEM run directories (default runs/)")
    p.add_argument("--no-existence", action="store_true", help="skip the theta_max existence map")
    p.add_argument("--existence-time-limit", type=float, default=900.0,
                   help="wall-clock limit (s) of each theta_max search per route and e_n (default 900)")
    p.add_argument("--no-cost", action="store_true", help="skip the accuracy-vs-cost sweeps")
    p.add_argument("--time-limit", type=float, default=None,
                   help="wall-clock limit (s) of each BVP/FiPy solve (default: the route's own, 60 s / 120 s)")
    p.add_argument("--json", action="store_true", help="print a JSON summary (report path, claims' verdicts, statuses)")


def register(sub) -> None:
    p = sub.add_parser(
        "validate",
        help="run every route on scenarios (reusing cached results) and write report/index.html",
        description="Run DEM (YADE), coarse-graining, and the algebraic, BVP and FiPy routes on the "
        "scenarios, reusing cached stage results keyed by scenario, fidelity and code; write "
        "report/index.html with figures, CSV/JSON data, the paper's claims table and accuracy vs cost. "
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
    p.add_argument("--force", action="store_true", help="recompute even where a valid cached result exists")
    p.add_argument("--no-dem", action="store_true", help="continuum routes only (DEM read from the cache if present)")
    p.set_defaults(func=run)


def config_from_args(args: argparse.Namespace):
    from validation.pipeline import ValidateConfig

    if getattr(args, "jobs", 1) < 1:
        raise ValueError(f"--jobs must be >= 1; got {args.jobs}")
    return ValidateConfig(
        fidelity=args.fidelity, routes=tuple(args.routes), jobs=getattr(args, "jobs", 1),
        scheduler=getattr(args, "scheduler", None), force=getattr(args, "force", False),
        dem=not getattr(args, "no_dem", False), engine=args.engine, existence=not args.no_existence,
        cost=not args.no_cost, out=Path(args.out), cache_root=Path(args.cache), dem_root=Path(args.dem_root),
        max_particles=getattr(args, "max_particles", 4000),
        route_options=_route_options(args),
        existence_time_limit_s=args.existence_time_limit,
    )


def _route_options(args: argparse.Namespace) -> dict:
    if args.time_limit is not None and not args.time_limit > 0:
        raise ValueError(f"--time-limit must be > 0 seconds; got {args.time_limit}")
    extra = {} if args.time_limit is None else {"time_limit_s": args.time_limit}
    return {"algebraic": {}, "bvp": dict(extra), "fipy": dict(extra)}


def run(args: argparse.Namespace) -> int:
    from validation import assemble, pipeline

    if not args.all and not args.scenarios:
        raise ValueError("give --all or one or more scenario ids")
    cfg = config_from_args(args)
    results = pipeline.run_validate(None if args.all else list(args.scenarios), cfg)
    index = assemble.build(results, cfg.out)
    summary = json.loads((cfg.out / "summary.json").read_text())
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"report: {index}")
        for c in summary["claims"]:
            print(f"  claim {c['id']}: {c['verdict']}")
    return 0
