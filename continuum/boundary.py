"""Boundary conditions of steady EKT chute flow, eqs. 36–42 (units d = ρ_p = g = 1).

Shared by the BVP and relaxation routes so both impose the same physics.

Top (z = h, interface with the ballistic layer, Pasini & Jenkins; Jenkins & Hanes):
    ν_t T_t = 0.039 (eq. 36),  s_t = ν_t T_t tan θ (eq. 37),  Q_t = −ν_t T_t^{3/2} tan² θ (eq. 38),
each multiplied by the model's ``top_scale`` (1 as printed).

Base (z = z_b = 1.5, Richman's bumpy base): slip (eq. 39) and energy flux (eq. 40).
"""

from __future__ import annotations

import math

import numpy as np

from . import constitutive as c
from .model import EKTModel


def top_pressure(model: EKTModel) -> float:
    """p_t ≈ ν_t T_t of the ballistic layer (eq. 36, dilute-limit pressure), times top_scale."""
    return model.top_scale * model.top_nuT


def top_shear(model: EKTModel) -> float:
    """s_t = ν_t T_t tan θ (eq. 37)."""
    return top_pressure(model) * math.tan(model.theta)


def top_flux(model: EKTModel, T_t: float) -> float:
    """Q_t = −ν_t T_t^{3/2} tan²θ = −(ν_t T_t) T_t^½ tan²θ (eq. 38)."""
    return -top_pressure(model) * math.sqrt(T_t) * math.tan(model.theta) ** 2


def bumpiness_factor(psi: float) -> float:
    """2(1 − cos ψ)/sin²ψ, the geometric factor of eqs. 39–40."""
    return 2.0 * (1.0 - math.cos(psi)) / math.sin(psi) ** 2


def slip_ratio(model: EKTModel, nu_b: float) -> float:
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


def base_slip(model: EKTModel, nu_b: float, s_b: float, T_b: float) -> float:
    """Slip velocity u_b of Richman's condition (eq. 39), with p_b = f1(ν_b) T_b."""
    p_b = float(c.f1(nu_b, model.en, model.nu_c)) * T_b
    return slip_ratio(model, nu_b) * math.sqrt(T_b) * s_b / p_b


def base_flux(model: EKTModel, nu_b: float, s_b: float, u_b: float, T_b: float) -> float:
    """Energy flux at the base (eq. 40): Q_b = s_b u_b − (2/π)^½ p_b T_b^½ (1−ε) (2(1−cosψ)/sin²ψ) / L_b.

    L_b is the correlation length at the base, f0 s_b/(f2 T_b) (eq. 28 with eq. 22), or 1 in
    classic kinetic theory; floored by the model's ``L_floor``.
    """
    f = model.functions(nu_b)
    p_b = float(f["f1"]) * T_b
    du_dz = s_b / (float(f["f2"]) * math.sqrt(T_b))
    L_b = float(np.asarray(model.correlation_length(nu_b, du_dz, T_b)))
    return s_b * u_b - math.sqrt(2.0 / math.pi) * p_b * math.sqrt(T_b) / L_b * (1.0 - model.eps) * bumpiness_factor(model.psi)
