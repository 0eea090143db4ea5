"""Steady nonlocal granular fluidity (NGF) for chute flow: the baseline route ``ngf``.

Units d = ρ_p = g = 1. Granular fluidity g = γ̇/μ (Kamrin & Koval 2012). Its local value makes
the flow obey the μ(I) law of `continuum.mu_i`: g_loc = (p/ρ_p d²)^½ I(μ)/μ, I(μ) the inverse of
(μ1). For the law μ = μ_s + b I of Henann & Kamrin (2013) this is their
g_loc = (p/ρ_p d²)^½ (μ − μ_s)/(b μ); with (μ1) the slope b becomes b(μ) = (μ_2 − μ)/I_0, which
is (μ_2 − μ_s)/I_0 = 0.9377 for Jop's glass beads at μ = μ_s, HK2013's value. Cooperativity
length ξ = A d/|μ − μ_s|^½, one dimensionless amplitude A. Two steady forms:

- ``form="kh2015"`` (default; the steady state of the dynamic equation of Kamrin & Henann 2015,
  Soft Matter 11, 179):  A² d² g'' = (μ_s − μ) g + b(μ) μ (ρ_p d²/p)^½ g²  (n1).
  For μ > μ_s it reads ξ² g'' = g (g/g_loc − 1): g = g_loc is its local solution, and g = 0
  (no flow) is a solution too. Linearising about g = 0 with g = 0 at the base and g' = 0 at the
  surface, flow starts when the layer is thicker than h_stop = (π/2) A d/(tan θ − μ_s)^½
  (without sidewalls, where μ = tan θ throughout): thinner layers arrest.
- ``form="hk2013"`` (variant; Henann & Kamrin 2013, PNAS 110, 6730):
  ξ² g'' = g − g_loc (n2), linear in g; it has no h_stop (g_loc > 0 drives flow at any depth).

Boundary conditions on g (``base_bc``): g' = 0 at the free surface (no fluidity flux) always;
at the base "zero" (default: g = 0, a rough wall that does not fluidise, as KH2015), "local"
(variant: g = g_loc at the base, no base boundary layer) or "wall" (variant: g = ``g_wall``, a
base that fluidises, as a bumpy base agitating the grains would). The base slip u_b is as in `mu_i`
(DEM's or 0); the stresses p, s = μ p, the hold-up and the sidewall term are exactly those of
`mu_i` (same mass-coordinate column). Solid fraction (``dilatancy``): "local" (default)
ν = φ(I(μ)), the dilatancy of the stress ratio, so without sidewalls ν is uniform as in the
incompressible NGF literature; "nonlocal" (variant) ν = φ(μ g/p^½). The variant is singular at
the free surface: g' = 0 leaves g finite where p → 0, so I = μ g/p^½ grows without bound there
and φ(I) turns negative in a surface layer that grid refinement resolves ("dilute" verdict).

Parameter sets (``params``: names of the committed parameter file, which the caller reads and
passes in as ``param_sets``; written by ``python -m validation.baseline_fit``): "fit" (μ(I) fit,
A fitted on one DEM scenario with g = 0
at the base), "fit_wall" (μ(I) fit, A and g_wall fitted on that scenario, base_bc "wall"),
"jop2006" (Jop et al.'s μ(I), HK2013's A = 0.48); explicit ``A``/``base_bc``/``g_wall`` win.

Numerics: finite volumes on n cells of equal mass (a cell's height is Δm/ν), cell-averaged
p^{-1/2} in (n1) so the surface cell stays finite; damped Newton on the tridiagonal system
(budget ``max_newton``), then a fixed point in ν (budget ``max_outer``). Running out of a budget
is status "diverged", reason "budget_exhausted"; a residual that is not finite (g or p outside the
range where (n1) is defined) is "diverged", reason "nonfinite". ``A = 0`` is the local limit: g = g_loc, the
μ(I) route on this grid. Q and T have no meaning here and are zeros (``extra["no_meaning"]``).

>>> from continuum.model import EKTModel
>>> jop = {**mu_i.JOP2006, "phi_max": 0.5925, "phi_min": 0.4270}
>>> r = solve(EKTModel(en=0.7, theta_deg=26.0), params=jop, A=0.48)
>>> r.status, r.extra["form"], r.extra["base_bc"]
('ok', 'kh2015', 'zero')
>>> round(r.extra["h_stop"], 3)
2.317
"""

from __future__ import annotations

import math
import time
from typing import Any, Mapping

import numpy as np
from scipy.linalg import solve_banded

from . import mu_i
from .model import EKTModel
from .result import SolveResult

ROUTE = "ngf"
FORMS = ("kh2015", "hk2013")
BASE_BCS = ("zero", "local", "wall")
DILATANCY = ("local", "nonlocal")
#: Nonlocal amplitude of Henann & Kamrin (2013) for glass beads (with Jop et al.'s μ(I)).
A_HK2013 = 0.48


def resolve_set(params: Any, A: float | None = None, base_bc: str | None = None,
                g_wall: float | None = None, sets: Mapping[str, Any] | None = None
                ) -> tuple[mu_i.MuIParams, float, str, float | None]:
    """(μ(I) parameters, A, base_bc, g_wall): explicit arguments win over the named or dict set.

    A stored NGF set (``sets["ngf"]``, ``sets`` the content of the committed parameter file that
    the caller passes in) names its μ(I) set (``mu_i_set``), its A and, for a fluidising base,
    ``base_bc = "wall"`` and ``g_wall``; "jop2006" without a stored NGF entry means HK2013's
    A = 0.48.
    """
    stored: dict[str, Any] = {}
    mu_spec: Any = params
    if isinstance(params, str):
        known = (sets or {}).get("ngf", {})
        if params in known:
            stored = {**known[params].get("values", {}), **{k: known[params][k] for k in ("base_bc",)
                                                            if k in known[params]}}
            mu_spec = known[params].get("mu_i_set", params)
        elif params == "jop2006":
            stored = {"A": A_HK2013}
    elif isinstance(params, Mapping):
        stored = {k: params[k] for k in ("A", "base_bc", "g_wall") if k in params}
    p = mu_i.resolve_params(mu_spec, sets)
    A = stored.get("A") if A is None else A
    if A is None:
        raise ValueError(f"A (nonlocal amplitude) is needed: pass A= or a params set with A; got params={params!r}")
    A = float(A)
    if not (0.0 <= A <= 10.0):
        raise ValueError(f"A (nonlocal amplitude) must satisfy 0 <= A <= 10; got {A!r}")
    base_bc = base_bc or stored.get("base_bc", "zero")
    g_wall = stored.get("g_wall") if g_wall is None else g_wall
    return p, A, base_bc, g_wall


def h_stop(theta_deg: float, p: mu_i.MuIParams, A: float) -> float:
    """h_stop = (π/2) A d/(tan θ − μ_s)^½ of form kh2015 with g = 0 at the base (inf if tan θ ≤ μ_s)."""
    dmu = math.tan(math.radians(theta_deg)) - p.mu_s
    return math.inf if dmu <= 0 else 0.5 * math.pi * A / math.sqrt(dmu)


def _slope(mu: np.ndarray, p: mu_i.MuIParams) -> np.ndarray:
    """b(μ) = (μ − μ_s)/I(μ) = (μ_2 − μ)/I_0 of (μ1) (HK2013's constant b at μ = μ_s)."""
    return (p.mu_2 - mu) / p.I_0


def _newton(A2, dz, res_fn, g0, g_base, max_newton, tol):
    """Damped Newton for A² (flux divergence) = R(g) on cells of heights dz (base cell first).

    Returns (g, iterations, converged); converged is None when the residual is not finite."""
    n = dz.size
    dzf = 0.5 * (dz[1:] + dz[:-1])  # centre-to-centre distances
    cf = A2 / dzf  # face conductances between cells j, j+1
    cb = A2 / (0.5 * dz[0])  # base face (Dirichlet g_base)

    def residual(g):
        flux = np.zeros(n + 1)
        flux[1:-1] = cf * (g[1:] - g[:-1])
        flux[0] = cb * (g[0] - g_base)
        # flux[n] = 0: g' = 0 at the free surface
        R, dR = res_fn(g)
        return (flux[1:] - flux[:-1]) - dz * R, dR

    g = np.maximum(g0.copy(), 0.0)
    with np.errstate(invalid="ignore", over="ignore"):
        F, dR = residual(g)
    if not (np.all(np.isfinite(F)) and np.all(np.isfinite(dR))):
        return g, 0, None  # non-finite residual at the start: no Newton step is defined
    g0p = np.maximum(g0, 0.0)
    scale = max(float(np.max(np.abs(dz * res_fn(g0p)[1] * g0p))), 1e-300)  # size of the source terms
    for it in range(1, max_newton + 1):
        ab = np.zeros((3, n))
        diag = -dz * dR
        diag[:-1] -= cf
        diag[1:] -= cf
        diag[0] -= cb
        ab[1] = diag
        ab[0, 1:] = cf
        ab[2, :-1] = cf
        step = solve_banded((1, 1), ab, -F)
        if float(np.max(np.abs(step))) <= 1e-13 * max(float(np.max(g)), 1e-300):
            return g, it, True  # the Newton correction is at rounding level
        lam, f0 = 1.0, float(np.max(np.abs(F)))
        while True:
            g_new = np.maximum(g + lam * step, 0.0)
            F_new, dR_new = residual(g_new)
            if float(np.max(np.abs(F_new))) <= (1 - 1e-4 * lam) * f0 or lam < 1e-6:
                break
            lam *= 0.5
        g, F, dR = g_new, F_new, dR_new
        if not (np.all(np.isfinite(F)) and np.all(np.isfinite(dR))):
            return g, it, None
        if float(np.max(np.abs(F))) <= tol * scale:  # small against the source terms
            return g, it, True
    return g, max_newton, False


def solve(
    model: EKTModel,
    *,
    params: str | Mapping[str, Any] | mu_i.MuIParams = "fit",
    param_sets: Mapping[str, Any] | None = None,
    A: float | None = None,
    form: str = "kh2015",
    base_bc: str | None = None,
    base_slip: float | None = None,
    n: int = 400,
    max_newton: int = 60,
    max_outer: int = 200,
    tol: float = 1e-11,
    dilatancy: str = "local",
    g_wall: float | None = None,
    **_ignored: Any,
) -> SolveResult:
    """Steady NGF chute flow for ``model``; see the module docstring for equations and BCs."""
    t0 = time.perf_counter()
    if form not in FORMS:
        raise ValueError(f"form must be one of {FORMS}; got {form!r}")
    if dilatancy not in DILATANCY:
        raise ValueError(f"dilatancy must be one of {DILATANCY}; got {dilatancy!r}")
    if not (4 <= int(n) <= 10**6):
        raise ValueError(f"n (cells) must satisfy 4 <= n <= 1e6; got {n!r}")
    if not (1 <= int(max_newton) <= 10**4 and 1 <= int(max_outer) <= 10**4):
        raise ValueError("max_newton and max_outer must satisfy 1 <= budget <= 1e4")
    p, A, base_bc, g_wall = resolve_set(params, A, base_bc, g_wall, param_sets)
    if base_bc not in BASE_BCS:
        raise ValueError(f"base_bc must be one of {BASE_BCS}; got {base_bc!r}")
    if base_bc == "wall" and (g_wall is None or not (0.0 <= g_wall <= 100.0)):
        raise ValueError("g_wall (base fluidity, (g/d)^1/2) must satisfy 0 <= g_wall <= 100 with "
                         f"base_bc='wall'; got {g_wall!r}")
    u_b, u_b_source = mu_i.base_velocity(model, base_slip)
    no_wall_fluidity = base_bc == "zero" or (base_bc == "wall" and g_wall == 0.0)
    hs = h_stop(model.theta_deg, p, A) if (form == "kh2015" and no_wall_fluidity) else 0.0
    extra: dict[str, Any] = {"params": p.to_dict(), "A": A, "form": form, "base_bc": base_bc, "h_stop": hs,
                             "dilatancy": dilatancy, "g_wall": g_wall,
                             "u_b_source": u_b_source, "no_meaning": ["Q", "T"]}

    def verdict(status, reason, msg):
        extra["reason"] = reason
        return SolveResult(status, msg, ROUTE, model.to_dict(), {}, extra, time.perf_counter() - t0)

    lim = mu_i.limit_verdict(model, p)
    if lim is not None and lim[0] == "accelerating":
        return verdict("no_steady_state", *lim)
    if math.tan(model.theta) <= p.mu_s:
        return verdict("no_steady_state", "arrest", lim[1] if lim else "tan(theta) <= mu_s: static layer")

    n = int(n)
    M, cos, sin = model.holdup, math.cos(model.theta), math.sin(model.theta)
    k = model.wall_coeff
    dm = M / n
    edges = np.linspace(0.0, M, n + 1)  # surface (0) → base (M)
    mc = 0.5 * (edges[1:] + edges[:-1])
    inv_sqrt_m = (2.0 / dm) * (np.sqrt(edges[1:]) - np.sqrt(edges[:-1]))  # cell mean of m^-1/2
    # cells ordered base first for the solver
    mc, inv_sqrt_m = mc[::-1], inv_sqrt_m[::-1]
    p_c = mc * cos
    inv_sqrt_p = inv_sqrt_m / math.sqrt(cos)
    nu0 = float(mu_i.volume_fraction(mu_i.inertial_number(math.tan(model.theta), p), p))
    if not nu0 > 0.0:  # the start, uniform phi(I(tan theta)), is already outside the dilatancy law
        return verdict("no_steady_state", "dilute",
                       f"phi(I) <= 0 at mu = tan(theta) = {math.tan(model.theta):.4f} (I = "
                       f"{float(mu_i.inertial_number(math.tan(model.theta), p)):.3g}): outside the dilatancy law")
    nu = np.full(n, nu0)
    g = None
    newton_total, outer = 0, 0
    converged = False
    for outer in range(1, int(max_outer) + 1):
        dz = dm / nu
        # ds/dm = sin θ − k m cos θ/ν (as mu_i), integrated surface → base; cells are base-first
        s_base = M * sin - k * cos * float(np.sum(mc / nu)) * dm
        if k > 0:
            s_edges = np.concatenate([[0.0], np.cumsum((sin - k * mc * cos / nu)[::-1] * dm)])
            mu = (0.5 * (s_edges[1:] + s_edges[:-1]))[::-1] / p_c
        else:
            mu = np.full(n, math.tan(model.theta))
        dmu = mu - p.mu_s
        I_loc = mu_i.inertial_number(mu, p)
        g_loc = np.sqrt(p_c) * I_loc / mu
        g_loc_avg = I_loc / mu / inv_sqrt_p  # consistent with the cell-averaged p^-1/2 below
        if A == 0.0:  # local limit of the discretised (n1) / (n2)
            g_new, its, ok = (g_loc_avg if form == "kh2015" else g_loc).copy(), 0, True
        else:
            if form == "kh2015":
                c2 = _slope(mu, p) * mu * inv_sqrt_p

                def res_fn(gg, c2=c2, dmu=dmu):
                    return -dmu * gg + c2 * gg**2, -dmu + 2 * c2 * gg
            else:
                adm = np.abs(dmu)

                def res_fn(gg, adm=adm, gl=g_loc):
                    return adm * (gg - gl), adm

            gb = {"zero": 0.0, "wall": g_wall}.get(base_bc) if base_bc != "local" else \
                float(g_loc[0] * math.sqrt(M * cos / p_c[0]))
            start = g_loc_avg if g is None else g
            g_new, its, ok = _newton(A * A, dz, res_fn, start, gb, int(max_newton), tol)
            newton_total += its
            if ok is None:
                extra.update(newton_iterations=newton_total, outer_iterations=outer)
                return verdict("diverged", "nonfinite",
                               f"the NGF residual is not finite (Newton iteration {its}, outer step {outer}): "
                               "the granular fluidity or the pressure left the range where (n1) is defined")
            if not ok:
                extra.update(newton_iterations=newton_total, outer_iterations=outer)
                return verdict("diverged", "budget_exhausted",
                               f"Newton did not converge in {max_newton} iterations (outer step {outer})")
        g = g_new
        if dilatancy == "local":
            I = I_loc
        else:  # same cell mean of p^-1/2 as in (n1): I = I(μ) exactly at A = 0
            I = mu * g * inv_sqrt_p
        nu_new = mu_i.volume_fraction(I, p)
        if np.any(nu_new <= 0):
            return verdict("no_steady_state", "dilute", "phi(I) <= 0: outside the dilatancy law")
        change = float(np.max(np.abs(nu_new - nu)))
        nu = nu_new
        if change < 1e-13:
            converged = True
            break
    extra.update(newton_iterations=newton_total, outer_iterations=outer)
    if not converged:
        return verdict("diverged", "budget_exhausted", f"the nu fixed point did not converge in {max_outer} steps")
    g_max, gl_max = float(np.max(g)), float(np.max(g_loc))
    H = float(np.sum(dm / nu))
    extra.update(thickness=H, g_max=g_max)
    if g_max <= 1e-8 * gl_max:
        return verdict("no_steady_state", "arrest",
                       f"no flowing solution: layer H = {H:.3f} d is thinner than h_stop = {hs:.3f} d (arrest)")
    # profile: base face, cell centres, surface face
    dz = dm / nu
    zc = model.z_b + np.cumsum(dz) - 0.5 * dz
    gamma = mu * g
    gb_face = mu[0] * (gb if A > 0 else g[0])  # shear rate at the base face (g of the base BC)
    u_c = np.empty(n)
    u_c[0] = u_b + 0.5 * (gb_face + gamma[0]) * 0.5 * dz[0]
    u_c[1:] = u_c[0] + np.cumsum(0.5 * (gamma[1:] + gamma[:-1]) * np.diff(zc))
    u_top = u_c[-1] + gamma[-1] * 0.5 * dz[-1]
    h = model.z_b + H
    s_c = mu * p_c
    prof = {
        "z": np.concatenate([[model.z_b], zc, [h]]),
        "nu": np.concatenate([[nu[0]], nu, [nu[-1]]]),
        "s": np.concatenate([[s_base], s_c, [0.0]]),
        "u": np.concatenate([[u_b], u_c, [u_top]]),
        "p": np.concatenate([[M * cos], p_c, [0.0]]),  # p = m cos θ exactly
    }
    prof["Q"] = np.zeros_like(prof["z"])
    prof["T"] = np.zeros_like(prof["z"])
    extra.update(g_b=gb_face / mu[0], reason="")
    msg = f"NGF ({form}, base {base_bc}, A = {A:g}, {p.label}): Newton {newton_total}, outer {outer}"
    return SolveResult("ok", msg, ROUTE, model.to_dict(), prof, extra, time.perf_counter() - t0)
