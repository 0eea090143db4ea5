"""``harness dem-export``: keep a finished DEM run in the committed data set."""

from __future__ import annotations

import argparse
import json
import sys


def register(sub) -> None:
    p = sub.add_parser(
        "dem-export",
        help="export finished DEM runs (records, energy, last checkpoint, CG profiles) into validation/results",
        description="Export each finished DEM run RUN_DIR (<root>/<engine>/<scenario>/<fidelity>/ of `harness run`) "
        "to DEST/dem_<fidelity>/<engine>/<scenario>/: provenance.json, status.json, verdicts.json, energy.csv, the "
        "run's last checkpoint, and the coarse-grained profiles at w = 1 d (with and without the eq. 17 correction), "
        "0.5, 0.25 and 0.1 d with block-averaging standard errors (profiles_w1.csv, profiles_w1_raw.csv, "
        "profiles_w05.csv, profiles_w025.csv, profiles_w01.csv) and the base-contact scalars (cg_attrs.json), "
        "never the snapshot series; manifest.json (sha256 of every file) is written last and "
        "the entry replaces an older one in one rename. `harness validate` reads these entries as cached DEM "
        "stages without starting an engine. Units d = rho_p = g = 1.",
    )
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="finished run directories")
    p.add_argument("--dest", default=None, help="results root (default: validation/results of this project)")
    p.add_argument("--json", action="store_true", help="print the written entries as JSON")
    p.add_argument("--stride", type=int, default=1, metavar="K",
                   help="coarse-grain every K-th snapshot of the averaging window (default 1; a sidewall run's "
                   "spanwise-averaged CG costs ~25 s a snapshot of 10^4 spheres); recorded in the manifest")
    p.add_argument("--chunk", action="store_true",
                   help="instead of exporting: reduce each RUN_DIR's averaging snapshots so far (a run still "
                   "going, or stopped) to a partial average in RUN_DIR/avg_chunks/, which a resume bundle keeps "
                   "and a resumed run's averaging window continues from (harness.dem.chunks)")
    p.add_argument("--upto", type=int, default=None, metavar="N",
                   help="with --chunk: reduce snapshots up to index N (exclusive; default: the run state's "
                   "snapshot_index)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from validation import dataset

    dest = args.dest or dataset.RESULTS_DIR
    log = (lambda m: print(m, file=sys.stderr, flush=True))
    if args.chunk:
        made = []
        for d in args.run_dirs:
            try:
                c = dataset.reduce_to_chunk(d, args.upto, log=log)
            except ValueError as exc:
                print(f"harness dem-export --chunk: {exc}", file=sys.stderr)
                return 2
            made.append(str(c.path) if c else None)
        if args.json:
            print(json.dumps(made, indent=2))
        return 0
    if args.stride < 1:
        raise ValueError(f"--stride must be an integer >= 1; got {args.stride}")
    written = [str(dataset.export_run(d, dest, log=log, stride=args.stride)) for d in args.run_dirs]
    if args.json:
        print(json.dumps(written, indent=2))
    return 0
