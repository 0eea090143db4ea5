"""The constitutive functions (continuum/constitutive.py) where the other two files do not look:
the tabulation `table` (the report's table of Table 1), and that every public function checks
ν against the ν_c it is given (not the default) before evaluating, with the messages the module
docstring promises. Units d = ρ_p = g = 1.

Oracle: Table 1 (corrected), eqs. 25–27 and 29 re-typed here from
``shared/reference/ekt_equations.md`` in plain Python floats, written independently of
tests/test_constitutive_oracle.py's transcription (two transcriptions that agree with the module
leave no room for one shared slip), and the reference's printed check values.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from continuum import constitutive as c

PI = math.pi


def ref(nu: float, e: float, mu: float = 0.45, nu_c: float = 0.59, nu_f: float = 0.64) -> dict[str, float]:
    """Every function of `c.TABLE_KEYS` at one ν, from ekt_equations.md (e ≡ e_n)."""
    cs = (2 - nu) / (2 * (1 - nu) ** 3)                     # eq. 25
    dcs = (5 - 2 * nu) / (2 * (1 - nu) ** 4)                # its ν-derivative
    x = max(nu - 0.4, 0.0) / (nu_c - 0.4)                   # eq. 26, w = x², zero below 0.4
    w, dw = x * x, 2 * x / (nu_c - 0.4)
    g0 = (1 - w) * cs + w * 2 / (nu_c - nu)
    dg0 = (1 - w) * dcs - dw * cs + dw * 2 / (nu_c - nu) + w * 2 / (nu_c - nu) ** 2
    G = nu * g0
    H = 1 / nu + dg0 / g0
    F = (1 + e) / 2 + 1 / (4 * G)
    J = (1 + e) / 2 + PI / 32 * (5 + 2 * (1 + e) * (3 * e - 1) * G) * (5 + 4 * (1 + e) * G) / (
        (24 - 6 * (1 - e) ** 2 - 5 * (1 - e * e)) * G * G)
    M = (1 + e) / 2 + 9 * PI / (144 * (1 + e) * G * G) * (5 + 3 * G * (2 * e - 1) * (1 + e) ** 2) * (
        5 + 6 * G * (1 + e)) / (16 - 7 * (1 - e))
    N = (96 * nu * (1 - e) / (25 * G * (1 + e)) * (5 + 6 * G * (1 + e)) / (16 + 3 * (1 - e))
         * (20 * nu * H * (5 + 3 * G * (2 * e - 1) * (1 + e) ** 2) / (48 - 21 * (1 - e))
            - e * (1 + e) * G * (1 + nu * H)))
    eps = e - 1.5 * mu * math.exp(-3 * mu)                 # eq. 27
    sq = math.sqrt(PI)
    return {
        "nu": nu, "g0": g0, "dg0": dg0, "G": G, "H": H, "F": F, "J": J, "M": M, "N": N,
        "f0": math.sqrt(2 * J / (15 * (1 - eps * eps)))
        * (26 * (1 - eps) / 15 * max(nu - 0.49, 0.0) / (nu_f - nu) + 1) ** 1.5,   # eq. 29
        "f1": nu + 2 * (1 + e) * nu * nu * g0,
        "f1_nu": 1 + 2 * (1 + e) * (2 * nu * g0 + nu * nu * dg0),
        "f2": 8 * J * nu * G / (5 * sq),
        "f3": 12 / sq * (1 - eps * eps) * nu * G,
        "f4": 4 * M * nu * G / sq,
        "f5": 25 * sq * N / (128 * nu),
    }


# the same closed forms in double precision; near ν_c (g0 ~ 1/(ν_c − ν)) the order of
# operations costs a few more ulps: 1e-11 relative is rounding, and any changed coefficient,
# exponent or argument moves some function by far more (≥ 1e-4 relative at these points)
REL = 1e-11


def assert_row(row: dict, want: dict, where) -> None:
    assert list(row) == list(c.TABLE_KEYS), where  # the documented keys, in the documented order
    for k in c.TABLE_KEYS:
        assert type(row[k]) is float, (k, where)
        assert row[k] == pytest.approx(want[k], rel=REL, abs=1e-14), (k, where)


# ------------------------------------------------------------------ the table
@pytest.mark.parametrize("en,mu,nu_c,nu_f", [(0.7, 0.45, 0.59, 0.64), (0.5, 0.2, 0.62, 0.62),
                                              (0.9, 0.0, 0.59, 0.59), (1.0, 0.1, 0.6, 0.7)])
def test_table_rows_equal_table_1_written_out(en, mu, nu_c, nu_f):
    nus = [0.05, 0.3, 0.4, 0.45, 0.5, 0.55, 0.585]
    rows = c.table(np.array(nus), en, mu, nu_c, nu_f)
    assert len(rows) == len(nus)
    for nu, row in zip(nus, rows):
        assert_row(row, ref(nu, en, mu, nu_c, nu_f), (nu, en, mu, nu_c, nu_f))


def test_table_defaults_are_the_papers_friction_and_fractions():
    """Default μ = 0.45, ν_c = 0.59, ν_f = 0.64 (parameter table and eq. 29 of the reference);
    a scalar ν gives one row. Against the printed check values (e_n = 0.7) to half their last
    printed digit, and against the transcription."""
    printed = {0.30: dict(g0=2.4781, f1=1.0583, f2=0.30494, f3=1.0938, f4=1.1494, f5=1.1549, f0=0.52801),
               0.50: dict(g0=10.494, f1=9.4196, f2=2.4175, f3=12.866, f4=7.458, f5=6.3213, f0=0.47227),
               0.55: dict(g0=34.161, f1=35.684, f2=9.1688, f3=50.677, f4=27.396, f5=28.668, f0=0.81992)}
    for nu, vals in printed.items():
        rows = c.table(nu, 0.7)
        assert len(rows) == 1
        assert_row(rows[0], ref(nu, 0.7), nu)
        for k, v in vals.items():
            digits = len(repr(v).split(".")[1])  # every printed value has its decimals as written
            assert abs(rows[0][k] - v) <= 0.5 * 10.0 ** -digits + 1e-12, (nu, k, rows[0][k], v)


def test_table_lists_accept_plain_sequences():
    rows = c.table([0.2, 0.35], 0.6, 0.3)
    assert [r["nu"] for r in rows] == [0.2, 0.35]
    for r in rows:
        assert_row(r, ref(r["nu"], 0.6, 0.3), r["nu"])


@pytest.mark.parametrize("bad", [[0.3, 0.59], [0.0], [0.3, float("nan")]])
def test_table_refuses_nu_outside_the_open_range(bad):
    with pytest.raises(ValueError, match=r"nu must satisfy 0 < nu < nu_c=0.59"):
        c.table(bad, 0.7)


# ------------------------------------------------------------------ ν_c reaches the range check
NU_ABOVE_DEFAULT = 0.6  # above the default ν_c = 0.59, below ν_c = 0.62


def public_calls(nu, nu_c):
    e, eps = 0.6, c.epsilon(0.6, 0.45)
    return {
        "g0": lambda: c.g0(nu, nu_c), "dg0": lambda: c.dg0(nu, nu_c), "G": lambda: c.G(nu, nu_c),
        "H": lambda: c.H(nu, nu_c), "F": lambda: c.F(nu, e, nu_c), "J": lambda: c.J(nu, e, nu_c),
        "M": lambda: c.M(nu, e, nu_c), "N": lambda: c.N(nu, e, nu_c),
        "f0": lambda: c.f0(nu, e, eps, nu_c, 0.64), "f1": lambda: c.f1(nu, e, nu_c),
        "f1_nu": lambda: c.f1_nu(nu, e, nu_c), "f2": lambda: c.f2(nu, e, nu_c),
        "f3": lambda: c.f3(nu, eps, nu_c), "f4": lambda: c.f4(nu, e, nu_c), "f5": lambda: c.f5(nu, e, nu_c),
    }


@pytest.mark.parametrize("name", sorted(public_calls(0.3, 0.59)))
def test_every_function_checks_nu_against_the_nu_c_it_is_given(name):
    """ν = 0.6 lies inside (0, ν_c) for ν_c = 0.62 and outside for the default 0.59: accepted with
    the given ν_c (and equal to Table 1 there), refused naming ν_c = 0.59 by default."""
    got = float(public_calls(NU_ABOVE_DEFAULT, 0.62)[name]())
    assert got == pytest.approx(ref(NU_ABOVE_DEFAULT, 0.6, 0.45, 0.62)[name], rel=REL)
    with pytest.raises(ValueError, match=r"nu must satisfy 0 < nu < nu_c=0.59; got 0.6"):
        public_calls(NU_ABOVE_DEFAULT, 0.59)[name]()


def test_functions_checks_nu_against_its_nu_c():
    eps = c.epsilon(0.6, 0.45)
    f = c.functions(NU_ABOVE_DEFAULT, 0.6, eps, 0.62, 0.64)
    want = ref(NU_ABOVE_DEFAULT, 0.6, 0.45, 0.62, 0.64)
    for k in ("f0", "f1", "f1_nu", "f2", "f3", "f4", "f5"):
        assert float(f[k]) == pytest.approx(want[k], rel=REL), k
    with pytest.raises(ValueError, match=r"nu_c=0.59"):
        c.functions(NU_ABOVE_DEFAULT, 0.6, eps)
    rows = c.table([NU_ABOVE_DEFAULT], 0.6, 0.45, 0.62, 0.64)
    assert_row(rows[0], want, "table at nu_c = 0.62")


@settings(max_examples=40, deadline=None)
@given(nu_c=st.floats(0.41, 0.66), frac=st.floats(0.01, 0.99), en=st.floats(0.2, 1.0), mu=st.floats(0.0, 1.0))
def test_table_everywhere_in_the_domain(nu_c, frac, en, mu):
    """Any ν_c in (0.4, 1) allowed by the check, ν anywhere in (0, ν_c), ν_f = max(ν_c, 0.64)."""
    nu = frac * nu_c
    nu_f = max(nu_c, 0.64)
    if en - 1.5 * mu * math.exp(-3 * mu) >= 1.0:  # ε = 1 (e_n = 1, μ = 0): f0 undefined, refused
        with pytest.raises(ValueError, match="f0 needs eps < 1"):
            c.table([nu], en, mu, nu_c, nu_f)
        return
    # ν_f = ν_c puts f0's pole at ν_c: 1e-9 relative leaves room for its rounding at ν → ν_c
    row = c.table([nu], en, mu, nu_c, nu_f)[0]
    want = ref(nu, en, mu, nu_c, nu_f)
    for k in c.TABLE_KEYS:
        assert row[k] == pytest.approx(want[k], rel=1e-9, abs=1e-13), k


# ------------------------------------------------------------------ messages
def test_messages_name_the_argument_and_its_range():
    """The module docstring: out-of-domain values raise ValueError naming the argument and its
    allowed range (the first offending value is quoted)."""
    with pytest.raises(ValueError, match=r"^nu must satisfy 0 < nu < nu_c=0.59; got -0.25$"):
        c.check_nu(np.array([[0.1, 0.2], [-0.25, 0.7]]))
    with pytest.raises(ValueError, match=r"^phi must satisfy 0 < phi < nu_c=0.6; got 0.6$"):
        c.check_nu(0.6, 0.6, name="phi")
    with pytest.raises(ValueError, match=r"^nu_f must satisfy nu_c=0.59 <= nu_f < 1; got 0.58$"):
        c.f0(0.5, 0.7, 0.5, nu_f=0.58)
    with pytest.raises(ValueError, match=r"^nu_f must satisfy nu_c=0.59 <= nu_f < 1; got 1.0$"):
        c.functions(0.5, 0.7, 0.5, nu_f=1.0)
    with pytest.raises(ValueError, match=r"^en \(restitution\) must satisfy 0 < en <= 1; got 1.5$"):
        c.table([0.3], 1.5)
    with pytest.raises(ValueError, match=r"^mu \(friction\) must satisfy 0 <= mu <= 10; got 11.0$"):
        c.table([0.3], 0.7, 11.0)
    with pytest.raises(ValueError, match=r"^eps \(effective restitution\) must satisfy -1 < eps <= 1; got -1.0$"):
        c.functions(0.3, 0.7, -1.0)
    with pytest.raises(ValueError, match=r"^f0 needs eps < 1 \(eps = 1 means no dissipation, an infinite "
                                         r"correlation length\)$"):
        c.functions(0.3, 0.7, 1.0)
