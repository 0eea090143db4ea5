"""Command-line options that build an `EKTModel` (shared by ``solve`` and ``theta-max``)."""

from __future__ import annotations

import argparse

from continuum.boundary import TOP_CLOSURES, TOP_MEASURED_KEYS
from continuum.model import M_PERIODIC, M_SIDEWALLS, EKTModel


def add_model_args(p: argparse.ArgumentParser, theta: bool = True) -> None:
    g = p.add_argument_group("model (units d = rho_p = g = 1)")
    g.add_argument("--en", type=float, required=True, help="normal restitution e_n, 0 < e_n <= 1")
    if theta:
        g.add_argument("--theta", type=float, required=True, help="inclination in degrees, 0 < theta < 90")
    g.add_argument("--mu", type=float, default=0.45, help="particle friction mu (default 0.45)")
    g.add_argument("--nu-c", type=float, default=0.59, help="singular solid fraction of g0 (default 0.59)")
    g.add_argument("--holdup", type=float, default=None,
                   help=f"mass hold-up M per basal area, rho_p d (default {M_PERIODIC:.3f}; {M_SIDEWALLS:.3f} with --sidewalls)")
    g.add_argument("--sidewalls", action="store_true", help="include the sidewall friction term 2(mu_w/l_y) p (eq. 19)")
    g.add_argument("--mu-w", type=float, default=0.15, help="effective sidewall friction (default 0.15)")
    g.add_argument("--l-y", type=float, default=66.0, help="channel width in d (default 66)")
    g.add_argument("--classic-kt", action="store_true", help="classic kinetic theory: L = d, eps = e_n")
    g.add_argument("--nu-f", type=float, default=0.64, help="nu_f in f0 (eq. 29; default 0.64 as printed, variant = nu_c)")
    g.add_argument("--richman-p", choices=("printed", "rederived"), default="printed",
                   help="prefactor P of Richman's slip condition (eq. 39)")
    g.add_argument("--L-floor", type=float, default=None, help="variant: floor L >= L_floor (d) on the correlation length")
    g.add_argument("--top", choices=sorted(TOP_CLOSURES), default="printed",
                   help="top closure (eqs. 36-38): printed (nu_t T_t = 0.039, default), full_pressure "
                   "(f1(nu_t) T_t = 0.039), hypotheses printed_cos (0.039 cos theta) and mfp_ballistic "
                   "(1/(6 sqrt 2)), measured (with --top-measured)")
    g.add_argument("--top-measured", default=None, metavar="KEY=VAL,...",
                   help=f"with --top measured: DEM top values, keys {', '.join(TOP_MEASURED_KEYS)} "
                   "(p_t, or nu_t and T_t, required)")
    g.add_argument("--top-scale", type=float, default=1.0, help="variant: scale factor on the ballistic-layer values (eqs. 36-38)")
    g.add_argument("--top-shear-scale", type=float, default=1.0,
                   help="variant: factor on the top shear stress s_t only (eq. 37; 1 = as printed)")
    g.add_argument("--base", choices=("richman", "measured"), default="richman", help="base condition")
    for flag, law in (("--k-p", "eq. 21, f1"), ("--k-s", "eq. 22, f2"), ("--k-gamma", "eq. 23, f3"), ("--k-q", "eq. 24, f4 and f5")):
        g.add_argument(flag, type=float, default=1.0,
                       help=f"variant: calibration factor on {law} (default 1 as printed; the DEM's values are in the "
                       "report's law_factors.json); not taken by the algebraic route")
    g.add_argument("--edge-gap", type=float, default=None, metavar="L",
                   help="mean edge gap l of the glued base (d) for Richman's sin psi = (1 + l)/2 (default 0.4: "
                   "the paper's printed psi = 0.78)")
    g.add_argument("--base-of", default=None, metavar="SCENARIO",
                   help="take l from that scene's generated glued layer (harness.base_layer), as harness validate "
                   "does; --psi printed keeps the scene's stated l instead")
    g.add_argument("--psi", choices=("measured", "printed"), default="measured",
                   help="with --base-of: measured (the layer's own gap, default) or printed (the stated 0.4 d)")
    g.add_argument("--u-b", type=float, default=None, help="measured base slip velocity (with --base measured)")
    g.add_argument("--Q-b", type=float, default=None, help="measured base energy flux (with --base measured)")


def parse_top_measured(text: str | None) -> dict[str, float] | None:
    """``"p_t=0.04,s_t=0.02"`` → dict of floats (None for None); one-line ValueError otherwise."""
    if text is None:
        return None
    out: dict[str, float] = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        key, sep, val = item.partition("=")
        if not sep:
            raise ValueError(f"--top-measured items must be KEY=VALUE with KEY in {list(TOP_MEASURED_KEYS)}; got {item!r}")
        try:
            out[key.strip()] = float(val)
        except ValueError:
            raise ValueError(f"--top-measured {key.strip()} must be a number; got {val!r}") from None
    return out


def edge_gap_from_args(args: argparse.Namespace) -> float:
    """l (d) of ``--edge-gap``, or of the ``--base-of`` scene's layer (`harness.scenarios.Scenario.base_gap`)."""
    if getattr(args, "base_of", None):
        if args.edge_gap is not None:
            raise ValueError("--edge-gap and --base-of both set the base's gap; give one")
        from harness import scenarios

        return scenarios.get(args.base_of).base_gap(args.psi)
    return 0.4 if getattr(args, "edge_gap", None) is None else float(args.edge_gap)


def model_from_args(args: argparse.Namespace, theta_deg: float | None = None) -> EKTModel:
    holdup = args.holdup if args.holdup is not None else (M_SIDEWALLS if args.sidewalls else M_PERIODIC)
    return EKTModel(
        en=args.en,
        theta_deg=theta_deg if theta_deg is not None else args.theta,
        mu=args.mu,
        nu_c=args.nu_c,
        holdup=holdup,
        sidewalls=args.sidewalls,
        mu_w=args.mu_w,
        l_y=args.l_y,
        correlation=not args.classic_kt,
        nu_f=args.nu_f,
        richman_P=args.richman_p,
        L_floor=args.L_floor,
        top=args.top,
        top_measured=parse_top_measured(args.top_measured),
        top_scale=args.top_scale,
        top_shear_scale=args.top_shear_scale,
        base=args.base,
        edge_gap=edge_gap_from_args(args),
        k_p=args.k_p, k_s=args.k_s, k_gamma=args.k_gamma, k_q=args.k_q,
        calibration=("command line" if (args.k_p, args.k_s, args.k_gamma, args.k_q) != (1.0, 1.0, 1.0, 1.0) else None),
        u_b_measured=args.u_b,
        Q_b_measured=args.Q_b,
    )
