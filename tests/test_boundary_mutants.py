"""The boundary conditions (continuum/boundary.py) where tests/test_boundary.py and
tests/test_richman_oracle.py do not look: the scaled residuals away from zero, the model
parameters that must reach each formula (ν_c, ``top_nuT``, ``top_shear_scale``), an arrested top,
and the validation of a DEM-measured top with its messages.

Oracles: eqs. 36–40 re-typed from ``shared/reference/ekt_equations.md`` (with the constitutive
functions G, J, F, f0, f1, f2 as inputs, checked against their printed values in
tests/test_constitutive*.py), the residual scalings the module docstrings state, and ψ from its
definition sin ψ = (d + l)/(2d). Units d = ρ_p = g = 1.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from continuum import boundary
from continuum import constitutive as c
from continuum.model import EKTModel

# the same closed forms evaluated in double precision on both sides: rounding only
REL = 1e-12


def sin_cos_psi(edge_gap: float) -> tuple[float, float]:
    s = (1.0 + edge_gap) / 2.0  # sin ψ = (d + l)/(2d)
    return s, math.sqrt(1.0 - s * s)


def eq40(model: EKTModel, nu_b, s_b, u_b, T_b):
    """Q_b = s_b u_b − (2/π)^½ p_b T_b^½ (1/L_b)(1−ε) 2(1−cos ψ)/sin²ψ, L_b = f0 s_b/(f2 T_b)."""
    nc = model.nu_c
    p_b = float(c.f1(nu_b, model.en, nc)) * T_b
    L_b = float(c.f0(nu_b, model.en, model.eps, nc, model.nu_f)) * s_b / (float(c.f2(nu_b, model.en, nc)) * T_b)
    sp, cp = sin_cos_psi(model.edge_gap)
    return s_b * u_b - math.sqrt(2 / math.pi) * p_b * math.sqrt(T_b) / L_b * (1 - model.eps) * 2 * (1 - cp) / sp**2


def eq39_ratio(model: EKTModel, nu_b):
    """u_b/(T_b^½ s_b/p_b) of eq. 39 with P = 1/(3√2 J_b) (printed)."""
    nc = model.nu_c
    G_b, J_b, F_b = float(c.G(nu_b, nc)), float(c.J(nu_b, model.en, nc)), float(c.F(nu_b, model.en, nc))
    B = math.pi * (1 + 5 / (8 * G_b)) / (12 * math.sqrt(2))
    sp, cp = sin_cos_psi(model.edge_gap)
    G_psi = 2 * (1 - cp) / sp**2 - cp
    P = 1 / (3 * math.sqrt(2) * J_b)
    return math.sqrt(math.pi / 2) * (P * (2**1.5 * J_b - 5 * F_b * (1 + B) * sp**2) / G_psi
                                     + 5 * F_b / (math.sqrt(2) * J_b))


# ------------------------------------------------------------------ base residuals away from zero
@settings(max_examples=60, deadline=None)
@given(en=st.floats(0.3, 0.95), nu_b=st.floats(0.3, 0.58), T_b=st.floats(1e-3, 1.0), s_b=st.floats(0.05, 5.0),
       u_b=st.floats(0.0, 3.0), dQ=st.floats(-0.5, 0.5), du=st.floats(-0.5, 0.5))
def test_base_residuals_have_the_documented_scales(en, nu_b, T_b, s_b, u_b, dQ, du):
    """(u_b − u_b*)/(|u_b*| + T_b^½) and (Q_b − Q_b*)/(|s_b u_b| + |Q_b*| + 1e-3), with u_b* of
    eq. 39 and Q_b* of eq. 40 written out (base_residuals docstring)."""
    m = EKTModel(en=en, theta_deg=26.0)
    Q_star = eq40(m, nu_b, s_b, u_b, T_b)
    u_star = eq39_ratio(m, nu_b) * math.sqrt(T_b) * s_b / (float(c.f1(nu_b, en)) * T_b)
    r_u, r_q = boundary.base_residuals(m, nu_b, s_b, u_b, Q_star + dQ, T_b)
    # Q_b* is a difference of two terms, so its rounding is relative to their magnitudes (scale):
    # the numerator Q_b - Q_b* carries an absolute error < 1e-12 scale (~1e4 ulps), divided by
    # the residual's denominator D
    scale = abs(s_b * u_b) + abs(Q_star - s_b * u_b)
    D = abs(s_b * u_b) + abs(Q_star) + 1e-3
    assert r_q == pytest.approx(dQ / D, rel=1e-9, abs=1e-12 * scale / D)
    assert r_u == pytest.approx((u_b - u_star) / (abs(u_star) + math.sqrt(T_b)), rel=1e-9, abs=1e-12)
    r_u2, _ = boundary.base_residuals(m, nu_b, s_b, u_star + du, Q_star, T_b)
    assert r_u2 == pytest.approx(du / (abs(u_star) + math.sqrt(T_b)), rel=1e-9, abs=1e-12)


def test_an_arrested_base_keeps_the_flux_scale_finite():
    """s_b u_b = 0 (u_b = 0) and a cold base (T_b = 1e-4, Q_b* = −dissipation ~ 1e-8): the
    flux residual is scaled by |Q_b*| + 1e-3, i.e. by ~1e-3, as documented."""
    m = EKTModel(en=0.7, theta_deg=26.0)
    nu_b, s_b, T_b = 0.5, 2.0, 1e-4
    Q_star = eq40(m, nu_b, s_b, 0.0, T_b)
    assert 0 < -Q_star < 1e-6
    _, r_q = boundary.base_residuals(m, nu_b, s_b, 0.0, 2e-4, T_b)
    assert r_q == pytest.approx((2e-4 - Q_star) / (abs(Q_star) + 1e-3), rel=1e-9)


def test_the_base_takes_the_models_nu_c():
    """Eq. 39's G_b, J_b, F_b and eq. 40's f0, f1, f2 at the model's ν_c (0.62 here, not the
    default 0.59)."""
    m = EKTModel(en=0.6, theta_deg=26.0, nu_c=0.62)
    for nu_b in (0.45, 0.55, 0.6):  # 0.6 lies above the default ν_c
        assert boundary.slip_ratio(m, nu_b) == pytest.approx(eq39_ratio(m, nu_b), rel=REL)
        assert boundary.base_flux(m, nu_b, 3.0, 1.5, 0.2) == pytest.approx(eq40(m, nu_b, 3.0, 1.5, 0.2), rel=1e-11)
    # the two ν_c give different slips at ν_b = 0.5 (so the check above is not vacuous)
    assert abs(eq39_ratio(m, 0.5) / eq39_ratio(EKTModel(en=0.6, theta_deg=26.0), 0.5) - 1) > 1e-3


# ------------------------------------------------------------------ top parameters
EQ36 = {"printed": lambda th, k: k, "full_pressure": lambda th, k: k, "printed_cos": lambda th, k: k * math.cos(th),
        "mfp_ballistic": lambda th, k: 1.0 / (6.0 * math.sqrt(2.0))}


@pytest.mark.parametrize("top", sorted(EQ36))
def test_the_printed_constant_of_eq_36_reaches_every_closure(top):
    """c of each closure at the default 0.039 and at the model's ``top_nuT`` (0.05 here), times
    ``top_scale``; mfp_ballistic ignores the printed value (module docstring)."""
    th = math.radians(27.0)
    assert boundary.TOP_CLOSURES[top].constant(th) == pytest.approx(EQ36[top](th, 0.039), rel=REL)
    m = EKTModel(en=0.7, theta_deg=27.0, top=top, top_nuT=0.05, top_scale=2.0)
    assert boundary.top_pressure_target(m) == pytest.approx(2.0 * EQ36[top](th, 0.05), rel=REL)


def test_a_measured_shear_is_scaled_by_the_diagnostic_factor():
    m = EKTModel(en=0.7, theta_deg=26.0, top="measured", top_measured={"p_t": 0.05, "s_t": 0.03},
                 top_shear_scale=2.0)
    assert boundary.top_shear(m, 0.05) == pytest.approx(0.06, rel=REL)
    # and the shear residual is taken against it: (s_t − 0.06)/0.06
    T_t = 0.05 / float(c.f1(0.3, 0.7))
    assert boundary.top_residuals(m, 0.3, T_t, 0.09, -0.05 * math.sqrt(T_t) * math.tan(m.theta) ** 2)[1] == \
        pytest.approx(0.5, rel=1e-12)


def test_an_arrested_top_has_an_infinite_pressure_residual():
    """T_t = 0 with a measured top flux: the fixed pressure f1(ν_t) T_t is 0, ln(P/c) = −∞ is
    reported as the documented +inf (no log of 0), while the shear and flux residuals stay finite:
    (s_t − p_t tan θ)/(p_t tan θ) and (Q_t − Q_t,meas)/|Q_t,meas| (the c T_t^½ term vanishes)."""
    m = EKTModel(en=0.7, theta_deg=26.0, top="measured", top_measured={"p_t": 0.05, "Q_t": -0.01})
    tan = math.tan(m.theta)
    r_p, r_s, r_q = boundary.top_residuals(m, 0.3, 0.0, 0.04, -0.02)
    assert r_p == math.inf
    assert r_s == pytest.approx((0.04 - 0.05 * tan) / (0.05 * tan), rel=REL)
    assert r_q == pytest.approx(-1.0, rel=REL)  # (−0.02 + 0.01)/0.01


# ------------------------------------------------------------------ validation of a measured top
def measured(tm):
    return EKTModel(en=0.7, theta_deg=26.0, top="measured", top_measured=tm)


def test_unmeasured_optional_values_may_be_none():
    """None means "not measured": s_t and Q_t then follow eqs. 37–38 with p_t, and p_t may come
    from ν_t, T_t (p_t = f1(ν_t) T_t)."""
    m = measured({"p_t": 0.05, "s_t": None, "Q_t": None, "nu_t": None, "T_t": None, "z_t": None})
    tan = math.tan(m.theta)
    assert boundary.top_shear(m, 0.05) == pytest.approx(0.05 * tan, rel=REL)
    assert boundary.top_flux(m, 0.05, 0.3) == pytest.approx(-0.05 * math.sqrt(0.3) * tan**2, rel=REL)
    m = measured({"p_t": None, "nu_t": 0.3, "T_t": 0.2})
    assert boundary.top_pressure_target(m) == pytest.approx(float(c.f1(0.3, 0.7)) * 0.2, rel=REL)
    measured({"p_t": 0.05, "nu_t": 0.63})  # 0 < ν_t < 0.64: in range


@pytest.mark.parametrize("tm,message", [
    (None, r"top='measured' needs top_measured, a dict with p_t \(or nu_t and T_t\), optional s_t, Q_t, z_t"),
    ({"nu_t": 0.3}, r"top_measured needs p_t, or both nu_t and T_t"),
    ({"T_t": 0.3, "s_t": 0.01}, r"top_measured needs p_t, or both nu_t and T_t"),
    ({"p_t": math.inf}, r"top_measured\['p_t'\] must be a finite number; got inf"),
    ({"p_t": 0.05, "Q_t": math.nan}, r"top_measured\['Q_t'\] must be a finite number; got nan"),
    ({"p_t": "0.05"}, r"top_measured\['p_t'\] must be a finite number; got '0.05'"),
    ({"p_t": 0.0}, r"top_measured\['p_t'\] must be > 0; got 0.0"),
    ({"nu_t": 0.3, "T_t": -0.1}, r"top_measured\['T_t'\] must be > 0; got -0.1"),
    ({"nu_t": 0.3, "T_t": 0.0}, r"top_measured\['T_t'\] must be > 0; got 0.0"),
    ({"p_t": 0.05, "s_t": -0.02}, r"top_measured\['s_t'\] must be > 0; got -0.02"),
    ({"p_t": 0.05, "s_t": 0}, r"top_measured\['s_t'\] must be > 0; got 0"),
    ({"p_t": 0.05, "nu_t": 0.0}, r"top_measured\['nu_t'\] must satisfy 0 < nu_t < 0.64; got 0.0"),
    ({"p_t": 0.05, "nu_t": 0.64}, r"top_measured\['nu_t'\] must satisfy 0 < nu_t < 0.64; got 0.64"),
    ({"nu_t": 1.0, "T_t": 0.2}, r"top_measured\['nu_t'\] must satisfy 0 < nu_t < 0.64; got 1.0"),
    ({"nu_t": -0.1, "T_t": 0.2}, r"top_measured\['nu_t'\] must satisfy 0 < nu_t < 0.64; got -0.1"),
])
def test_a_bad_measured_top_is_refused_with_its_message(tm, message):
    with pytest.raises(ValueError, match="^" + message + "$"):
        measured(tm)
