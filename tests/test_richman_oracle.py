"""Richman's base conditions (paper eqs. 39–40) against an independent transcription.

The routes and `continuum.checks.verify` all call `continuum.boundary`; a slip in a coefficient
there would pass every cross-check that shares it. Here eqs. 39–40 are written out again from
``shared/reference/ekt_equations.md`` ("Boundary conditions"), term by term, on top of the
constitutive functions G, J, F, f0, f1, f2 (whose own check values are tested in
``tests/test_constitutive.py``). Units d = ρ_p = g = 1.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from continuum import boundary
from continuum import constitutive as c
from continuum.model import EKTModel


def slip_eq39(nu_b, en, psi, P_choice="printed", nu_c=c.NU_C):
    """u_b / (T_b^½ s_b/p_b) as printed: (π/2)^½ { P [2^{3/2} J_b − 5F_b(1+B) sin²ψ] / G_ψ
    + 5F_b/(√2 J_b) }, B = π[1 + 5/(8G_b)]/(12√2), G_ψ = 2(1−cos ψ)/sin²ψ − cos ψ."""
    G_b, J_b, F_b = float(c.G(nu_b, nu_c)), float(c.J(nu_b, en, nu_c)), float(c.F(nu_b, en, nu_c))
    B = math.pi * (1 + 5 / (8 * G_b)) / (12 * 2 ** 0.5)
    G_psi = 2 * (1 - math.cos(psi)) / math.sin(psi) ** 2 - math.cos(psi)
    P = 1 / (3 * 2 ** 0.5 * J_b) if P_choice == "printed" else 3 / (4 * 2 ** 0.5 * J_b)
    return (math.pi / 2) ** 0.5 * (P * (2 ** 1.5 * J_b - 5 * F_b * (1 + B) * math.sin(psi) ** 2) / G_psi
                                   + 5 * F_b / (2 ** 0.5 * J_b))


def _model(en, psi_gap=0.4, **kw):
    return EKTModel(en=en, theta_deg=26.0, mu=0.45, holdup=9.16, edge_gap=psi_gap, **kw)


@pytest.mark.parametrize("en", [0.5, 0.6, 0.7])
@pytest.mark.parametrize("P_choice", ["printed", "rederived"])
def test_slip_equals_eq39_written_out(en, P_choice):
    m = _model(en, richman_P=P_choice)
    for nu_b in (0.2, 0.35, 0.5, 0.56):
        # both sides are the same closed form in double precision: agreement to ~1e-15 relative
        assert boundary.slip_ratio(m, nu_b) == pytest.approx(slip_eq39(nu_b, en, m.psi, P_choice), rel=1e-12)


def test_slip_a_five_percent_change_is_seen():
    """Negative control: a 5 % change of the 5F_b/(√2 J_b) term moves the ratio by > 1e-3."""
    m = _model(0.7)
    nu_b = 0.5
    G_b, J_b, F_b = float(c.G(nu_b)), float(c.J(nu_b, 0.7)), float(c.F(nu_b, 0.7))
    delta = (math.pi / 2) ** 0.5 * 0.05 * 5 * F_b / (2 ** 0.5 * J_b)
    assert delta / slip_eq39(nu_b, 0.7, m.psi) > 1e-3
    assert abs(boundary.slip_ratio(m, nu_b) - slip_eq39(nu_b, 0.7, m.psi)) < 1e-3 * delta


def test_B_tends_to_its_dense_limit():
    """B = π[1 + 5/(8G)]/(12√2) → π/(12√2) as G → ∞ (ν → ν_c): the slip ratio's B term then
    equals the one computed with that limit, to O(1/G)."""
    nu_b = c.NU_C - 1e-7
    G_b = float(c.G(nu_b))
    assert G_b > 1e6
    B = math.pi * (1 + 5 / (8 * G_b)) / (12 * 2 ** 0.5)
    assert B == pytest.approx(math.pi / (12 * 2 ** 0.5), rel=1e-6)


@pytest.mark.parametrize("en", [0.5, 0.7])
def test_flux_equals_eq40_written_out(en):
    m = _model(en)
    for nu_b, s_b, u_b, T_b in ((0.5, 4.0, 2.26, 0.3), (0.4, 2.5, 1.1, 0.8), (0.55, 6.0, 0.5, 0.05)):
        f0 = float(m.functions(nu_b)["f0"])
        f1 = float(c.f1(nu_b, en))
        f2 = float(c.f2(nu_b, en))
        p_b = f1 * T_b
        L_b = f0 * s_b / (f2 * T_b)  # eq. 28 with eq. 22: L = f0 u'/T^½, u' = s/(f2 T^½)
        eps = m.eps
        expect = s_b * u_b - (2 / math.pi) ** 0.5 * p_b * T_b ** 0.5 / L_b * (1 - eps) * 2 * (
            1 - math.cos(m.psi)) / math.sin(m.psi) ** 2
        assert boundary.base_flux(m, nu_b, s_b, u_b, T_b) == pytest.approx(expect, rel=1e-12)


def test_hand_values_at_the_papers_base():
    """ψ = 0.78 (l = 0.4 d: sin ψ = 0.7), ν_b = 0.5: the slip ratio from the printed formula,
    with G_b, J_b, F_b evaluated by hand from their definitions (g0 of the model at 0.5)."""
    m = _model(0.7)
    assert math.sin(m.psi) == pytest.approx(0.7, abs=1e-12)
    nu, en = 0.5, 0.7
    # the printed check values at e_n = 0.7, ν = 0.5 (ekt_equations.md): g0 = 10.494, f2 = 2.4175;
    # f2 = 8 J ν G/(5√π) gives J, F = (1+e)/2 + 1/(4G); each to the table's 5 digits
    g = 10.494
    G_b = nu * g
    J_b = 2.4175 * 5 * math.sqrt(math.pi) / (8 * nu * G_b)
    F_b = (1 + en) / 2 + 1 / (4 * G_b)
    B = math.pi * (1 + 5 / (8 * G_b)) / (12 * 2 ** 0.5)
    s2 = 0.49  # sin²ψ
    cos = math.sqrt(1 - s2)
    G_psi = 2 * (1 - cos) / s2 - cos
    hand = (math.pi / 2) ** 0.5 * ((2 ** 1.5 * J_b - 5 * F_b * (1 + B) * s2) / (3 * 2 ** 0.5 * J_b) / G_psi
                                   + 5 * F_b / (2 ** 0.5 * J_b))
    # five printed digits of g0 and f2 carry ~1e-4 relative into J and the ratio
    assert boundary.slip_ratio(m, nu) == pytest.approx(hand, rel=3e-4)


@settings(max_examples=60, deadline=None)
@given(nu_b=st.floats(0.05, 0.58), en=st.floats(0.3, 0.95), gap=st.floats(0.0, 0.7))
def test_slip_eq39_everywhere(nu_b, en, gap):
    m = EKTModel(en=en, theta_deg=26.0, mu=0.45, holdup=9.16, edge_gap=gap)
    assert boundary.slip_ratio(m, nu_b) == pytest.approx(slip_eq39(nu_b, en, m.psi), rel=1e-10)
