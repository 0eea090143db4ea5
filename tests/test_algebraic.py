"""The incompressible, algebraic approximation (eqs. 43–50), checked against the reference."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from continuum import algebraic, boundary
from continuum import constitutive as c
from continuum.model import M_PERIODIC, M_SIDEWALLS, EKTModel

# Eq. 45 check values of ../shared/reference/ekt_equations.md (dense limit, ν_c in the bracket).
EQ45 = {
    (0.5, 24): 0.5452, (0.5, 26): 0.5369, (0.5, 28): 0.5278,
    (0.6, 24): 0.5441, (0.6, 26): 0.5349, (0.6, 28): 0.5245,
    (0.7, 24): 0.5415, (0.7, 26): 0.5305, (0.7, 28): 0.5176,
}


@pytest.mark.parametrize("en,theta", sorted(EQ45))
def test_eq45_check_values(en, theta):
    nu = algebraic.nu_eq45(EKTModel(en=en, theta_deg=theta))
    assert nu == pytest.approx(EQ45[en, theta], abs=5e-5)  # table printed to 4 decimals


@pytest.mark.parametrize("en,theta", sorted(EQ45))
def test_eq45_inverts_eq44(en, theta):
    m = EKTModel(en=en, theta_deg=theta)
    nu = algebraic.nu_eq45(m)
    assert float(algebraic.stress_ratio_dense(m, nu)) == pytest.approx(math.tan(m.theta), rel=1e-12)


def test_dense_limit_of_full_relation_uses_nu_c_variant():
    # With ν_f = ν_c and the full J, F replaced by their dense limits, eq. 44 is the G → ∞ limit of
    # (f2/f1)(f3/(f2 f0))^{1/3}: check that the two agree ever better as ν → ν_c.
    m = EKTModel(en=0.7, theta_deg=26, nu_f=0.59)
    errs = [abs(float(algebraic.stress_ratio_full(m, nu) / algebraic.stress_ratio_dense(m, nu)) - 1)
            for nu in (0.55, 0.58, 0.589)]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 0.02


@pytest.mark.parametrize("en,theta", [(0.5, 24), (0.7, 28), (0.6, 26)])
def test_full_inversion_root(en, theta):
    m = EKTModel(en=en, theta_deg=theta)
    nu = algebraic.nu_full(m)
    assert 0 < nu < m.nu_c
    assert float(algebraic.stress_ratio_full(m, nu)) == pytest.approx(math.tan(m.theta), rel=1e-10)


@pytest.mark.parametrize("sidewalls", [False, True])
@pytest.mark.parametrize("inversion", ["dense", "full"])
def test_profiles_satisfy_constitutive_relations_and_balances(sidewalls, inversion):
    m = EKTModel(en=0.6, theta_deg=26, sidewalls=sidewalls, holdup=M_SIDEWALLS if sidewalls else M_PERIODIC)
    r = algebraic.solve(m, inversion=inversion, n_points=2001)
    assert r.status == "ok"
    pr = r.profile
    z, nu, T, p, s, u = (pr[k] for k in ("z", "nu", "T", "p", "s", "u"))
    f1 = c.f1(nu[0], m.en)
    assert np.allclose(p, f1 * T, rtol=1e-12, atol=1e-14)  # eq. 21
    # Mass hold-up: ∫ν dz over the flow (trapezoid is exact for uniform ν).
    assert np.trapezoid(nu, z) == pytest.approx(m.holdup, rel=1e-12)
    # Normal balance p′ = −ν cos θ (eq. 18) and shear balance s′ = −ν sin θ + 2(μ_w/l_y)p (eq. 19):
    # p and s are polynomials of degree ≤ 2 in z, so central differences are exact to rounding.
    dz = np.diff(z)
    assert np.allclose(np.diff(p) / dz, -nu[0] * math.cos(m.theta), rtol=1e-8)
    zm = 0.5 * (z[1:] + z[:-1])
    pm = 0.5 * (p[1:] + p[:-1])
    assert np.allclose(np.diff(s) / dz, -nu[0] * math.sin(m.theta) + m.wall_coeff * pm, rtol=1e-8, atol=1e-10)
    # Shear stress law s = f2 T^½ u′ (eq. 22), with u′ from differentiating u numerically:
    # midpoint differences on 2001 points are accurate to O(dz²·u‴) ≈ 1e-4 relative away from
    # the free surface, where u′ ∝ (h−z)^½ is singular in its derivative.
    f2 = c.f2(nu[0], m.en)
    core = (z - z[0]) < 0.8 * (z[-1] - z[0])
    du = np.diff(u) / dz
    s_mid = f2 * np.sqrt(0.5 * (T[1:] + T[:-1])) * du
    sel = core[1:]
    assert np.allclose(s_mid[sel], 0.5 * (s[1:] + s[:-1])[sel], rtol=2e-3)
    # Base slip is Richman's eq. 39 at the base values.
    assert u[0] == pytest.approx(boundary.base_slip(m, nu[0], s[0], T[0]), rel=1e-12)
    assert T[-1] == pytest.approx(0.0, abs=1e-12) and p[-1] == pytest.approx(0.0, abs=1e-12)


def test_algebraic_local_energy_balance():
    # Eq. 43: production s u′ equals dissipation f3 T^{3/2}/L with L = f0 u′/T^½ (d = 1).
    m = EKTModel(en=0.5, theta_deg=24)
    nu = algebraic.nu_full(m)
    T = 0.3
    r = float(algebraic.shear_ratio(m, nu))
    du = r * math.sqrt(T)
    f = m.functions(nu)
    s = float(f["f2"]) * math.sqrt(T) * du
    L = float(m.correlation_length(nu, du, T))
    assert s * du == pytest.approx(float(f["f3"]) * T**1.5 / L, rel=1e-12)


def test_sidewalls_slow_the_flow():
    a = algebraic.solve(EKTModel(en=0.5, theta_deg=26, holdup=M_SIDEWALLS)).summary()
    b = algebraic.solve(EKTModel(en=0.5, theta_deg=26, holdup=M_SIDEWALLS, sidewalls=True)).summary()
    assert b["u_top"] < a["u_top"] and b["s_b"] < a["s_b"]


def test_no_root_is_a_clean_no_steady_state():
    r = algebraic.solve(EKTModel(en=0.7, theta_deg=45))
    assert r.status == "no_steady_state" and "no root" in r.message
    s = r.summary()
    assert s["h"] is None and s["status"] == "no_steady_state"
    r = algebraic.solve(EKTModel(en=0.7, theta_deg=45), inversion="full")
    assert r.status == "no_steady_state"


@given(en=st.floats(0.05, 1.0), theta=st.floats(0.5, 89.5), M=st.floats(0.5, 100.0),
       sidewalls=st.booleans(), inversion=st.sampled_from(["dense", "full"]))
@settings(max_examples=60, deadline=None)
def test_always_classified_never_nan(en, theta, M, sidewalls, inversion):
    try:
        m = EKTModel(en=en, theta_deg=theta, holdup=M, sidewalls=sidewalls)
    except ValueError:
        return  # e.g. ε ≥ 1 is rejected on construction with a message
    r = algebraic.solve(m, inversion=inversion)
    assert r.status in ("ok", "no_steady_state")
    if r.ok:
        for k, v in r.profile.items():
            assert np.all(np.isfinite(v)), k


@pytest.mark.parametrize("kw,field", [
    (dict(en=0.0), "en"), (dict(en=1.2), "en"), (dict(theta_deg=0.0), "theta"),
    (dict(theta_deg=90.0), "theta"), (dict(holdup=-1.0), "holdup"), (dict(edge_gap=0.9), "edge_gap"),
    (dict(mu=-0.2), "mu"), (dict(base="measured"), "measured"),
])
def test_bad_model_input_names_the_field(kw, field):
    args = dict(en=0.7, theta_deg=26.0)
    args.update(kw)
    with pytest.raises(ValueError, match=field):
        EKTModel(**args)


@pytest.mark.parametrize("en", [0.5, 0.6, 0.7])
def test_closed_form_theta_max_is_the_edge_of_eq45(en):
    # Independent of the closed form: eq. 45 (nu_eq45) must have a root just below theta_max and
    # none just above; 0.01 deg is far above the rounding of atan and far below any grid step.
    tm = algebraic.theta_max(EKTModel(en=en, theta_deg=20.0))["theta_max"]
    assert algebraic.nu_eq45(EKTModel(en=en, theta_deg=tm - 0.01)) is not None
    assert algebraic.nu_eq45(EKTModel(en=en, theta_deg=tm + 0.01)) is None


def test_no_steady_state_carries_its_label():
    # e_n 0.7 at 40°: tan θ = 0.84 exceeds s/p of the full relation everywhere (its maximum, 0.72,
    # is the dilute limit), so neither inversion has a root; the verdict names why in a label.
    from continuum import algebraic as alg

    for inversion in ("dense", "full"):
        r = alg.solve(EKTModel(en=0.7, theta_deg=40.0), inversion=inversion)
        assert (r.status, r.extra["reason"]) == ("no_steady_state", "no_root"), r.message
    assert alg.solve(EKTModel(en=0.7, theta_deg=26.0)).extra.get("reason") is None  # "ok" has none
