"""Boundary conditions of steady EKT chute flow, eqs. 36–42: the ONE home of every top and base
condition (units d = ρ_p = g = 1; stresses in ρ_p g d, fluxes in ρ_p (g d)^{3/2}).

Every route (BVP, FiPy relaxation, algebraic) and the independent checks take their boundary
physics from here, through the model's ``top`` closure and ``base`` choice; a new boundary
condition is one entry of `TOP_CLOSURES` (`continuum.top_closures`, the table this module applies)
or one branch of the base functions in this file.

Top (z = h, interface with the ballistic layer, Pasini & Jenkins; Jenkins & Hanes). A closure
fixes one pressure-like quantity P(ν_t, T_t) to a constant c (eq. 36 and its variants); every
closure keeps the momentum balance of the ballistic layer, s_t = p_t tan θ (eq. 37), and its
energy flux Q_t = −p_t T_t^½ tan²θ (eq. 38), with p_t = c:

- ``printed``        ν_t T_t = 0.039                      (eqs. 36–38 as printed)
- ``full_pressure``  f1(ν_t) T_t = 0.039                  (the full EKT pressure at the top)
- ``printed_cos``    ν_t T_t = 0.039 cos θ                (hypothesis for eq. 36's constant)
- ``mfp_ballistic``  ν_t T_t = 1/(6√2) ≈ 0.118            (hypothesis: mean free path
  d/(6√2 ν) equal to the ballistic height T/g)
- ``measured``       p_t = f1(ν_t) T_t, s_t and Q_t read from a DEM profile (``model.top_measured``)

The model's ``top_scale`` multiplies c (a variant); ``top_shear_scale`` multiplies s_t alone — a
*diagnostic* that breaks s_t = p_t tan θ, used to locate where a branch of solutions ends.

Base (z = z_b): ``richman`` — Richman's bumpy base, slip (eq. 39) and energy flux (eq. 40) — or
``measured`` — u_b and Q_b imposed (the paper's Fig. 8).

>>> from continuum.model import EKTModel
>>> m = EKTModel(en=0.7, theta_deg=26.0, top="full_pressure")
>>> p_t = top_pressure_target(m)
>>> p_t, round(top_shear(m, p_t) / p_t, 6) == round(math.tan(m.theta), 6)
(0.039, True)
>>> T_t = p_t / TopClosure.f1(m, 0.2)          # ν_t = 0.2 meets f1(ν_t) T_t = 0.039
>>> [abs(r) < 1e-12 for r in top_residuals(m, 0.2, T_t, top_shear(m, p_t), top_flux(m, p_t, T_t))]
[True, True, True]
>>> sorted(TOP_CLOSURES)
['full_pressure', 'measured', 'mfp_ballistic', 'printed', 'printed_cos']
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Literal

import numpy as np

from . import constitutive as c
from .top_closures import TOP_CLOSURES, TOP_MEASURED_KEYS, TopClosure, check_top_measured  # noqa: F401 (applied here)

if TYPE_CHECKING:  # annotations only: boundary conditions read a model; the model never imports this module
    from .model import EKTModel


#: Floor on s_b where Richman's base flux needs L_b ∝ s_b (arrest, s_b → 0) and on s_t scales.
S_FLOOR = 1e-12


# ---------------------------------------------------------------- top closures (eqs. 36–38)
def closure(model: "EKTModel") -> TopClosure:
    """The model's top closure (``model.top``)."""
    return TOP_CLOSURES[model.top]


def top_pressure_target(model: "EKTModel") -> float:
    """c of the model's closure (eq. 36 or its variant) times ``top_scale``: the value of p_t.

    For the "nuT" closures p_t is ν_t T_t, for "f1T" f1(ν_t) T_t; for ``measured`` the DEM's p_t
    (or f1(ν_t) T_t of its ν_t, T_t).
    """
    if model.top == "measured":
        tm = model.top_measured
        p = tm.get("p_t")
        if p is None:
            p = TopClosure.f1(model, tm["nu_t"]) * tm["T_t"]
        return model.top_scale * float(p)
    return model.top_scale * closure(model).constant(model.theta, model.top_nuT)


def top_pressure(model: "EKTModel", nu_t: float, T_t: float) -> float:
    """The quantity the model's closure fixes, evaluated at (ν_t, T_t)."""
    return closure(model).pressure(nu_t, T_t, TopClosure.f1(model, nu_t))


def top_temperature(model: "EKTModel", nu_t: float) -> float:
    """T_t at which the model's closure holds for a given ν_t: c/ν_t ("nuT") or c/f1(ν_t) ("f1T")."""
    P_t = top_pressure_target(model)
    return P_t / nu_t if closure(model).kind == "nuT" else P_t / TopClosure.f1(model, nu_t)


def top_shear(model: "EKTModel", p_t: float) -> float:
    """s_t = p_t tan θ (eq. 37; momentum balance of the ballistic layer) times ``top_shear_scale``.

    ``measured`` with a measured s_t returns it (times ``top_shear_scale``).
    """
    if model.top == "measured" and model.top_measured.get("s_t") is not None:
        return float(model.top_measured["s_t"]) * model.top_shear_scale
    return p_t * math.tan(model.theta) * model.top_shear_scale


def top_flux(model: "EKTModel", p_t: float, T_t: float) -> float:
    """Q_t = −p_t T_t^½ tan²θ (eq. 38 with ν_t T_t → p_t); ``measured`` with Q_t returns it."""
    if model.top == "measured" and model.top_measured.get("Q_t") is not None:
        return float(model.top_measured["Q_t"])
    return -p_t * math.sqrt(T_t) * math.tan(model.theta) ** 2


def top_residuals(model: "EKTModel", nu_t: float, T_t: float, s_t: float, Q_t: float) -> tuple[float, float, float]:
    """Scaled residuals (pressure, shear, flux) of the model's top conditions at (ν_t, T_t, s_t, Q_t).

    Each is O(1) relative: ln(P/c) for the fixed quantity P, (s_t − s_t*)/s_t*, and
    (Q_t − Q_t*)/(|Q_t*| + c T_t^½). Used by the BVP (as BCs) and by `continuum.checks`.
    """
    P_t = top_pressure_target(model)
    P = top_pressure(model, nu_t, T_t)
    S = top_shear(model, P_t)
    Qs = top_flux(model, P_t, T_t)
    r_p = math.log(P / P_t) if P > 0 else math.inf
    return (r_p, (s_t - S) / max(abs(S), S_FLOOR), (Q_t - Qs) / (abs(Qs) + P_t * math.sqrt(T_t)))


# ---------------------------------------------------------------- base (eqs. 39–40 or measured)
def bumpiness_factor(psi: float) -> float:
    """2(1 − cos ψ)/sin²ψ, the geometric factor of eqs. 39–40."""
    return 2.0 * (1.0 - math.cos(psi)) / math.sin(psi) ** 2


def slip_ratio(model: "EKTModel", nu_b: float) -> float:
    """u_b/(T_b^½ s_b/p_b), the bracket of Richman's slip condition (eq. 39) at ν_b.

    With B = π[1 + 5/(8G_b)]/(12√2) and G_ψ = 2(1−cos ψ)/sin²ψ − cos ψ:
    (π/2)^½ {P [2^{3/2} J_b − 5F_b(1+B) sin²ψ]/G_ψ + 5F_b/(√2 J_b)},
    P = 1/(3√2 J_b) (printed) or 3/(4√2 J_b) (variant "rederived").
    """
    psi = model.psi
    Gb = float(c.G(nu_b, model.nu_c))
    Jb = float(c.J(nu_b, model.en, model.nu_c))
    Fb = float(c.F(nu_b, model.en, model.nu_c))
    B = math.pi * (1.0 + 5.0 / (8.0 * Gb)) / (12.0 * math.sqrt(2.0))
    G_psi = bumpiness_factor(psi) - math.cos(psi)
    P = 1.0 / (3.0 * math.sqrt(2.0) * Jb) if model.richman_P == "printed" else 3.0 / (4.0 * math.sqrt(2.0) * Jb)
    bracket = P * (2.0**1.5 * Jb - 5.0 * Fb * (1.0 + B) * math.sin(psi) ** 2) / G_psi + 5.0 * Fb / (math.sqrt(2.0) * Jb)
    return math.sqrt(math.pi / 2.0) * bracket


def base_slip(model: "EKTModel", nu_b: float, s_b: float, T_b: float) -> float:
    """Base slip velocity u_b: Richman (eq. 39, with p_b = f1(ν_b) T_b) or the measured value."""
    if model.base == "measured":
        return float(model.u_b_measured)
    p_b = float(model.f1(nu_b)) * T_b
    return slip_ratio(model, nu_b) * math.sqrt(T_b) * s_b / p_b


def base_flux(model: "EKTModel", nu_b: float, s_b: float, u_b: float, T_b: float) -> float:
    """Energy flux at the base: Richman (eq. 40) or the measured value.

    Eq. 40: Q_b = s_b u_b − (2/π)^½ p_b T_b^½ (1−ε) (2(1−cosψ)/sin²ψ) / L_b, with L_b the
    correlation length at the base, f0 s_b/(f2 T_b) (eq. 28 with eq. 22), or 1 in classic
    kinetic theory; floored by the model's ``L_floor``; s_b is floored by `S_FLOOR` (L_b > 0).
    """
    if model.base == "measured":
        return float(model.Q_b_measured)
    s_b = max(s_b, S_FLOOR)
    f = model.functions(nu_b)
    p_b = float(f["f1"]) * T_b
    du_dz = s_b / (float(f["f2"]) * math.sqrt(T_b))
    L_b = float(np.asarray(model.correlation_length(nu_b, du_dz, T_b)))
    return s_b * u_b - math.sqrt(2.0 / math.pi) * p_b * math.sqrt(T_b) / L_b * (1.0 - model.eps) * bumpiness_factor(model.psi)


def base_residuals(model: "EKTModel", nu_b: float, s_b: float, u_b: float, Q_b: float, T_b: float) -> tuple[float, float]:
    """Scaled residuals (slip, flux) of the model's base conditions at the base values.

    (u_b − u_b*)/(|u_b*| + T_b^½) and (Q_b − Q_b*)/(|s_b u_b| + |Q_b*| + 1e-3); the 1e-3 keeps
    the flux scale finite for an arrested base (s_b u_b → 0). Used by the BVP and the checks.
    """
    u_bc = base_slip(model, nu_b, max(s_b, S_FLOOR), T_b)
    Q_bc = base_flux(model, nu_b, s_b, u_b, T_b)
    return ((u_b - u_bc) / (abs(u_bc) + math.sqrt(T_b)), (Q_b - Q_bc) / (abs(s_b * u_b) + abs(Q_bc) + 1e-3))
