"""``harness scenarios``: list the DEM scenarios (validation/scenarios/*.toml)."""

from __future__ import annotations

import argparse
import json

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
    p.add_argument("--dir", default=None, help="scenario directory (default validation/scenarios)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    rows = [s.summary() for s in sc_mod.load_all(args.dir)]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'id':28s} {'e_n':>4s} {'theta':>5s} {'walls':>5s} {'lx x ly':>9s} {'N':>6s} {'M':>6s}  effects")
    for r in rows:
        print(f"{r['id']:28s} {r['en']:4.2f} {r['theta']:5.1f} {('yes' if r['sidewalls'] else 'no'):>5s} "
              f"{r['lx']:>4g}x{r['ly']:<4g} {r['n_flowing']:6d} {r['holdup']:6.3f}  {','.join(r['effects'])}")
    return 0
