"""``harness functions``: table of the EKT constitutive functions at given solid fractions."""

from __future__ import annotations

import argparse
import json

from continuum import constitutive as c


def register(sub) -> None:
    p = sub.add_parser(
        "functions",
        help="tabulate g0, G, H, F, J, M, N, f0-f5, f1_nu at given nu",
        description="Tabulate the constitutive functions of EKT (paper Table 1, eqs. 25-29) at the "
        "solid fractions given. Dimensionless (d = rho_p = g = 1).",
    )
    p.add_argument("--en", type=float, required=True, help="normal restitution e_n, 0 < e_n <= 1")
    p.add_argument("--mu", type=float, default=0.45, help="particle friction mu (default 0.45), enters eps (eq. 27)")
    p.add_argument("--nu-c", type=float, default=c.NU_C, help="singular solid fraction of g0 (default 0.59)")
    p.add_argument("--nu-f", type=float, default=c.NU_F, help="nu_f in f0 (default 0.64 as printed in eq. 29)")
    p.add_argument("--nu", type=float, nargs="+", required=True, help="solid fractions, 0 < nu < nu_c")
    p.add_argument("--json", action="store_true", help="print a JSON list of objects, one per nu")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    rows = c.table(args.nu, args.en, args.mu, args.nu_c, args.nu_f)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    eps = c.epsilon(args.en, args.mu)
    print(f"# e_n = {args.en}, mu = {args.mu}, eps = {eps:.5f}, nu_c = {args.nu_c}, nu_f = {args.nu_f}")
    print(" ".join(f"{k:>11s}" for k in c.TABLE_KEYS))
    for r in rows:
        print(" ".join(f"{r[k]:11.5g}" for k in c.TABLE_KEYS))
    return 0
