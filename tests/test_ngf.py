"""Nonlocal granular fluidity route (continuum/ngf.py): local limit, h_stop, verdicts, budgets."""

import math

import numpy as np
import pytest

from continuum import mu_i, ngf
from continuum.model import EKTModel

P = {"mu_s": 0.38, "mu_2": 0.64, "I_0": 0.28, "phi_max": 0.60, "phi_min": 0.45}
M26 = EKTModel(en=0.7, theta_deg=26.0)


def _u_on(r, z):
    return np.interp(z, r.profile["z"], r.profile["u"])


def test_local_limit_is_the_mu_i_solution():
    """A = 0 is the μ(I) flow; the finite-volume grid (400 cells) is the only difference."""
    loc = mu_i.solve(M26, params=P, base_slip=0.7)
    r0 = ngf.solve(M26, params=P, A=0.0, base_slip=0.7, n=400)
    assert r0.status == "ok"
    z = np.linspace(M26.z_b, loc.profile["z"][-1] - 0.1, 50)
    # 2nd-order quadrature of a √depth profile on Δz ≈ 0.04 d: errors ≈ 1e-4 of u_top
    assert np.max(np.abs(_u_on(r0, z) - _u_on(loc, z))) < 1e-3 * loc.profile["u"][-1]
    assert abs(r0.profile["z"][-1] - loc.profile["z"][-1]) < 1e-6
    assert np.max(np.abs(r0.profile["nu"] - loc.profile["nu"][0])) < 1e-9  # uniform ν = φ(I(tan θ))


def test_local_limit_with_sidewalls():
    """Same mechanics column as mu_i: with the eq. 19 wall term too, A = 0 is the μ(I) flow."""
    m = M26.with_(sidewalls=True, mu_w=0.3, l_y=20.0)
    loc, r0 = mu_i.solve(m, params=P), ngf.solve(m, params=P, A=0.0, n=400)
    assert loc.ok and r0.ok
    z = np.linspace(m.z_b, loc.profile["z"][-1] - 0.1, 50)
    assert np.max(np.abs(_u_on(r0, z) - _u_on(loc, z))) < 1e-3 * loc.profile["u"][-1]  # as above
    assert abs(r0.profile["z"][-1] - loc.profile["z"][-1]) < 1e-3  # midpoint vs RK4 in m: O(Δm²)
    assert r0.profile["s"][0] == pytest.approx(loc.profile["s"][0], rel=1e-5)


def test_approach_to_the_local_limit_is_linear_in_A():
    """The base boundary layer has thickness ξ ∝ A, so the velocity deficit is ∝ A as A → 0."""
    z = np.linspace(M26.z_b, 16.0, 60)
    ref = _u_on(ngf.solve(M26, params=P, A=0.0, n=800), z)
    dev = [float(np.max(np.abs(_u_on(ngf.solve(M26, params=P, A=A, n=800), z) - ref))) for A in (0.2, 0.1, 0.05)]
    assert dev[0] > dev[1] > dev[2] > 0
    for a, b in zip(dev, dev[1:]):
        assert 1.6 < a / b < 2.4  # halving A halves the deficit (linear; ±20 % for the grid and O(A²))


def test_thin_layers_arrest_below_h_stop():
    """Linearised (n1) about g = 0: A² g'' = −(tan θ − μ_s) g, g(0) = 0, g'(H) = 0 has the
    non-trivial solution sin(k z) first when k H = π/2, k = (tan θ − μ_s)^½/A, so flow needs
    H > h_stop = π A/(2 (tan θ − μ_s)^½). Near onset ν ≈ φ_max, so H ≈ M/φ_max."""
    theta = 22.0
    dmu = math.tan(math.radians(theta)) - P["mu_s"]
    model = EKTModel(en=0.7, theta_deg=theta, holdup=6.0)
    H = 6.0 / P["phi_max"]
    for ratio, status in ((0.8, "ok"), (1.25, "no_steady_state")):
        A = ratio * H * 2 * math.sqrt(dmu) / math.pi
        r = ngf.solve(model, params=P, A=A, n=300)
        assert r.status == status, (ratio, r.message)
        assert r.extra["h_stop"] == pytest.approx(ratio * H, rel=1e-12)
        if status != "ok":
            assert r.extra["reason"] == "arrest" and "h_stop" in r.message
    # the linear HK2013 form has no h_stop: the same thin layer flows
    A = 1.25 * H * 2 * math.sqrt(dmu) / math.pi
    assert ngf.solve(model, params=P, A=A, form="hk2013", n=300).status == "ok"


@pytest.mark.parametrize("theta,reason", [(15.0, "arrest"), (33.0, "accelerating")])
def test_law_limits_are_verdicts(theta, reason):
    r = ngf.solve(EKTModel(en=0.7, theta_deg=theta), params=P, A=0.48)
    assert r.status == "no_steady_state" and r.extra["reason"] == reason


def test_budget_exhausted_is_diverged_not_no_steady_state():
    r = ngf.solve(M26, params=P, A=0.48, max_newton=1)
    assert r.status == "diverged" and r.extra["reason"] == "budget_exhausted"


def test_boundary_condition_variants_and_sidewalls():
    zero = ngf.solve(M26, params=P, A=0.48)
    local = ngf.solve(M26, params=P, A=0.48, base_bc="local")
    assert zero.ok and local.ok
    g_b = local.extra["g_b"]
    # base "local": the shear rate at the base is μ g_loc there, i.e. I(tan θ) (M cos θ)^½
    t = math.tan(M26.theta)
    I = P["I_0"] * (t - P["mu_s"]) / (P["mu_2"] - t)
    assert g_b * t == pytest.approx(I * math.sqrt(M26.holdup * math.cos(M26.theta)), rel=1e-2)
    assert zero.extra["g_b"] == 0.0 and local.profile["u"][-1] > zero.profile["u"][-1]
    walls = ngf.solve(M26.with_(sidewalls=True), params=P, A=0.48)
    assert walls.ok and walls.profile["u"][-1] < zero.profile["u"][-1]
    for r in (zero, local, walls):
        assert abs(np.trapezoid(r.profile["nu"], r.profile["z"]) - M26.holdup) < 1e-2  # hold-up


def test_bad_input():
    with pytest.raises(ValueError, match="form"):
        ngf.solve(M26, params=P, A=0.1, form="x")
    with pytest.raises(ValueError, match="base_bc"):
        ngf.solve(M26, params=P, A=0.1, base_bc="x")
    with pytest.raises(ValueError, match="A"):
        ngf.solve(M26, params=P, A=-1.0)
    with pytest.raises(ValueError, match="A"):
        ngf.solve(M26, params=P)  # a dict without A and no A=


def test_stored_sets():
    from validation.baseline_fit import load_sets

    sets = load_sets()
    assert ngf.resolve_set("jop2006", sets=sets)[1] == 0.48
    p, A, bc, gw = ngf.resolve_set("fit_wall", sets=sets)
    assert bc == "wall" and gw > 0 and A >= 0 and p.label == "fit"
    assert ngf.resolve_set({**P, "A": 0.3})[1:] == (0.3, "zero", None)
    assert ngf.resolve_set("fit_wall", A=0.1, base_bc="zero", sets=sets)[1:3] == (0.1, "zero")  # explicit wins


def test_fluidising_wall_and_dilatancy_variants():
    """base_bc "wall": g = g_wall at the base; above g_loc it raises the shear near the base."""
    loc = ngf.solve(M26, params=P, A=0.48, base_bc="local")
    g_loc_b = loc.extra["g_b"]
    hot = ngf.solve(M26, params=P, A=0.48, base_bc="wall", g_wall=2 * g_loc_b)
    assert hot.ok and hot.extra["g_b"] == pytest.approx(2 * g_loc_b)
    du = lambda r: (r.profile["u"][2] - r.profile["u"][1]) / (r.profile["z"][2] - r.profile["z"][1])  # noqa: E731
    assert du(hot) > 1.5 * du(loc)
    with pytest.raises(ValueError, match="g_wall"):
        ngf.solve(M26, params=P, A=0.48, base_bc="wall")
    # dilatancy "nonlocal" is either a flow or the "dilute" verdict of its surface singularity
    r = ngf.solve(M26, params=P, A=0.48, dilatancy="nonlocal", n=100)
    assert r.ok or r.extra["reason"] in ("dilute", "budget_exhausted")
    assert np.ptp(ngf.solve(M26, params=P, A=0.48).profile["nu"]) < 1e-12  # "local": uniform ν


def test_a_start_outside_the_dilatancy_law_is_a_dilute_verdict_not_a_nan():
    # Two cases of the stability benchmark (sidewalls, tan θ just below μ_2): I(tan θ) ≈ 4.2–4.4,
    # so the uniform start φ(I) = φ_max − (φ_max − φ_min) I is already negative. The route must say
    # "dilute" (as it does when φ turns negative later), not pass NaN cell heights to its solver.
    from continuum import routes

    cases = [
        (dict(en=0.4278885862102874, theta_deg=32.12176439723297, mu=0.1, sidewalls=True,
              mu_w=0.21807460492221795, l_y=64.62207038529687, holdup=0.975405500111231),
         dict(params="jop2006", n=48, form="kh2015", dilatancy="nonlocal", A=0.21132609688741166,
              base_bc="zero")),
        (dict(en=0.6, theta_deg=31.187964342242694, mu=0.5792865604891346, sidewalls=True,
              mu_w=0.1972842544691684, l_y=71.32915928961933, holdup=7.272205216643039),
         # the stored "fit" set when the case was found (mu(I) fitted to quick-level DEM, A = 0)
         dict(params={"mu_s": 0.3599073019431729, "mu_2": 0.6215128193829148, "I_0": 0.279,
                      "phi_max": 0.5924647843659724, "phi_min": 0.4269819923939978, "A": 0.0},
              n=12, form="hk2013", dilatancy="local")),
    ]
    from validation.baseline_fit import load_sets

    sets = load_sets()
    for mk, opts in cases:
        m = EKTModel(**mk)
        opts = {**opts, "param_sets": sets}
        p = ngf.resolve_set(opts["params"], opts.get("A"), opts.get("base_bc"), None, sets)[0]
        # the premise, from (μ1)-(μ2) written out: I = I_0 (μ − μ_s)/(μ_2 − μ), φ = φ_max − (φ_max − φ_min) I
        t = math.tan(m.theta)
        I = p.I_0 * (t - p.mu_s) / (p.mu_2 - t)
        assert p.phi_max - (p.phi_max - p.phi_min) * I < 0
        r = routes.solve("ngf", m, **opts)
        assert (r.status, r.extra["reason"]) == ("no_steady_state", "dilute"), r.message
        assert "phi(I) <= 0" in r.message
