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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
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
