"""The two-point BVP route (continuum/bvp.py): verified "ok" solutions, evidenced failures, CLI.

What is asserted is what is verified, not the paper's existence map: the printed top condition
(eqs. 36–38) has no steady solution for the cases tried (the open problem of the reference
notes), so the "ok" path is exercised on the relaxed variant s_t → σ s_t (σ = 10), and every
"no_steady_state" must carry a branch end that is itself checked by solving just above it.
"""

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import simpson

from continuum import algebraic, boundary, bvp, checks, routes
from continuum import constitutive as c
from continuum.model import M_SIDEWALLS, EKTModel

#: Factor on the top shear stress of the relaxed problem (the branch exists there: measured).
RELAXED = 10.0
#: The solver tolerance of these tests and the bound on BC residuals derived from it.
TOL = 1e-6


def relaxed(**kw) -> EKTModel:
    kw.setdefault("en", 0.5)
    kw.setdefault("theta_deg", 24.0)
    return bvp.with_top_shear_scale(EKTModel(**kw), RELAXED)


@pytest.fixture(scope="module")
def ok_case():
    m = relaxed()
    r = bvp.solve(m, tol=TOL)
    assert r.status == "ok", r.message
    return m, r


@pytest.fixture(scope="module")
def ok_sidewalls():
    m = relaxed(sidewalls=True, holdup=M_SIDEWALLS)
    r = bvp.solve(m, tol=TOL)
    assert r.status == "ok", r.message
    return m, r


# ---------------------------------------------------------------- right-hand side
@pytest.mark.parametrize("correlation", [True, False])
def test_derivatives_reproduce_p_f1T_and_the_flux_law(correlation):
    # Eqs. 30 and 34 are solved from p = f1 T with p′ = −ν cos θ and Q = −f4 T^½ T′ − f5 T^{3/2} ν′:
    # put the derivatives back into those two relations at arbitrary states.
    m = EKTModel(en=0.6, theta_deg=26, correlation=correlation)
    nu = np.array([0.05, 0.3, 0.5, 0.57])
    s, Q, T = np.array([0.02, 1.0, 3.0, 5.0]), np.array([-0.3, 0.1, 2.0, -1.0]), np.array([2.0, 0.5, 0.2, 0.05])
    d = bvp.derivatives(m, nu, s, Q, T)
    f = m.functions(nu)
    dp = f["f1_nu"] * T * d["nu"] + f["f1"] * d["T"]
    np.testing.assert_allclose(dp, -nu * math.cos(m.theta), rtol=1e-10)
    np.testing.assert_allclose(-f["f4"] * np.sqrt(T) * d["T"] - f["f5"] * T**1.5 * d["nu"], Q, rtol=1e-10, atol=1e-12)
    # eq. 33: Q′ = s u′ − Γ with Γ = f3 T^{3/2}/L, L = f0 u′/T^½ (EKT) or 1 (classic KT)
    du = s / (f["f2"] * np.sqrt(T))
    L = f["f0"] * du / np.sqrt(T) if correlation else 1.0
    np.testing.assert_allclose(d["Q"], s * du - f["f3"] * T**1.5 / L, rtol=1e-12)


def test_sidewall_term_only_with_sidewalls():
    nu, s, Q, T = (np.array([v]) for v in (0.55, 2.0, 0.1, 0.3))
    d0 = bvp.derivatives(EKTModel(en=0.7, theta_deg=26), nu, s, Q, T)["s"]
    d1 = bvp.derivatives(EKTModel(en=0.7, theta_deg=26, sidewalls=True), nu, s, Q, T)["s"]
    f1 = c.f1(0.55, 0.7)
    np.testing.assert_allclose(d1 - d0, 2 * 0.15 / 66 * f1 * 0.3, rtol=1e-12)


# ---------------------------------------------------------------- "ok" solutions, checked here
def _check_independently(m: EKTModel, r, sigma: float):
    pr = r.profile
    z, nu, s, u, Q, T, p = (pr[k] for k in ("z", "nu", "s", "u", "Q", "T", "p"))
    assert all(np.all(np.isfinite(pr[k])) for k in pr)
    assert z[0] == pytest.approx(m.z_b, abs=1e-12) and np.all(np.diff(z) > 0)
    assert np.all((nu > 0) & (nu < m.nu_c)) and np.all(T > 0) and np.all(s > 0)
    np.testing.assert_allclose(p, c.f1(nu, m.en) * T, rtol=1e-12)  # eq. 21
    # Mass (eqs. 41–42): Simpson on the solver mesh is accurate to ~1e-9 here (smooth cubic
    # collocation solution), so the required 1e-6 is a real test.
    assert simpson(nu, x=z) == pytest.approx(m.holdup, rel=1e-6)
    # Integrated balances, eqs. 18–19: p_b − p_t = cos θ ∫ν, s_b − s_t = sin θ ∫ν − 2(μ_w/l_y) ∫p.
    assert p[0] - p[-1] == pytest.approx(math.cos(m.theta) * simpson(nu, x=z), rel=1e-6)
    assert s[0] - s[-1] == pytest.approx(math.sin(m.theta) * simpson(nu, x=z) - m.wall_coeff * simpson(p, x=z), rel=1e-6)
    # The seven BCs from continuum.boundary, to the solver tolerance (relative).
    assert nu[-1] * T[-1] == pytest.approx(m.top_nuT * m.top_scale, rel=10 * TOL)
    assert s[-1] == pytest.approx(sigma * m.top_nuT * math.tan(m.theta), rel=10 * TOL)
    assert Q[-1] == pytest.approx(-m.top_nuT * math.sqrt(T[-1]) * math.tan(m.theta) ** 2, rel=10 * TOL)
    if m.base == "richman":
        assert u[0] == pytest.approx(boundary.base_slip(m, nu[0], s[0], T[0]), rel=10 * TOL)
        assert Q[0] == pytest.approx(boundary.base_flux(m, nu[0], s[0], u[0], T[0]), rel=10 * TOL, abs=10 * TOL)
    else:
        assert u[0] == pytest.approx(m.u_b_measured, rel=10 * TOL)
        assert Q[0] == pytest.approx(m.Q_b_measured, rel=10 * TOL)


def test_relaxed_solution_passes_independent_checks(ok_case):
    m, r = ok_case
    _check_independently(m, r, RELAXED)
    assert r.extra["residual"] <= TOL and r.extra["nodes"] <= 5000
    assert r.extra["Q_b"] == pytest.approx(r.profile["Q"][0])


def test_sidewall_solution_passes_independent_checks(ok_sidewalls, ok_case):
    m, r = ok_sidewalls
    _check_independently(m, r, RELAXED)
    # the wall term takes up a finite part of the weight: s_b below sin θ M + s_t by > 1 %
    s = r.profile["s"]
    assert s[0] < 0.99 * (math.sin(m.theta) * m.holdup + s[-1])


def test_measured_base_condition():
    m = bvp.with_top_shear_scale(
        EKTModel(en=0.7, theta_deg=26, base="measured", u_b_measured=2.26, Q_b_measured=-0.13), RELAXED)
    r = bvp.solve(m, tol=TOL)
    assert r.status == "ok", r.message
    _check_independently(m, r, RELAXED)


def test_checks_module_accepts_ok_and_rejects_corrupted_profiles(ok_case):
    m, r = ok_case
    rep = checks.verify(m, r.profile, tol=TOL)
    assert rep.ok, rep.failures
    bad = {k: v.copy() for k, v in r.profile.items()}
    mid = len(bad["z"]) // 2
    bad["s"][mid:] *= 1.02  # a 2 % jump in s violates eq. 19 and the top shear BC
    rep = checks.verify(m, bad, tol=TOL)
    assert not rep.ok and any("s_balance" in f for f in rep.failures)
    bad = {k: v.copy() for k, v in r.profile.items()}
    bad["p"] = bad["p"] * 1.001
    assert any("p_f1T" in f for f in checks.verify(m, bad, tol=TOL).failures)
    bad = {k: v.copy() for k, v in r.profile.items()}
    bad["nu"][mid] = m.nu_c
    assert not checks.verify(m, bad, tol=TOL).ok


def test_tolerance_refinement_changes_h_below_the_tolerance_scale(ok_case):
    m, r = ok_case
    loose = bvp.solve(m, tol=1e-4, guess=r)
    # 1e-7, not tighter: f0 has a kink at ν = 0.49 (max(ν − 0.49, 0) in eq. 29) inside the top
    # layer, and below ~1e-7 solve_bvp's residual stops decreasing with refinement there (measured)
    tight = bvp.solve(m, tol=1e-7, max_nodes=20000, guess=r)
    assert loose.ok and tight.ok, (loose.message, tight.message)
    h = lambda x: x.summary()["h"]  # noqa: E731
    # relative residual 1e-4 → an O(1e-4) relative change in h at most (well-conditioned
    # solution: the BC and mass constraints fix h directly)
    assert abs(h(loose) - h(tight)) < 1e-4 * h(tight)
    assert abs(h(r) - h(tight)) < 1e-6 * h(tight)


@pytest.mark.parametrize("en", [0.5, 0.7])
def test_dense_core_agrees_with_algebraic_route(en):
    # Tolerance 4 %: the algebraic route (eq. 43) drops the divergence of the energy flux Q′ and
    # the ν gradients that the BVP keeps; in the core (middle half of the bed) the BVP's ν lies
    # 1.5–3 % below the full algebraic root (measured), the conduction towards the two boundary
    # layers lowering it. A sign or factor error in the RHS moves ν by far more (ν → ν_c or < 0.5).
    m = relaxed(en=en)
    r = bvp.solve(m, tol=TOL)
    assert r.ok, r.message
    z, nu = r.profile["z"], r.profile["nu"]
    H = z[-1] - z[0]
    core = (z > z[0] + 0.25 * H) & (z < z[0] + 0.75 * H)
    nu_alg = algebraic.nu_full(m)
    assert np.max(np.abs(nu[core] / nu_alg - 1)) < 0.04


# ---------------------------------------------------------------- failures carry evidence
def test_printed_top_has_no_steady_state_and_the_branch_end_is_real():
    m = EKTModel(en=0.5, theta_deg=24)
    r = bvp.solve(m, tol=TOL)
    assert r.status == "no_steady_state", r.message
    ex = r.extra
    assert 1.0 < ex["branch_end"] < RELAXED
    assert ex["reason"] in ("top_layer_dilutes", "fold", "nu_to_nu_c", "T_to_0")
    assert ex["branch_end_state"]["sigma"] == pytest.approx(ex["branch_end"])
    assert r.profile == {} and "branch" in r.message
    # the evidence: just above the branch end a steady solution exists and passes the checks
    above = bvp.with_top_shear_scale(m, 1.05 * ex["branch_end"])
    ra = bvp.solve(above, tol=TOL)
    assert ra.ok, ra.message
    _check_independently(above, ra, 1.05 * ex["branch_end"])


def test_invalid_options_are_classified_not_raised():
    r = routes.solve("bvp", EKTModel(en=0.5, theta_deg=24), tol=1.0)
    assert r.status == "invalid_input" and "tol" in r.message
    r = routes.solve("bvp", EKTModel(en=0.5, theta_deg=24), max_nodes=3)
    assert r.status == "invalid_input" and "max_nodes" in r.message
    with pytest.raises(ValueError, match="top_shear_scale"):
        bvp.with_top_shear_scale(EKTModel(en=0.5, theta_deg=24), -1.0)


# Hard cases: a wide box, a short time limit. Each example is bounded by its time limit plus the
# verification of a converged solution (< 3 s measured), so the bound below is not a timing test.
@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(en=st.floats(0.2, 0.98), theta=st.floats(5.0, 50.0), holdup=st.floats(0.5, 40.0),
       sidewalls=st.booleans(), sigma=st.sampled_from([1.0, 10.0]))
def test_hard_cases_are_classified_within_the_time_limit(en, theta, holdup, sidewalls, sigma):
    m = bvp.with_top_shear_scale(EKTModel(en=en, theta_deg=theta, holdup=holdup, sidewalls=sidewalls), sigma)
    t0 = time.perf_counter()
    r = bvp.solve(m, time_limit_s=5.0, max_nodes=2000)
    assert time.perf_counter() - t0 < 5.0 + 10.0
    assert r.status in ("ok", "no_steady_state", "diverged")
    json.dumps(r.summary())  # strict JSON, no NaN
    if r.ok:
        assert all(np.all(np.isfinite(v)) for v in r.profile.values())
        assert checks.verify(m, r.profile, tol=1e-6).ok


# ---------------------------------------------------------------- CLI
HARNESS = [str(Path(sys.executable).with_name("harness"))]
if not Path(HARNESS[0]).exists():
    HARNESS = [sys.executable, "-m", "harness.cli"]


def test_cli_solve_bvp_json_contract():
    env = {k: v for k, v in os.environ.items() if k != "HARNESS_DEBUG"}
    p = subprocess.run(HARNESS + ["solve", "--route", "bvp", "--en", "0.5", "--theta", "24", "--tol", "1e-4", "--json"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    for k in ("status", "h", "nu_b", "nu_max", "T_b", "u_b", "u_top", "wall_s", "Q_b", "nodes", "residual"):
        assert k in out
    assert out["status"] == "no_steady_state" and out["branch_end"] > 1 and out["reason"]


# ---------------------------------------------------------------- the recorded existence map
MAP = Path(__file__).resolve().parents[1] / "validation" / "results" / "bvp_existence_map.json"


@pytest.mark.skipif(not MAP.exists(), reason="run python -m validation.bvp_existence first")
def test_existence_map_rows_carry_their_evidence():
    # The data written by validation/bvp_existence.py: every "ok" converged to its tolerance, every
    # "no_steady_state" names where its branch ended (a top shear factor above the case's own) and why.
    rows = json.loads(MAP.read_text())["rows"]
    assert rows
    for r in rows:
        assert r["status"] in ("ok", "no_steady_state", "diverged"), r
        if r["status"] == "ok":
            assert r["residual"] <= 1e-6 and 0 < r["nu_b"] < 0.59 and r["h"] > 1.5
        elif r["status"] == "no_steady_state":
            own = 5.0 if "top_shear_scale=5" in r["variant"] else 1.0
            assert r["branch_end"] > own and r["reason"], r
            assert r["wall_s"] < 59.0, r  # a verdict reached before the run's 60 s limit, not a timeout
