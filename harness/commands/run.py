"""``harness run``: run DEM scenarios (YADE) at a fidelity level, resumably, in parallel."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from harness import scenarios as sc_mod
from harness.dem import fidelity as fid_mod
from harness.dem.cost import format_seconds, predict_cost
from harness.dem.executor import ENGINES, RunTask, make_engine, map_scenarios


def register(sub) -> None:
    p = sub.add_parser(
        "run",
        help="run DEM scenarios (YADE or LAMMPS): settle, tilt, steady state, averaging",
        description="Run scenarios with YADE (default) or LAMMPS (units d = rho_p = g = 1; times in (d/g)^1/2). Each run settles, "
        "tilts, runs until kinetic energy and flow height are stationary (TOST equivalence test on the drift, "
        "window and noise floor from each series' correlation time), then records snapshots until the standard "
        "error (automated blocking) of the core nu, u, T reaches the level's tolerance or its time cap. "
        "Before starting it prints each run's predicted cost from committed measured rates. Results: RUNS/<engine>/<id>/<fidelity>/. A killed run resumes when "
        "run again. --json ends with one JSON object per scenario (a list for several) with status "
        "('ok' | 'not_steady' | 'failed' | 'invalid_input' | 'ordered'), result_dir, steps, wall_s, steps_per_s, "
        "t_steady, t_averaged, message, layering. After every segment past the settling the end state's "
        "layering order psi_z (harness.dem.order) is checked: a flow that crystallized into sliding layers "
        "(psi_z >= 0.5 at two consecutive checks) stops as 'ordered' instead of being averaged.",
    )
    p.add_argument("scenario", nargs="*", help="scenario ids (or .toml paths)")
    p.add_argument("--all", action="store_true", help="every scenario in validation/scenarios")
    p.add_argument("--fidelity", default="smoke", choices=fid_mod.ORDER,
                   help="fidelity level: " + "; ".join(f"{f.name}: {f.description}" for f in fid_mod.LADDER.values()))
    p.add_argument("--engine", default="yade", choices=ENGINES,
                   help="DEM engine (default yade); results in RUNS/<engine>/<id>/<fidelity>/")
    p.add_argument("--ranks", type=int, default=1,
                   help="LAMMPS MPI ranks (mpirun -np N lmp) or YADE OpenMP threads (default 1)")
    p.add_argument("--root", default="runs", help="results root directory (default runs/)")
    p.add_argument("--jobs", type=int, default=1, help="scenarios run side by side (each YADE -j1)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address: submit the runs to that cluster")
    p.add_argument("--no-resume", action="store_true", help="discard an existing run and start again")
    p.add_argument("--timeout", type=float, default=None, help="wall-clock limit per scenario, seconds")
    p.add_argument("--from-fidelity", default=None, choices=fid_mod.ORDER,
                   help="start from this fidelity's end state of the same scenario (same particles)")
    p.add_argument("--from-scenario", default=None,
                   help="start from this scenario's end state at the same fidelity (e.g. a neighbouring angle)")
    p.add_argument("--from-dir", default=None, metavar="DIR",
                   help="start from the end state in DIR: a run directory or a committed data-set entry "
                   "(validation/results/dem_<level>/<engine>/<scenario>/, its checkpoint); its engine is --from-engine "
                   "(default: --engine)")
    p.add_argument("--from-engine", default=None, choices=ENGINES,
                   help="start from that engine's end state (same scenario and fidelity unless --from-scenario or "
                   "--from-fidelity say otherwise): its particles are exported and imported, the contacts start "
                   "afresh (e.g. YADE from a LAMMPS steady state, for the engine agreement at steady state)")
    p.add_argument("--segment-t", type=float, default=None, metavar="T",
                   help="length of each engine segment in (d/g)^1/2 (default: the level's, paper 10): a segment "
                   "starts from the last checkpoint and ends with a new one, the steady-state test and the "
                   "averaging's stopping rule run between segments. A lifecycle setting (recorded in the "
                   "provenance's fidelity), not the physics: a resumed run continues with either length")
    p.add_argument("--past-ordering", type=float, default=0.0, metavar="T",
                   help="keep the flow running for T (d/g)^1/2 after it first orders into layers instead of stopping "
                   "there, and report the ordered and disordered episodes (does the layering melt again?). A "
                   "lifecycle setting, recorded in the provenance; allows a start from an ordered run (default 0)")
    p.add_argument("--from-continuum", default=None, choices=("algebraic", "bvp", "fipy"), metavar="ROUTE",
                   help="start from the steady continuum solution of this route (algebraic, bvp, fipy) for the "
                   "scene at this level: spheres packed like its nu(z), moving with u(z) plus Maxwellian "
                   "fluctuations of T(z) (harness.dem.continuum_start), tilted from the first step")
    p.add_argument("--continuum-top", default="full_pressure", metavar="CLOSURE",
                   help="top closure of the --from-continuum solve (default full_pressure, the closure with steady "
                   "states at the paper's scenes; see harness solve --top)")
    p.add_argument("--continuum-laws", default="printed", choices=("printed", "calibrated"),
                   help="constitutive laws of the --from-continuum solve: printed (eqs. 21-24, default) or "
                   "calibrated (the DEM-calibrated factors k_p, k_s, k_gamma, k_q of the scene's e_n, computed "
                   "from the committed paper data set: a model variant, closer to the DEM's core)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--json", action="store_true", help="end with the JSON result(s)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.jobs < 1:
        raise ValueError(f"--jobs must be >= 1; got {args.jobs}")
    if args.all:  # one invalid file is reported and skipped; the others run
        bad: list[str] = []
        ids = [s.id for s in sc_mod.load_all(errors=bad)]
        for msg in bad:
            print(f"harness run: skipping an invalid scenario file: {msg}", file=sys.stderr)
    else:
        ids = args.scenario
    if not ids:
        raise ValueError("name at least one scenario (see `harness scenarios`) or use --all")
    scs = [sc_mod.get(i) for i in ids]  # invalid input fails here, before anything runs
    if args.ranks < 1:
        raise ValueError(f"--ranks must be >= 1; got {args.ranks}")
    if args.from_dir and (args.from_scenario or args.from_fidelity):
        raise ValueError("--from-dir names the start itself; it cannot be combined with --from-scenario or "
                         "--from-fidelity")
    if args.from_continuum and (args.from_dir or args.from_scenario or args.from_fidelity or args.from_engine):
        raise ValueError("--from-continuum is a start of its own; it cannot be combined with --from-dir, "
                         "--from-scenario, --from-fidelity or --from-engine")
    if args.from_engine == args.engine and not (args.from_dir or args.from_scenario or args.from_fidelity):
        raise ValueError(f"--from-engine {args.from_engine} is this run's own engine: name another engine, or "
                         "the start with --from-scenario, --from-fidelity or --from-dir")
    fidelity = args.fidelity
    if not (math.isfinite(args.past_ordering) and args.past_ordering >= 0):
        raise ValueError(f"--past-ordering must be a finite time >= 0 (d/g)^1/2; got {args.past_ordering}")
    if args.segment_t is not None:
        if not args.segment_t > 0:
            raise ValueError(f"--segment-t must be > 0 (d/g)^1/2; got {args.segment_t}")
        fidelity = fid_mod.get(args.fidelity).with_(segment_t=args.segment_t)
    eng = make_engine(args.engine, args.ranks)
    if not eng.available():
        print(f"harness run: error: {eng.install_hint}", file=sys.stderr)
        if args.json:
            print(json.dumps({"status": "failed", "result_dir": None, "steps": 0, "wall_s": 0.0, "steps_per_s": 0.0,
                              "t_steady": None, "t_averaged": None, "message": eng.install_hint}))
        return 3
    tasks = []
    for s in scs:
        start = None
        if args.from_dir:
            start = str(Path(args.from_dir).resolve())
        elif args.from_fidelity:
            start = (s.id, args.from_fidelity)
        elif args.from_scenario:
            start = (args.from_scenario, args.fidelity)
        elif args.from_engine:
            start = (s.id, args.fidelity)
        elif args.from_continuum:
            start = continuum_start(s, fidelity, args.from_continuum, args.continuum_top, args.root, args.engine,
                                    laws=args.continuum_laws)
        tasks.append(RunTask(s, fidelity, root=args.root, resume=not args.no_resume, timeout_s=args.timeout,
                             start_from=start, progress=not args.quiet and len(scs) == 1 and not args.scheduler,
                             engine=args.engine, ranks=args.ranks,
                             start_engine=args.from_engine if args.from_engine != args.engine else None,
                             past_ordering=args.past_ordering))
    if not args.quiet:
        _print_prediction(scs, args)
    results = map_scenarios(tasks, jobs=args.jobs, scheduler=args.scheduler)
    for r in results:
        print(f"{r.scenario}/{r.fidelity}: {r.status} - {r.message}", file=sys.stderr)
    if args.json:
        out = [r.to_dict() for r in results]
        print(json.dumps(out[0] if len(out) == 1 else out, indent=2))
    bad = {"invalid_input": 2, "failed": 1}
    return max((bad.get(r.status, 0) for r in results), default=0)


def _print_prediction(scs, args) -> None:
    """Before a run starts: its predicted cost from committed measured rates (one line each)."""
    total = 0.0
    for s in scs:
        try:
            c = predict_cost(s, args.fidelity, args.engine,
                             continued=bool(args.from_dir or args.from_fidelity or args.from_scenario or args.from_engine
                                            or args.from_continuum))
        except (ValueError, OSError) as exc:
            print(f"[{s.id}/{args.fidelity}] predicted cost unknown: {exc}", file=sys.stderr)
            continue
        total += c["seconds"] or 0.0
        print(f"[{s.id}/{args.fidelity}] predicted {format_seconds(c['seconds'])} on one core "
              f"(up to {format_seconds(c['seconds_max'])} at the time caps): {c['steps']:,} steps of "
              f"{c['n_particles']} spheres; {c['basis']}; a resumed run needs less", file=sys.stderr)
    if len(scs) > 1 and total:
        print(f"predicted total {format_seconds(total / min(args.jobs, len(scs)))} with --jobs {args.jobs}",
              file=sys.stderr)


def continuum_start(sc, fidelity, route: str, top: str, root: str, engine: str, laws: str = "printed"):
    """A `harness.dem.run.StateStart` from the steady continuum solution of ``route`` (top
    closure ``top``; ``laws`` "printed" or "calibrated", the factors of the scene's e_n from the
    committed data set, `validation.stage_calibrated.law_factors_from_dataset`) for ``sc`` at
    ``fidelity``, its state written under ``<root>/continuum_starts/``; a ValueError (exit 2, the
    message naming why) when the route has no steady state there."""
    import time

    from continuum import boundary, routes
    from harness.dem.continuum_start import write_start_state
    from harness.dem.run import StateStart

    if top not in boundary.TOP_CLOSURES or top == "measured":
        raise ValueError(f"--continuum-top must be one of {sorted(set(boundary.TOP_CLOSURES) - {'measured'})}; "
                         f"got {top!r}")
    if laws not in ("printed", "calibrated"):
        raise ValueError(f"--continuum-laws must be printed or calibrated; got {laws!r}")
    fid = fid_mod.get(fidelity)
    eff = fid.apply(sc)
    model = eff.model(top=top)
    factors: dict = {}
    if laws == "calibrated":
        from validation.stage_calibrated import FACTOR_OF, law_factors_from_dataset

        row = law_factors_from_dataset()["by_en"].get(f"{float(sc.en):g}")
        if row is None:
            raise ValueError(f"--continuum-laws calibrated: the committed paper data set has no calibrated factors "
                             f"for e_n = {sc.en:g} (they exist for the paper's e_n 0.5, 0.6, 0.7)")
        factors = {k: float(row[k]) for k in FACTOR_OF.values()}
        model = model.with_(**factors)
    t0 = time.perf_counter()
    res = routes.solve(route, model)
    if not res.ok:
        raise ValueError(f"--from-continuum {route}: no steady continuum state to start from for {sc.id} at "
                         f"{fid.name} with --continuum-top {top}, {laws} laws ({res.status}: {res.message})")
    wall = time.perf_counter() - t0
    tag = "" if laws == "printed" else f"-{laws}"
    path = Path(root) / "continuum_starts" / engine / sc.id / f"{fid.name}-{route}-{top}{tag}.npz"
    info = write_start_state(eff, res.profile, path)
    prof = res.profile
    origin = {"continuum": route, "top": top, "laws": laws, **({"factors": factors} if factors else {}),
              "h": float(prof["z"][-1]), "nu_max": float(max(prof["nu"])),
              "solve_wall_s": wall, "steps": 0, "wall_s": wall, **info}
    return StateStart(str(path.resolve()), origin)
