"""The algebraic approximation (paper eqs. 43–50) at its edges: the branches and limits that the
main file (tests/test_algebraic.py) does not reach, each against an oracle written from the paper's
equations (../shared/reference/ekt_equations.md), not from this code's output.

Units d = ρ_p = g = 1. The constitutive functions (c.f1 … c.f4) are the reference's Table 1,
checked against its printed values in tests/test_constitutive_oracle.py; here they are inputs.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from continuum import algebraic
from continuum import constitutive as c
from continuum.model import M_SIDEWALLS, EKTModel

TAN = lambda m: math.tan(m.theta)  # noqa: E731


def eq44(nu: float, en: float, eps: float, nu_c: float) -> float:
    """Eq. 44 transcribed from the reference: dense-limit J, F (terms ∝ G only)."""
    J = (1 + en) / 2 + math.pi / 4 * (1 + en) * (3 * en - 1) / (13 - en)
    F = (1 + en) / 2
    a = 6 * (1 - eps**2) * J / (5 * math.pi * F**2)
    b = 26 * (1 - eps) / 15
    return math.sqrt(a) / math.sqrt(b * max(nu - 0.49, 0.0) / (nu_c - nu) + 1)


def bisect_root(f, lo: float, hi: float) -> float:
    """Plain bisection to adjacent doubles (an oracle independent of the scan and of brentq)."""
    flo = f(lo)
    assert flo * f(hi) < 0
    while True:
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            return mid
        fm = f(mid)
        if fm == 0:
            return mid
        if (fm < 0) == (flo < 0):
            lo, flo = mid, fm
        else:
            hi = mid


def densest_root_fine(m: EKTModel, n: int = 20001) -> float | None:
    """The densest root of (f2/f1) r(ν) = tan θ from an independent fine scan plus bisection."""
    grid = np.linspace(1e-5, m.nu_c - 1e-9, n)
    g = algebraic.stress_ratio_full(m, grid) - TAN(m)
    idx = np.nonzero(np.sign(g[:-1]) != np.sign(g[1:]))[0]
    if idx.size == 0:
        return None
    i = idx[-1]
    return bisect_root(lambda x: float(algebraic.stress_ratio_full(m, x)) - TAN(m), grid[i], grid[i + 1])


# ---------------------------------------------------------------- r(ν) of eq. 43: L floor, classic KT
def test_shear_ratio_with_a_floor_on_L_satisfies_the_floored_energy_balance():
    # Eq. 43 with L = max(f0 u'/T^½, L_floor): f2 r² · max(f0 r, L_floor) = f3. The left side is
    # increasing in r, so exactly one r solves it: checking the balance checks both branches.
    # Without the floor, L = f0 r = 1 exactly for ν <= 0.49 (f0's bracket is 1 there and
    # f0² f3/f2 = [2J/(15(1−ε²))] · [15(1−ε²)/(2J)] = 1: kinetic theory's L = d); above 0.49 L grows,
    # so a floor of 1.5 d holds on the dilute side and up to ν ≈ 0.53, and not beyond.
    m0 = EKTModel(en=0.7, theta_deg=26.0)
    nu_d = np.linspace(0.05, 0.49, 12)
    assert np.allclose(m0.functions(nu_d)["f0"] * algebraic.shear_ratio(m0, nu_d), 1.0, rtol=1e-13)
    m = EKTModel(en=0.7, theta_deg=26.0, L_floor=1.5)
    nu = np.linspace(0.05, 0.585, 60)
    r = algebraic.shear_ratio(m, nu)
    f = m.functions(nu)
    L = np.maximum(f["f0"] * r, m.L_floor)
    # rounding only: a cube root / square root of ratios of O(1) numbers, ~1e-15 relative
    assert np.allclose(f["f2"] * r**2 * L, f["f3"], rtol=1e-12, atol=0)
    floored = f["f0"] * r < m.L_floor
    assert floored.any() and (~floored).any()  # both branches occur on this grid: the check covers both
    # where the floor holds, r is below the free EKT value (f3/(f2 f0))^{1/3}, where it does not, equal
    r_free = np.cbrt(f["f3"] / (f["f2"] * f["f0"]))
    assert np.all(r[floored] < r_free[floored]) and np.allclose(r[~floored], r_free[~floored], rtol=1e-14)
    # and the stress ratio carries it: s/p = (f2/f1) r
    assert np.allclose(algebraic.stress_ratio_full(m, nu), f["f2"] / f["f1"] * r, rtol=1e-14)


@pytest.mark.parametrize("L_floor,L", [(None, 1.0), (0.5, 1.0), (2.5, 2.5)])
def test_shear_ratio_of_classic_kinetic_theory(L_floor, L):
    # Classic KT (correlation=False): L = d = 1, floored by L_floor if larger, and ε = e_n in f3, so
    # eq. 43 reads f2 r² L = f3(e_n): r = (f3/(f2 L))^½ (module docstring). Rounding only.
    en = 0.7
    m = EKTModel(en=en, theta_deg=26.0, correlation=False, L_floor=L_floor)
    nu = np.array([0.1, 0.3, 0.45, 0.5, 0.55, 0.58])
    r = algebraic.shear_ratio(m, nu)
    expected = np.sqrt(c.f3(nu, en) / (c.f2(nu, en) * L))
    assert np.allclose(r, expected, rtol=1e-13, atol=0)


# ---------------------------------------------------------------- eq. 44 and eq. 45 at their edges
def test_dense_stress_ratio_uses_the_models_nu_c():
    # ν_c is a model parameter: with ν_c = 0.62 the dense relation is defined (and finite) on
    # 0.59 ≤ ν < 0.62 too, and its value is eq. 44 with that ν_c. Rounding only.
    m = EKTModel(en=0.7, theta_deg=26.0, nu_c=0.62)
    for nu in (0.5, 0.56, 0.60, 0.615):
        assert float(algebraic.stress_ratio_dense(m, nu)) == pytest.approx(eq44(nu, m.en, m.eps, 0.62), rel=1e-13)
    # at ν = 0.49, the edge of eq. 44, s/p is the prefactor alone (the bracket is 1): [a]^½
    assert float(algebraic.stress_ratio_dense(m, 0.49)) == pytest.approx(eq44(0.3, m.en, m.eps, 0.62), rel=1e-13)


@pytest.mark.parametrize("en", [0.6, 0.7])
def test_at_theta_max_itself_eq45_has_the_edge_root(en):
    # At θ = θ_max the root of eq. 45 is ν = 0.49 exactly, the closed end of the validity interval
    # [0.49, ν_c): it is a root, not "no steady state" (the computed ν rounds to 0.49 exactly here).
    tm = algebraic.theta_max(EKTModel(en=en, theta_deg=20.0))["theta_max"]
    nu = algebraic.nu_eq45(EKTModel(en=en, theta_deg=tm))
    assert nu is not None and nu == pytest.approx(0.49, abs=1e-12)


@pytest.mark.parametrize("en", [0.6, 0.7, 0.8])
def test_eq45_where_its_linear_equation_degenerates(en):
    # Eq. 45 solves the linear equation ν (b + a/tan²θ − 1) = b 0.49 + a ν_c/tan²θ − ν_c; at
    # tan²θ = a/(1 − b) (b < 1 for these e_n) the coefficient vanishes: no root, returned as None,
    # not a division by zero. That angle is far above θ_max, so None is also the physics. The exact
    # zero of the coefficient is a floating-point event: scan the 2000 doubles around the angle
    # (about 1e-12 degrees), among which it evaluates to 0.0 for each of these e_n.
    m = EKTModel(en=en, theta_deg=30.0)
    J = (1 + en) / 2 + math.pi / 4 * (1 + en) * (3 * en - 1) / (13 - en)
    a = 6 * (1 - m.eps**2) * J / (5 * math.pi * ((1 + en) / 2) ** 2)
    b = 26 * (1 - m.eps) / 15
    assert b < 1
    th = math.degrees(math.atan(math.sqrt(a / (1 - b))))
    assert th > algebraic.theta_max(m)["theta_max"]
    for k in range(-1000, 1000):
        assert algebraic.nu_eq45(EKTModel(en=en, theta_deg=th + k * math.ulp(th))) is None


def test_a_root_that_rounds_to_nu_c_is_not_returned():
    # Nearly elastic, frictionless grains on a nearly level chute (ε = 1 − 1.5e-15, θ = 1e-7°): eq. 45's
    # root lies within rounding of ν_c, where g0 is singular. ν_c itself is outside the domain
    # (0, ν_c) of every function of Table 1, so it must not be returned; solve must classify.
    m = EKTModel(en=1.0, mu=1e-15, theta_deg=1e-7)
    nu = algebraic.nu_eq45(m)
    assert nu is None or 0.49 <= nu < m.nu_c
    assert algebraic.solve(m).status in ("ok", "no_steady_state")


@given(en=st.floats(0.05, 1.0), mu=st.floats(0.0, 1.0), theta=st.floats(1e-7, 89.0),
       nu_c=st.floats(0.41, 0.64))
@example(en=1.0, mu=1e-15, theta=1e-7, nu_c=0.59)
@example(en=0.7, mu=0.45, theta=33.0, nu_c=0.45)
@example(en=0.7, mu=0.45, theta=26.0, nu_c=0.49)
@settings(max_examples=40, deadline=None)
def test_returned_solid_fractions_lie_in_their_domains(en, mu, theta, nu_c):
    # Every ν the inversions return lies where the functions are defined: eq. 45's in [0.49, ν_c)
    # (its validity), the full relation's in (0, ν_c); and every accepted model is classified.
    try:
        m = EKTModel(en=en, mu=mu, theta_deg=theta, nu_c=nu_c)
    except ValueError:
        return  # e.g. ε >= 1 (e_n = 1, μ = 0): rejected with a message on construction
    nu45, nuf = algebraic.nu_eq45(m), algebraic.nu_full(m)
    assert nu45 is None or 0.49 <= nu45 < nu_c
    assert nuf is None or 0 < nuf < nu_c
    assert algebraic.solve(m).status in ("ok", "no_steady_state")


def test_nu_c_equal_to_the_edge_of_the_correlated_regime_is_classified():
    # EKTModel accepts 0.4 < ν_c < 1; at ν_c = 0.49 the correlated regime [0.49, ν_c) is empty,
    # as for any ν_c < 0.49, which is classified (test above): this must be too.
    m = EKTModel(en=0.7, theta_deg=26.0, nu_c=0.49)
    assert algebraic.solve(m).status in ("ok", "no_steady_state")


# ---------------------------------------------------------------- the full relation's root
def test_full_relation_above_the_dense_peak_has_only_a_dilute_root():
    # e_n = 0.7: s/p of the full relation peaks at ν = 0.49 at 0.589 (30.5°) and reaches 0.72 only in
    # the dilute limit, so at 33° (tan = 0.649) its only root is dilute, ν ≈ 0.05: nu_full must
    # find it (the dense-only relation has none), to the root of an independent fine scan.
    m = EKTModel(en=0.7, theta_deg=33.0)
    ref = densest_root_fine(m)
    assert ref is not None and ref < 0.2
    nu = algebraic.nu_full(m)
    assert nu == pytest.approx(ref, abs=1e-12)  # both are converged roots: rounding of ν only
    assert algebraic.nu_eq45(m) is None
    r = algebraic.solve(m, inversion="full")
    assert r.status == "ok" and r.extra["nu"] == nu


def test_full_relation_when_nu_c_lies_below_the_correlated_regime():
    # With ν_c = 0.45 < 0.49 the correlated (dense) regime is empty; the scan must stay inside
    # (0, ν_c) and still find the dilute root at 33°, and find nothing at 26° (where s/p > tan θ
    # on all of (0, ν_c), per an independent fine scan).
    m = EKTModel(en=0.7, theta_deg=33.0, nu_c=0.45)
    ref = densest_root_fine(m)
    assert ref is not None
    assert algebraic.nu_full(m) == pytest.approx(ref, abs=1e-12)
    m26 = m.with_(theta_deg=26.0)
    assert densest_root_fine(m26) is None and algebraic.nu_full(m26) is None
    assert algebraic.solve(m26, inversion="full").status == "no_steady_state"


def test_full_relation_returns_the_densest_of_several_dense_roots():
    # With a floor L >= 3 d and e_n = 0.2 the full relation is not monotone on the dense side:
    # at 23.5° it has a root near ν = 0.16 and others above 0.49; the dense-flow branch is the
    # densest (module docstring). Oracle: an independent scan of 20001 points plus bisection.
    m = EKTModel(en=0.2, theta_deg=23.5, L_floor=3.0)
    grid = np.linspace(1e-5, m.nu_c - 1e-9, 20001)
    g = algebraic.stress_ratio_full(m, grid) - TAN(m)
    assert np.count_nonzero(np.sign(g[:-1]) != np.sign(g[1:])) >= 2
    ref = densest_root_fine(m)
    assert ref > 0.5
    assert algebraic.nu_full(m) == pytest.approx(ref, abs=1e-12)


@pytest.mark.parametrize("L_floor,en,theta,min_gap,max_gap", [
    (2.0, 0.9, 17.2, 0.1, 0.15),        # two dilute roots 0.12 apart, nothing denser
    (4.0, 0.1, 18.6919, 0.003, 0.004),  # a dilute pair 0.0034 apart just past a fold
    (1.2, 0.3, 33.3, 0.013, 0.016),     # a dense pair 0.014 apart above ν = 0.49 (and a dilute root)
    (1.2, 0.3, 33.48, 0.0035, 0.0045),  # the same pair closer to its fold: 0.0040 apart
])
def test_full_relation_resolves_pairs_of_roots(L_floor, en, theta, min_gap, max_gap):
    # A floor on L bends the full relation (non-monotone on both sides of 0.49): near a fold two
    # roots lie close together, with no sign change of s/p − tan θ across the pair as a whole.
    # nu_full must still return the densest root. Oracle: the roots of an independent fine scan
    # (20001 points, spacing 3e-5, far below the gaps) refined by bisection; the gap of the two
    # densest roots is asserted so that the case is the one described.
    m = EKTModel(en=en, theta_deg=theta, L_floor=L_floor)
    grid = np.linspace(1e-5, m.nu_c - 1e-9, 20001)
    g = algebraic.stress_ratio_full(m, grid) - TAN(m)
    roots = grid[np.nonzero(np.sign(g[:-1]) != np.sign(g[1:]))[0]]
    assert len(roots) >= 2 and min_gap < roots[-1] - roots[-2] < max_gap
    assert algebraic.nu_full(m) == pytest.approx(densest_root_fine(m), abs=1e-12)


def test_full_root_exactly_at_nu_c_minus_1e_9():
    # A root at ν* = ν_c − 1e-9 exactly (θ the double whose tangent is s/p(ν*) to the last bit,
    # searched over 400 doubles): ν* is inside (0, ν_c) and is the densest root (s/p decreases
    # towards ν_c), so it is returned, exactly (g(ν*) = 0 there).
    m0 = EKTModel(en=0.7, theta_deg=20.0)
    target = m0.nu_c - 1e-9
    sp = float(algebraic.stress_ratio_full(m0, target))
    th0 = math.degrees(math.atan(sp))
    ths = [th0 + k * math.ulp(th0) for k in range(-200, 200) if math.tan(math.radians(th0 + k * math.ulp(th0))) == sp]
    assert ths
    assert algebraic.nu_full(m0.with_(theta_deg=ths[0])) == pytest.approx(target, abs=1e-13)


def test_full_relation_at_a_tangency_on_the_peak():
    # e_n = 0.5: the full s/p has its dense peak at ν = 0.49 (the kink of f0's bracket). With tan θ
    # equal to that peak value, the curve touches tan θ at ν = 0.49 and is below it everywhere
    # denser, so the densest root is the peak itself. The double θ whose tangent equals the peak
    # exactly exists (searched over 100 doubles); the touch point is a zero of g, not a sign change.
    m0 = EKTModel(en=0.5, theta_deg=30.0)
    peak = float(algebraic.stress_ratio_full(m0, 0.49))
    th0 = math.degrees(math.atan(peak))
    ths = [th0 + k * math.ulp(th0) for k in range(-50, 50) if math.tan(math.radians(th0 + k * math.ulp(th0))) == peak]
    assert ths
    m = EKTModel(en=0.5, theta_deg=ths[0])
    dense = np.linspace(0.4901, m.nu_c - 1e-6, 500)
    assert np.all(algebraic.stress_ratio_full(m, dense) < TAN(m))  # below tan θ denser than the peak
    assert algebraic.nu_full(m) == 0.49


@pytest.mark.parametrize("en,theta", [(0.6, 30.0), (0.6, 28.0), (0.7, 26.0), (0.5, 22.0)])
def test_full_root_meets_its_stated_tolerance(en, theta):
    # nu_full asks brentq for xtol = 1e-14 and rtol = 1e-13: |ν − ν*| <= 1e-14 + 1e-13 ν* (≈ 7e-14).
    # ν* by bisection to adjacent doubles on the dense branch (s/p decreasing there, one root).
    m = EKTModel(en=en, theta_deg=theta)
    ref = bisect_root(lambda x: float(algebraic.stress_ratio_full(m, x)) - TAN(m), 0.4901, m.nu_c - 1e-9)
    assert abs(algebraic.nu_full(m) - ref) <= 1e-14 + 1e-13 * ref


def test_full_root_just_below_nu_c():
    # As tan θ decreases to the ν → ν_c limit of s/p, the dense root approaches ν_c; the search
    # covers (0, ν_c) to within 1e-9 of ν_c, so a root 1.05e-9 below ν_c is found. θ is set so that
    # s/p(ν*) = tan θ; the round trip through degrees moves ν* by ~1e-16 (slope of s/p ~ 1).
    m0 = EKTModel(en=0.7, theta_deg=20.0)
    target = m0.nu_c - 1.05e-9
    th = math.degrees(math.atan(float(algebraic.stress_ratio_full(m0, target))))
    nu = algebraic.nu_full(m0.with_(theta_deg=th))
    assert nu == pytest.approx(target, abs=1e-13)


# ---------------------------------------------------------------- profiles (eqs. 46–50)
@pytest.mark.parametrize("nu", [0.56, 0.60])
def test_profile_against_the_closed_forms_with_a_model_nu_c(nu):
    # ν_c = 0.62 (so ν = 0.60 is dense but valid) and sidewalls: every profile from the paper's
    # equations with F, G, J, f_i at the model's ν_c. With p = ν(h−z)cos θ (eq. 46) and p = f1 T
    # (eq. 21), T = ν(h−z) cos θ / f1; u − u_b = ∫ s/(f2 T^½) dz (eq. 22) in closed form:
    #   (ν/f2) (f1/(ν cos θ))^½ [sin θ (2/3)(H^{3/2} − d^{3/2}) − k cos θ (2/5)(H^{5/2} − d^{5/2})],
    # d = h − z, k = μ_w/l_y; Q = −f4 T^½ T′ with T′ the (exact, T is linear) slope of T.
    # Rounding only (no discretisation: closed forms at the grid points): rel 1e-10.
    m = EKTModel(en=0.7, theta_deg=24.0, nu_c=0.62, sidewalls=True, holdup=M_SIDEWALLS)
    pr = algebraic.profile(m, nu, n_points=51)
    th, k = m.theta, m.mu_w / m.l_y
    H = m.holdup / nu
    z = pr["z"]
    d = m.z_b + H - z
    f1, f2, f4 = (float(f(nu, m.en, 0.62)) for f in (c.f1, c.f2, c.f4))
    assert z[0] == m.z_b and z[-1] == pytest.approx(m.z_b + H, rel=1e-14) and len(z) == 51
    assert np.allclose(pr["p"], nu * d * math.cos(th), rtol=1e-12, atol=1e-13)
    assert np.allclose(pr["s"], nu * d * math.sin(th) - k * nu * d**2 * math.cos(th), rtol=1e-10, atol=1e-12)
    T = nu * d * math.cos(th) / f1
    assert np.allclose(pr["T"], T, rtol=1e-10, atol=1e-14)
    du = (nu / f2) * math.sqrt(f1 / (nu * math.cos(th))) * (
        math.sin(th) * (2 / 3) * (H**1.5 - d**1.5) - k * math.cos(th) * (2 / 5) * (H**2.5 - d**2.5))
    assert np.allclose(pr["u"] - pr["u"][0], du, rtol=1e-10, atol=1e-12)
    dTdz = (T[-1] - T[0]) / (z[-1] - z[0])
    assert np.allclose(pr["Q"], -f4 * np.sqrt(T) * dTdz, rtol=1e-10, atol=1e-14)
    assert np.all(pr["nu"] == nu)


def test_profile_resolution_default_and_requested():
    # n_points is the number of grid points from base to surface: 201 by default (the signature's
    # documented value), and what the caller asks for, through solve too.
    m = EKTModel(en=0.7, theta_deg=26.0)
    assert len(algebraic.profile(m, 0.53)["z"]) == 201
    assert len(algebraic.solve(m).profile["z"]) == 201
    for n in (3, 7, 2001):
        r = algebraic.solve(m, n_points=n)
        assert r.ok and all(len(v) == n for v in r.profile.values())


# ---------------------------------------------------------------- solve: the result a user reads
def test_solve_rejects_bad_arguments_with_named_messages():
    m = EKTModel(en=0.7, theta_deg=26.0)
    with pytest.raises(ValueError, match="inversion must be 'dense' or 'full'"):
        algebraic.solve(m, inversion="Dense")
    for n in (2, 10**6 + 1):  # just outside 3 <= n_points <= 1e6
        with pytest.raises(ValueError, match="n_points must satisfy 3 <= n_points <= 1e6"):
            algebraic.solve(m, n_points=n)
    # the ends themselves are allowed (1e6 points: ~0.3 s)
    assert len(algebraic.solve(m, n_points=3).profile["z"]) == 3
    assert len(algebraic.solve(m, n_points=10**6).profile["z"]) == 10**6


@pytest.mark.parametrize("inversion", ["dense", "full"])
def test_solve_ok_result_fields(inversion):
    # e_n = 0.7, 26°: eq. 45 gives 0.5305 (reference table); the full relation a different, denser ν.
    m = EKTModel(en=0.7, theta_deg=26.0)
    t0 = time.perf_counter()
    r = algebraic.solve(m, inversion=inversion)
    elapsed = time.perf_counter() - t0
    assert r.status == "ok" and r.route == "algebraic" and r.model == m.to_dict()
    nu45, nuf = r.extra["nu_eq45"], r.extra["nu_full"]
    assert nu45 == pytest.approx(0.5305, abs=5e-5)  # table printed to 4 decimals
    assert float(algebraic.stress_ratio_full(m, nuf)) == pytest.approx(TAN(m), rel=1e-12)
    assert abs(nuf - nu45) > 0.01  # the two relations differ by ~0.02 here: the choice is visible
    nu = nu45 if inversion == "dense" else nuf
    assert r.extra["inversion"] == inversion and r.extra["nu"] == nu and np.all(r.profile["nu"] == nu)
    assert r.message == f"uniform nu = {nu:.5f} from the {inversion} s/p = tan(theta) relation"
    # thickness h − z_b = M/ν (mass hold-up of a uniform layer), Q_b = −f4 T_b^½ T′ = f4 T_b^{3/2}/H
    # with T_b = ν H cos θ / f1 (T falls linearly to 0 over H). Rounding only.
    H = m.holdup / nu
    assert r.extra["thickness"] == pytest.approx(H, rel=1e-12)
    T_b = nu * H * math.cos(m.theta) / float(c.f1(nu, m.en))
    assert r.extra["Q_b"] == pytest.approx(float(c.f4(nu, m.en)) * T_b**1.5 / H, rel=1e-10)
    # wall time: positive (a solve takes microseconds at least) and within the measured interval
    assert 0 < r.wall_time_s <= elapsed


@pytest.mark.parametrize("inversion", ["dense", "full"])
def test_solve_no_steady_state_result_fields(inversion):
    # e_n = 0.7 at 40°: above both θ_max (31.4°) and the dilute limit of the full relation
    # (35.8°): no root. The message gives tan θ and the largest s/p of the full relation (in the
    # dilute limit, here at its first sample ν = 1e-3; oracle: a fine scan), the physics in words.
    m = EKTModel(en=0.7, theta_deg=40.0)
    t0 = time.perf_counter()
    r = algebraic.solve(m, inversion=inversion)
    elapsed = time.perf_counter() - t0
    assert r.status == "no_steady_state" and r.route == "algebraic" and r.model == m.to_dict()
    assert r.profile == {}
    sp_max = float(np.max(algebraic.stress_ratio_full(m, np.linspace(1e-3, m.nu_c - 1e-6, 100001))))
    assert r.message == (f"s/p = tan(theta) = {TAN(m):.4f} has no root in (0, nu_c) ({inversion} relation; "
                         f"max s/p on the full relation = {sp_max:.4f}): no steady uniform flow, the flow accelerates")
    assert r.extra == {"inversion": inversion, "nu_eq45": None, "nu_full": None, "reason": "no_root"}
    assert 0 < r.wall_time_s <= elapsed


def test_theta_max_names_its_limit():
    # the label a report prints beside θ_max: why the closed form ends there
    out = algebraic.theta_max(EKTModel(en=0.7, theta_deg=20.0))
    assert out["limit"] == "nu -> 0.49 (edge of eq. 44's validity)"
    # θ_max = atan of eq. 44 at ν = 0.49, where eq. 44 is its prefactor [a]^½
    m = EKTModel(en=0.7, theta_deg=20.0)
    assert out["theta_max"] == pytest.approx(math.degrees(math.atan(eq44(0.49, 0.7, m.eps, m.nu_c))), rel=1e-13)
