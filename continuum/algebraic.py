"""Incompressible, algebraic approximation of EKT (paper Sec. 3.2, eqs. 43–50).

Units d = ρ_p = g = 1. The solid fraction ν is uniform and the divergence of the energy flux
is neglected in eq. 20, so production balances dissipation locally and the shear rate is
enslaved to T (eq. 43): u′/T^½ = r(ν) with r = (f3/(f2 f0))^{1/3} in EKT (r = (f3/f2)^½ in
classic kinetic theory, L = d). Then s/p = (f2/f1) r(ν), and ν follows from s/p = tan θ:

- ``inversion="dense"`` (default, as the paper): the dense limit eq. 44, inverted in closed
  form by eq. 45 (J, F of e_n only, ν_c in the f0 bracket);
- ``inversion="full"``: the full relation (f2/f1) r(ν) = tan θ inverted numerically on
  (0, ν_c); when several roots exist the densest is taken (the dense-flow branch).

The flow occupies z_b ≤ z ≤ h with h = z_b + M/ν: eqs. 46–50 depend on depth h − z only, so
the paper's origin z = 0 is shifted to the base z_b where Richman's slip (eq. 39) applies.
Profiles (full F, G, J at the uniform ν, so p = f1 T holds exactly):

- p = ν(h−z) cos θ (eq. 46), s = ν(h−z) sin θ − (μ_w/l_y) ν (h−z)² cos θ (eq. 47),
- T = (h−z) cos θ/(4FG) (eq. 48),
- u = u_b + (25πF cos θ/(16GJ²))^½ {(2/3) tan θ [H^{3/2} − (h−z)^{3/2}]
  − (2/5)(μ_w/l_y)[H^{5/2} − (h−z)^{5/2}]} with H = h − z_b (eq. 50 without its stray tan θ),
- Q = −f4 T^½ T′, the flux the constitutive law (eq. 24) assigns to this profile (its
  divergence is what the approximation neglects).

>>> r = solve(EKTModel(en=0.5, theta_deg=24.0))
>>> r.status, round(r.extra["nu"], 4)
('ok', 0.5452)
"""

from __future__ import annotations

import math
import time
from typing import Literal

import numpy as np
from scipy.optimize import brentq

from . import boundary
from . import constitutive as c
from .model import EKTModel
from .result import SolveResult

ROUTE = "algebraic"


def shear_ratio(model: EKTModel, nu) -> np.ndarray:
    """r(ν) = u′/T^½ of the local energy balance s u′ = Γ (eq. 43, d = 1).

    EKT: f2 r² = f3/L with L = f0 r ⇒ r = (f3/(f2 f0))^{1/3}; classic KT (L = 1): r = (f3/f2)^½.
    With a floor L ≥ L_floor the floor branch r = (f3/(f2 L_floor))^½ applies where f0 r < L_floor.
    """
    f = model.functions(nu)
    if model.correlation:
        r = np.cbrt(f["f3"] / (f["f2"] * f["f0"]))
        if model.L_floor is not None:
            r_floor = np.sqrt(f["f3"] / (f["f2"] * model.L_floor))
            r = np.where(f["f0"] * r >= model.L_floor, r, r_floor)
        return r
    L = 1.0 if model.L_floor is None else max(1.0, model.L_floor)
    return np.sqrt(f["f3"] / (f["f2"] * L))


def stress_ratio_full(model: EKTModel, nu) -> np.ndarray:
    """s/p = (f2/f1) r(ν) of the algebraic approximation with the full functions of Table 1."""
    f = model.functions(nu)
    return f["f2"] / f["f1"] * shear_ratio(model, nu)


def _dense_JF(en: float) -> tuple[float, float]:
    """J and F of Table 1 keeping only terms ∝ G (dense limit): used by eqs. 44–45."""
    J = (1 + en) / 2 + (math.pi / 4) * (1 + en) * (3 * en - 1) / (13 - en)
    return J, (1 + en) / 2


def stress_ratio_dense(model: EKTModel, nu) -> np.ndarray:
    """Eq. 44: s/p = [6(1−ε²)J/(5πF²)]^½ [26(1−ε)/15 (ν−0.49)/(ν_c−ν) + 1]^{−½}."""
    nu = c.check_nu(nu, model.nu_c)
    J, F = _dense_JF(model.en)
    eps = model.eps
    a = 6 * (1 - eps**2) * J / (5 * math.pi * F**2)
    return np.sqrt(a) / np.sqrt(26 * (1 - eps) / 15 * np.maximum(nu - c.NU_CORR, 0) / (model.nu_c - nu) + 1)


def nu_eq45(model: EKTModel) -> float | None:
    """ν(θ) by eq. 45 (dense limit); None when no root lies in [0.49, ν_c) (θ too steep).

    ν = [b 0.49 + a ν_c/tan²θ − ν_c] / [b + a/tan²θ − 1], a = 6(1−ε²)J/(5πF²), b = 26(1−ε)/15.
    Eq. 44 is valid only for ν ≥ 0.49 (below, f0's bracket is 1 and s/p does not depend on ν).
    """
    J, F = _dense_JF(model.en)
    eps, nu_c = model.eps, model.nu_c
    a = 6 * (1 - eps**2) * J / (5 * math.pi * F**2)
    b = 26 * (1 - eps) / 15
    t2 = math.tan(model.theta) ** 2
    den = b + a / t2 - 1
    if den == 0:
        return None
    nu = (b * c.NU_CORR + a * nu_c / t2 - nu_c) / den
    return float(nu) if c.NU_CORR <= nu < nu_c else None


def nu_full(model: EKTModel, n_scan: int = 400) -> float | None:
    """ν solving (f2/f1) r(ν) = tan θ on (0, ν_c), densest root; None if there is none."""
    nu_c = model.nu_c
    # dilute nodes up to the correlated regime (or ν_c, if that lies below it), dense nodes crowding
    # geometrically towards ν_c (at least 1e-6 wide: for ν_c <= 0.49 the regime is empty)
    dilute = np.linspace(1e-4, min(c.NU_CORR, nu_c), n_scan // 2)
    dense = nu_c - np.geomspace(max(nu_c - c.NU_CORR, 1e-6), 1e-9, n_scan // 2)
    grid = np.concatenate([dilute, dense])
    grid = np.unique(grid[(grid > 0) & (grid < nu_c)])
    g = stress_ratio_full(model, grid) - math.tan(model.theta)
    sign_change = np.nonzero(np.sign(g[:-1]) * np.sign(g[1:]) <= 0)[0]
    if sign_change.size == 0:
        return None
    i = sign_change[-1]
    f = lambda x: float(stress_ratio_full(model, x)) - math.tan(model.theta)  # noqa: E731
    if g[i] == 0:
        return float(grid[i])
    return float(brentq(f, grid[i], grid[i + 1], xtol=1e-14, rtol=1e-13))


def profile(model: EKTModel, nu: float, n_points: int = 201) -> dict[str, np.ndarray]:
    """Profiles z, ν, s, u, Q, T, p of eqs. 46–50 for uniform ``nu`` (base z_b to h = z_b + M/ν)."""
    nu = float(c.check_nu(nu, model.nu_c))
    th = model.theta
    H = model.holdup / nu
    h = model.z_b + H
    z = np.linspace(model.z_b, h, n_points)
    depth = np.clip(h - z, 0.0, None)
    kw = model.wall_coeff / 2.0  # μ_w/l_y (0 without sidewalls)
    Fv, Gv, Jv = float(c.F(nu, model.en, model.nu_c)), float(c.G(nu, model.nu_c)), float(c.J(nu, model.en, model.nu_c))
    p = nu * depth * math.cos(th)
    s = nu * depth * math.sin(th) - kw * nu * depth**2 * math.cos(th)
    T = depth * math.cos(th) / (4 * Fv * Gv)
    T_b = float(T[0])
    u_b = boundary.base_slip(model, nu, float(s[0]), T_b)
    pref = math.sqrt(25 * math.pi * Fv * math.cos(th) / (16 * Gv * Jv**2))
    u = u_b + pref * (
        (2 / 3) * math.tan(th) * (H**1.5 - depth**1.5) - (2 / 5) * kw * (H**2.5 - depth**2.5)
    )
    f4 = float(c.f4(nu, model.en, model.nu_c))
    Q = f4 * np.sqrt(T) * math.cos(th) / (4 * Fv * Gv)  # −f4 T^½ T′ with T′ = −cos θ/(4FG)
    return {"z": z, "nu": np.full_like(z, nu), "s": s, "u": u, "Q": Q, "T": T, "p": p}


def theta_max(model: EKTModel) -> dict[str, float | str]:
    """Largest θ (degrees) with a root of the dense s/p relation: eq. 44 at ν = 0.49, closed form.

    Eq. 44 decreases with ν on [0.49, ν_c), so its largest value, at the edge of its validity
    ν = 0.49, bounds tan θ. Returns ``theta_max`` and ``limit``.

    >>> round(theta_max(EKTModel(en=0.7, theta_deg=20.0))["theta_max"], 2)
    31.35
    """
    sp_max = float(stress_ratio_dense(model, c.NU_CORR))
    return {"theta_max": math.degrees(math.atan(sp_max)), "limit": "nu -> 0.49 (edge of eq. 44's validity)"}


def solve(
    model: EKTModel, inversion: Literal["dense", "full"] = "dense", n_points: int = 201
) -> SolveResult:
    """Algebraic route: ν(θ) then profiles; "no_steady_state" when s/p = tan θ has no root."""
    t0 = time.perf_counter()
    if inversion not in ("dense", "full"):
        raise ValueError(f"inversion must be 'dense' or 'full'; got {inversion!r}")
    if not (3 <= n_points <= 10**6):
        raise ValueError(f"n_points must satisfy 3 <= n_points <= 1e6; got {n_points!r}")
    nu = nu_eq45(model) if inversion == "dense" else nu_full(model)
    extra = {"inversion": inversion, "nu_eq45": nu_eq45(model), "nu_full": nu_full(model)}
    if nu is None:
        sp_max = float(np.max(stress_ratio_full(model, np.linspace(1e-3, model.nu_c - 1e-6, 2000))))
        msg = (
            f"s/p = tan(theta) = {math.tan(model.theta):.4f} has no root in (0, nu_c) "
            f"({inversion} relation; max s/p on the full relation = {sp_max:.4f}): "
            "no steady uniform flow, the flow accelerates"
        )
        extra["reason"] = "no_root"  # the machine-readable label of this verdict
        return SolveResult("no_steady_state", msg, ROUTE, model.to_dict(), {}, extra, time.perf_counter() - t0)
    prof = profile(model, nu, n_points)
    extra.update(nu=nu, thickness=float(prof["z"][-1] - model.z_b), Q_b=float(prof["Q"][0]))
    msg = f"uniform nu = {nu:.5f} from the {inversion} s/p = tan(theta) relation"
    return SolveResult("ok", msg, ROUTE, model.to_dict(), prof, extra, time.perf_counter() - t0)
