"""``harness scenarios``: list the DEM scenarios (validation/scenarios/*.toml)."""

from __future__ import annotations

import argparse
import json
import sys

from harness import scenarios as sc_mod


def register(sub) -> None:
    p = sub.add_parser(
        "scenarios",
        help="list the DEM scenarios (validated on load)",
        description="List the scenarios under validation/scenarios/ (units d = rho_p = g = 1). Every file is "
        "validated strictly; an invalid one is reported with its file, field and allowed range. JSON rows have "
        "id, en, theta, mu, sidewalls, lx, ly, n_flowing, n_base, holdup, effects, description, file.",
    )
    p.add_argument("--json", action="store_true", help="print a JSON list of objects")
    p.add_argument("--dir", default=None, help="scenario directory (default validation/scenarios and the "
                   f"directories of ${sc_mod.USER_SCENARIOS_ENV})")
    p.add_argument("--variants", action="store_true", help="also list the scene variants (validation/scenarios/variants)")
    p.add_argument("--template", action="store_true", help="print a valid, commented scene file to start your own from")
    p.add_argument("--base-for-gap", type=float, default=None, metavar="L",
                   help="print the number of glued spheres whose generated layer comes closest to the mean edge "
                   "gap L (d) on the tile --tile (with --walls: between sidewalls), and the gap it reaches")
    p.add_argument("--tile", default="20x10", metavar="LXxLY", help="basal tile for --base-for-gap (default 20x10)")
    p.add_argument("--walls", action="store_true", help="--base-for-gap between sidewalls (y not periodic)")
    p.add_argument("--seed", type=int, default=1, help="layout seed for --base-for-gap (default 1)")
    p.set_defaults(func=run)


def _base_for_gap(args: argparse.Namespace) -> int:
    from harness import base_layer

    try:
        lx, ly = (float(v) for v in args.tile.lower().split("x"))
    except ValueError:
        raise ValueError(f"--tile must be LXxLY in d, e.g. 20x10; got {args.tile!r}") from None
    if not (lx > 0 and ly > 0):
        raise ValueError(f"--tile sides must be > 0 d; got {args.tile!r}")
    n, gap = base_layer.n_base_for_gap(args.base_for_gap, lx, ly, args.walls, args.seed)
    out = {"n_base": n, "mean_edge_gap": gap, "psi": base_layer.psi_of_gap(gap), "target": args.base_for_gap,
           "lx": lx, "ly": ly, "sidewalls": args.walls, "seed": args.seed}
    print(json.dumps(out) if args.json else
          f"n_base = {n}: mean edge gap {gap:.3f} d (target {args.base_for_gap:g}), psi {out['psi']:.3f} rad "
          f"on {lx:g} x {ly:g} d{' between sidewalls' if args.walls else ''}, seed {args.seed}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.base_for_gap is not None:
        return _base_for_gap(args)
    if args.template:
        print(sc_mod.TEMPLATE, end="")
        return 0
    bad: list[str] = []
    scs = sc_mod.load_all(args.dir, errors=bad)
    if args.variants:
        scs += sc_mod.variants()
    paper = set(sc_mod.paper_scenes())
    rows = []
    for s in scs:
        r = s.summary()
        r["source"] = s.source
        r["kind"] = "paper" if s.id in paper else ("variant" if "/variants/" in s.source else "beyond the paper")
        rows.append(r)
    for msg in bad:
        print(f"harness scenarios: invalid scenario file skipped: {msg}", file=sys.stderr)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 2 if bad else 0
    print(f"{'id':32s} {'e_n':>4s} {'theta':>5s} {'walls':>5s} {'lx x ly':>9s} {'N':>6s} {'M':>6s}  {'kind':16s} source")
    for r in rows:
        print(f"{r['id']:32s} {r['en']:4.2f} {r['theta']:5.1f} {('yes' if r['sidewalls'] else 'no'):>5s} "
              f"{r['lx']:>4g}x{r['ly']:<4g} {r['n_flowing']:6d} {r['holdup']:6.3f}  {r['kind']:16s} {r['source']}")
    return 2 if bad else 0
