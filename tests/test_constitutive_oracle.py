"""The constitutive functions against an independent transcription of ``ekt_equations.md``
(Table 1 corrected, eqs. 25–29), for e_n = 0.5, 0.6 and 0.7 — and the printed check values at
half their last printed digit. Units d = ρ_p = g = 1.

The module `continuum.constitutive` is the code every route calls; a coefficient slipped there
would move every route together and no cross-check between routes would see it. Here each
function is written out again from the reference text, term by term.
"""

from __future__ import annotations

import math
from decimal import Decimal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from continuum import constitutive as c

NU_C, NU_F = 0.59, 0.64


def eps_ref(en, mu):  # eq. 27 as the parameter table prints it
    return en - 1.5 * mu * math.exp(-3 * mu)


def g0_ref(nu, nu_c=NU_C):
    fcs = (2 - nu) / (2 * (1 - nu) ** 3)
    if nu <= 0.4:
        return fcs
    w = ((nu - 0.4) / (nu_c - 0.4)) ** 2
    return (1 - w) * fcs + w * 2 / (nu_c - nu)


def dg0_ref(nu, nu_c=NU_C):
    fcs = (2 - nu) / (2 * (1 - nu) ** 3)
    dfcs = (5 - 2 * nu) / (2 * (1 - nu) ** 4)  # d/dν of (2 − ν)/[2(1 − ν)³]
    if nu <= 0.4:
        return dfcs
    w = ((nu - 0.4) / (nu_c - 0.4)) ** 2
    dw = 2 * (nu - 0.4) / (nu_c - 0.4) ** 2
    return (1 - w) * dfcs - dw * fcs + dw * 2 / (nu_c - nu) + w * 2 / (nu_c - nu) ** 2


def table1(nu, e, mu=0.45, nu_c=NU_C, nu_f=NU_F):
    g = g0_ref(nu, nu_c)
    G = nu * g
    H = 1 / nu + dg0_ref(nu, nu_c) / g
    F = (1 + e) / 2 + 1 / (4 * G)
    J = (1 + e) / 2 + (math.pi / 32) * (5 + 2 * (1 + e) * (3 * e - 1) * G) * (5 + 4 * (1 + e) * G) / (
        (24 - 6 * (1 - e) ** 2 - 5 * (1 - e ** 2)) * G ** 2)
    M = (1 + e) / 2 + 9 * math.pi / (144 * (1 + e) * G ** 2) * (5 + 3 * G * (2 * e - 1) * (1 + e) ** 2) * (
        5 + 6 * G * (1 + e)) / (16 - 7 * (1 - e))
    N = (96 * nu * (1 - e) / (25 * G * (1 + e)) * (5 + 6 * G * (1 + e)) / (16 + 3 * (1 - e))
         * (20 * nu * H * (5 + 3 * G * (2 * e - 1) * (1 + e) ** 2) / (48 - 21 * (1 - e))
            - e * (1 + e) * G * (1 + nu * H)))
    eps = eps_ref(e, mu)
    f1 = 4 * nu * G * F
    f2 = 8 * J * nu * G / (5 * math.sqrt(math.pi))
    f3 = 12 / math.sqrt(math.pi) * (1 - eps ** 2) * nu * G
    f4 = 4 * M * nu * G / math.sqrt(math.pi)
    f5 = 25 * math.sqrt(math.pi) * N / (128 * nu)
    f0 = math.sqrt(2 * J / (15 * (1 - eps ** 2))) * (26 * (1 - eps) / 15 * max(nu - 0.49, 0) / (nu_f - nu) + 1) ** 1.5
    return dict(g0=g, G=G, F=F, J=J, M=M, N=N, f0=f0, f1=f1, f2=f2, f3=f3, f4=f4, f5=f5, eps=eps)


def module(nu, e, mu=0.45):
    eps = c.epsilon(e, mu)
    f = c.functions(nu, e, eps)
    return {**{k: float(np.asarray(v)) for k, v in f.items()}, "g0": float(c.g0(nu)), "G": float(c.G(nu)),
            "F": float(c.F(nu, e)), "J": float(c.J(nu, e)), "M": float(c.M(nu, e)), "N": float(c.N(nu, e)),
            "eps": eps}


@pytest.mark.parametrize("en", [0.5, 0.6, 0.7])
@pytest.mark.parametrize("nu", [0.05, 0.2, 0.35, 0.4, 0.45, 0.49, 0.5, 0.55, 0.58])
def test_every_function_equals_its_transcription(en, nu):
    ref, got = table1(nu, en), module(nu, en)
    for k, v in ref.items():
        # the same closed forms in double precision: agreement to rounding (1e-11 relative leaves
        # room for the order of operations near ν_c, where g0 ~ 1/(ν_c − ν))
        assert got[k] == pytest.approx(v, rel=1e-11, abs=1e-14), (k, nu, en)


@settings(max_examples=200, deadline=None)
@given(nu=st.floats(0.01, 0.585), en=st.floats(0.2, 0.99))
def test_transcription_everywhere(nu, en):
    ref, got = table1(nu, en), module(nu, en)
    for k in ("f0", "f1", "f2", "f3", "f4", "f5"):
        assert got[k] == pytest.approx(ref[k], rel=1e-10, abs=1e-13), k


CHECK = {  # e_n = 0.7, ε = 0.52501 (ekt_equations.md), strings to keep the printed digits
    "0.30": dict(g0="2.4781", f1="1.0583", f2="0.30494", f3="1.0938", f4="1.1494", f5="1.1549", f0="0.52801"),
    "0.50": dict(g0="10.494", f1="9.4196", f2="2.4175", f3="12.866", f4="7.458", f5="6.3213", f0="0.47227"),
    "0.55": dict(g0="34.161", f1="35.684", f2="9.1688", f3="50.677", f4="27.396", f5="28.668", f0="0.81992"),
}


@pytest.mark.parametrize("nu", sorted(CHECK))
def test_check_values_to_half_their_last_printed_digit(nu):
    got = module(float(nu), 0.7)
    assert got["eps"] == pytest.approx(0.52501, abs=5e-6)
    for k, printed in CHECK[nu].items():
        half = 0.5 * 10.0 ** Decimal(printed).as_tuple().exponent  # half a unit of the last digit
        assert abs(got[k] - float(printed)) <= half + 1e-12, (k, got[k], printed)


def test_a_four_percent_change_of_one_J_coefficient_is_caught():
    """Negative control: the transcription with 5 → 5.2 in J's first bracket differs from the
    module by far more than the tolerance above."""
    nu, e = 0.5, 0.7
    g = g0_ref(nu)
    G = nu * g
    J_bad = (1 + e) / 2 + (math.pi / 32) * (5.2 + 2 * (1 + e) * (3 * e - 1) * G) * (5 + 4 * (1 + e) * G) / (
        (24 - 6 * (1 - e) ** 2 - 5 * (1 - e ** 2)) * G ** 2)
    assert abs(J_bad / float(c.J(nu, e)) - 1) > 1e-5


# ------------------------------------------------------------------ properties
@settings(max_examples=60, deadline=None)
@given(en=st.floats(0.2, 0.99), mu=st.floats(0.0, 1.0))
def test_f0_is_continuous_at_the_switch(en, mu):
    """f0's bracket switches on at ν = 0.49 (max(ν − 0.49, 0)): no jump there."""
    eps = c.epsilon(en, mu)
    lo, hi = (float(c.f0(0.49 + d, en, eps)) for d in (-1e-9, 1e-9))
    assert hi == pytest.approx(lo, rel=1e-7)


@pytest.mark.parametrize("en,onset", [(0.5, 0.469), (0.6, 0.529)])
def test_f5_turns_negative_in_the_dense_core(en, onset):
    """The ν′ term of eq. 24 changes sign: f5 < 0 above ν ≈ 0.469 (e_n 0.5) and ≈ 0.529 (0.6),
    because N's bracket 20νH[…]/(48 − 21(1 − e)) − e(1 + e)G(1 + νH) turns negative (measured on
    a 0.0001 grid; the transcription above gives the same); never for e_n 0.7 below ν_c."""
    nu = np.linspace(0.30, 0.585, 2851)
    f5 = np.asarray(c.f5(nu, en))
    assert np.all(f5[nu < onset - 0.002] > 0) and np.all(f5[nu > onset + 0.002] < 0)
    assert np.all(np.asarray(c.f5(nu, 0.7)) > 0)


@pytest.mark.parametrize("name,power", [("f1", 1), ("f2", 1), ("f3", 1), ("f4", 1), ("f5", 2)])
def test_singular_rates_at_nu_c(name, power):
    """As ν → ν_c, g0 ~ 2/(ν_c − ν) (eq. 26), so G, f1 = 4νGF, f2 ∝ JG, f3 ∝ G and f4 ∝ MG grow as
    (ν_c − ν)^−1 (J, F, M tend to constants), while f5 ∝ N/ν with N ∝ G H grows as (ν_c − ν)^−2
    (H = 1/ν + g0′/g0 ~ 1/(ν_c − ν)). Log-log slope between 1e-5 and 1e-6 from ν_c."""
    eps = c.epsilon(0.7, 0.45)
    v = [float(np.asarray(c.functions(NU_C - d, 0.7, eps)[name])) for d in (1e-5, 1e-6)]
    assert math.log10(v[1] / v[0]) == pytest.approx(power, abs=0.01)


@settings(max_examples=60, deadline=None)
@given(nu=st.floats(0.05, 0.58))
def test_no_dissipation_without_inelasticity(nu):
    """ε → 1 ⇒ f3 = (12/√π)(1 − ε²)νG → 0 (elastic, frictionless collisions dissipate nothing)."""
    assert float(c.f3(nu, 1.0)) == 0.0
    assert float(c.f3(nu, 1.0 - 1e-8)) == pytest.approx(12 / math.sqrt(math.pi) * 2e-8 * nu * float(c.G(nu)), rel=1e-6)


@pytest.mark.parametrize("nu_c", [0.59, 0.62])
@pytest.mark.parametrize("nu", [0.3, 0.45, 0.57])
def test_each_public_function_with_another_nu_c(nu, nu_c):
    """Every public function takes ν_c and passes it on (a ν_c dropped somewhere would give
    the default's value): against the transcription at ν_c = 0.62 as at 0.59."""
    e, mu = 0.6, 0.45
    eps = c.epsilon(e, mu)
    ref = table1(nu, e, mu, nu_c=nu_c)
    got = {"g0": c.g0(nu, nu_c), "G": c.G(nu, nu_c), "F": c.F(nu, e, nu_c), "J": c.J(nu, e, nu_c),
           "M": c.M(nu, e, nu_c), "N": c.N(nu, e, nu_c), "f0": c.f0(nu, e, eps, nu_c), "f1": c.f1(nu, e, nu_c),
           "f2": c.f2(nu, e, nu_c), "f3": c.f3(nu, eps, nu_c), "f4": c.f4(nu, e, nu_c), "f5": c.f5(nu, e, nu_c)}
    for k, v in got.items():
        assert float(v) == pytest.approx(ref[k], rel=1e-11), k
    assert float(c.dg0(nu, nu_c)) == pytest.approx(dg0_ref(nu, nu_c), rel=1e-11)
    g = g0_ref(nu, nu_c)
    assert float(c.H(nu, nu_c)) == pytest.approx(1 / nu + dg0_ref(nu, nu_c) / g, rel=1e-11)
    assert float(c.f1_nu(nu, e, nu_c)) == pytest.approx(1 + 2 * (1 + e) * (2 * nu * g + nu ** 2 * dg0_ref(nu, nu_c)),
                                                        rel=1e-11)
    f = c.functions(nu, e, eps, nu_c)
    assert float(f["f2"]) == pytest.approx(ref["f2"], rel=1e-11)


def test_the_ranges_are_exactly_as_stated():
    """The checks' boundaries (the message states them: an open or closed end matters)."""
    for ok in (0.4 + 1e-9, 0.999):
        c.check_nu(0.1, ok)
    for bad in (0.4, 1.0, 1.5):
        with pytest.raises(ValueError, match="nu_c must satisfy 0.4 < nu_c < 1"):
            c.check_nu(0.1, bad)
    with pytest.raises(ValueError, match=r"nu must satisfy 0 < nu < nu_c=0.59; got 0.6"):
        c.check_nu(np.array([0.2, 0.6]))
    with pytest.raises(ValueError, match=r"got 0.7"):
        c.check_nu(0.7)
    assert c.check_nu([0.2, 0.3]).dtype == float and c.check_nu(np.array([1, 0], dtype=object)[:1] * 0.1).dtype == float
    c.check_eps(1.0)
    c.check_eps(-1.0 + 1e-9)
    for bad in (-1.0, -1.5, 1.0 + 1e-9):
        with pytest.raises(ValueError):
            c.check_eps(bad)
    c.check_mu(10.0)
    for bad in (-1e-9, 10.0 + 1e-9, 10.5):
        with pytest.raises(ValueError):
            c.check_mu(bad)
    with pytest.raises(ValueError, match=r"f0 needs eps < 1 \(eps = 1 means no dissipation"):
        c.f0(0.5, 0.7, 1.0)
    with pytest.raises(ValueError):
        c.f0(0.5, 0.7, 1.5)
    c.f0(0.5, 0.7, 0.5, nu_f=0.999)
    for bad in (1.0, 1.5):
        with pytest.raises(ValueError):
            c.f0(0.5, 0.7, 0.5, nu_f=bad)
