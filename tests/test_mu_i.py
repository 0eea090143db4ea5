"""Local μ(I) route (continuum/mu_i.py): Bagnold profile, momentum balance, limits as verdicts."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from continuum import mu_i
from continuum.model import EKTModel

P = {"mu_s": 0.38, "mu_2": 0.64, "I_0": 0.28, "phi_max": 0.60, "phi_min": 0.45}


@settings(max_examples=8, deadline=None, derandomize=True)
@given(theta=st.floats(22.0, 31.0), u_b=st.floats(0.0, 3.0), M=st.floats(3.0, 20.0))
def test_bagnold_profile_reproduced(theta, u_b, M):
    """Without sidewalls μ = tan θ everywhere, so I and ν are uniform and u is Bagnold's."""
    model = EKTModel(en=0.7, theta_deg=theta, holdup=M)
    r = mu_i.solve(model, params=P, base_slip=u_b, n=101)
    assert r.status == "ok"
    t = math.tan(math.radians(theta))
    # invert μ_s + Δμ I/(I + I_0) = tan θ by hand: I (μ_2 − t) = I_0 (t − μ_s)
    I = P["I_0"] * (t - P["mu_s"]) / (P["mu_2"] - t)
    nu = P["phi_max"] - (P["phi_max"] - P["phi_min"]) * I
    H = M / nu
    h = model.z_b + H
    z = r.profile["z"]
    # p = ν (h − z) cos θ, du/dz = I p^½ ⇒ u = u_b + I (ν cos θ)^½ (2/3)[H^{3/2} − (h − z)^{3/2}]
    depth = np.clip(h - z, 0.0, None)
    u = u_b + I * math.sqrt(nu * math.cos(math.radians(theta))) * (2 / 3) * (H**1.5 - depth**1.5)
    # 1e-8: the route's RK4/product quadrature is exact for uniform ν; only rounding remains
    assert np.max(np.abs(r.profile["nu"] - nu)) < 1e-12
    assert abs(z[-1] - h) < 1e-8 and abs(z[0] - model.z_b) < 1e-12
    assert np.max(np.abs(r.profile["u"] - u)) < 1e-8 * max(1.0, float(u[-1]))
    assert np.max(np.abs(r.profile["p"] - nu * depth * math.cos(math.radians(theta)))) < 1e-8


def test_sidewalls_momentum_balance_and_holdup():
    """With sidewalls: ds/dz = −ν sin θ + 2(μ_w/l_y) p, ∫ν dz = M, du/dz = I(s/p) p^½."""
    model = EKTModel(en=0.7, theta_deg=27.0, sidewalls=True, mu_w=0.3, l_y=20.0)
    r = mu_i.solve(model, params=P, n=2001)
    assert r.status == "ok"
    z, nu, s, p, u = (r.profile[k] for k in ("z", "nu", "s", "p", "u"))
    th = math.radians(27.0)
    zc = 0.5 * (z[1:] + z[:-1])
    lhs = np.diff(s) / np.diff(z)
    rhs = -0.5 * (nu[1:] + nu[:-1]) * math.sin(th) + 2 * 0.3 / 20.0 * 0.5 * (p[1:] + p[:-1])
    assert np.max(np.abs(lhs - rhs)) < 1e-4  # centred differences on 2001 nodes: O(dz²) ≈ 1e-5
    assert abs(np.trapezoid(nu, z) - model.holdup) < 1e-5
    k = (zc > z[0] + 1) & (zc < z[-1] - 1)
    mu = (0.5 * (s[1:] + s[:-1]) / (0.5 * (p[1:] + p[:-1])))[k]
    I = np.where(mu > P["mu_s"], P["I_0"] * (mu - P["mu_s"]) / (P["mu_2"] - mu), 0.0)
    dudz = (np.diff(u) / np.diff(z))[k]
    assert np.max(np.abs(dudz - I * np.sqrt(0.5 * (p[1:] + p[:-1])[k]))) < 1e-3
    assert r.extra["I_b"] < r.extra["I_top"]  # the walls take load at depth


def test_strong_walls_make_a_plug_at_the_base():
    model = EKTModel(en=0.7, theta_deg=23.0, sidewalls=True, mu_w=0.5, l_y=10.0)
    r = mu_i.solve(model, params=P)
    assert r.status == "ok" and r.extra["plug_thickness"] > 1.0 and r.extra["I_b"] == 0.0
    z, u = r.profile["z"], r.profile["u"]
    assert abs(u[1] - u[0]) < 1e-12  # no shear in the plug


@pytest.mark.parametrize("theta,reason", [(15.0, "arrest"), (20.8, "arrest"), (33.0, "accelerating"),
                                          (60.0, "accelerating")])
def test_limits_are_verdicts(theta, reason):
    r = mu_i.solve(EKTModel(en=0.7, theta_deg=theta), params=P)
    assert r.status == "no_steady_state" and r.extra["reason"] == reason and r.message
    assert r.summary()["status"] == "no_steady_state"


def test_dilute_limit_is_a_verdict():
    r = mu_i.solve(EKTModel(en=0.7, theta_deg=32.0), params={**P, "phi_min": -0.5, "phi_max": 0.3})
    assert r.status == "no_steady_state" and r.extra["reason"] == "dilute"


def test_summary_contract_and_fields_without_meaning():
    r = mu_i.solve(EKTModel(en=0.7, theta_deg=26.0, base="measured", u_b_measured=1.5, Q_b_measured=0.0), params=P)
    s = r.summary()
    for k in ("status", "h", "nu_b", "u_b", "u_top", "wall_s", "wall_time_s"):
        assert k in s
    assert s["u_b"] == pytest.approx(1.5) and r.extra["u_b_source"] == "measured"
    assert np.all(r.profile["Q"] == 0) and np.all(r.profile["T"] == 0) and r.extra["no_meaning"] == ["Q", "T"]


def test_bad_input_names_the_field():
    m = EKTModel(en=0.7, theta_deg=26.0)
    with pytest.raises(ValueError, match="mu_2"):
        mu_i.solve(m, params={**P, "mu_2": 0.1})
    with pytest.raises(ValueError, match="params"):
        mu_i.solve(m, params="no-such-set", param_sets={"mu_i": {}})
    # the continuum layer never reads the data set: a set name needs the sets passed in
    with pytest.raises(ValueError, match="param_sets"):
        mu_i.solve(m, params="fit")
    with pytest.raises(ValueError, match="base_slip"):
        mu_i.solve(m, params=P, base_slip=-1.0)
    with pytest.raises(ValueError, match="missing"):
        mu_i.resolve_params({"mu_s": 0.3})


def test_stored_sets_are_labelled():
    from validation.baseline_fit import load_sets

    sets = load_sets()
    p = mu_i.resolve_params("jop2006", sets)
    assert p.mu_s == pytest.approx(math.tan(math.radians(20.9)), abs=1e-12)
    assert p.mu_2 == pytest.approx(math.tan(math.radians(32.76)), abs=1e-12) and p.I_0 == 0.279
    fit = mu_i.resolve_params("fit", sets)
    assert 0 < fit.mu_s < fit.mu_2 and 0 < fit.phi_min < fit.phi_max < 1


def test_route_registry_reaches_mu_i():
    from continuum import routes

    if "mu_i" not in routes.ROUTES:
        pytest.skip("routes.py has no mu_i entry yet (helper H1)")
    r = routes.solve("mu_i", EKTModel(en=0.7, theta_deg=26.0), params=P)
    assert r.status == "ok" and r.route == "mu_i"
