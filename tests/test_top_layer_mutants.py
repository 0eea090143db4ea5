"""The measured top of the collisional layer (harness/top_layer.py) at its edges: the branches,
defaults and error propagation that tests/test_top_layer.py does not pin, each against a value
worked out by hand from the synthetic profile's formulas or from the module docstring's
definitions (eqs. 18-20 and 36-38 of the paper), never from this code's output.

Units d = rho_p = g = 1. The synthetic profiles are piecewise linear in z on a dyadic grid
(dz = 0.25): linear interpolation and the trapezoid rule are exact on them, so every expected
number below is exact up to floating-point rounding (tolerances 1e-12 absolute / relative, a few
hundred ulps of the O(1-10) numbers involved, unless stated otherwise).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harness.top_layer import balance_at, measured_top, top_heights, top_table, values_at, width_ladder

TH = 26.0
TT = math.tan(math.radians(TH))
RND = 1e-12  # rounding only (see the module docstring)

Z = np.arange(81) * 0.25  # 0 .. 20, dz = 0.25 (exact in binary)


def ramp(h=20.0, empty_above=False):
    """A base layer where nu rises 0.3 -> 0.6 over 0 <= z <= 2 (the densest point, z = 2), then nu
    falls linearly to 0 at z = h: nu = 0.6 (h - z)/(h - 2). T = 0.1 + 0.02 z; p = 0.013 (h - z), so
    p = 0.039 at z = h - 3; s = p/2; Qz = -0.01 + 0.001 z; prod = 0.02 + 0.001 z and
    Gamma = 0.03 - 0.0005 z (so prod - Gamma = -0.01 + 0.0015 z); constant standard errors.
    With ``empty_above`` every column is NaN above z = h (empty bins above the free surface)."""
    z = Z.copy()
    nu = np.where(z <= 2.0, 0.3 + 0.15 * z, 0.6 * (h - z) / (h - 2.0))
    T = 0.1 + 0.02 * z
    p = 0.013 * (h - z)
    cols = {"z": z, "nu": nu, "T": T, "Txx": 1.2 * T, "Tyy": 0.9 * T, "Tzz": 0.9 * T, "p": p, "s": 0.5 * p,
            "Qz": -0.01 + 0.001 * z, "szz": p.copy(), "prod": 0.02 + 0.001 * z, "Gamma": 0.03 - 0.0005 * z}
    se = {"nu": 0.002, "T": 0.003, "Txx": 0.001, "Tyy": 0.001, "Tzz": 0.001, "p": 0.0004, "s": 0.0002,
          "Qz": 0.0005, "prod": 0.003, "Gamma": 0.004}
    cols.update({f"{k}_se": np.full_like(z, v) for k, v in se.items()})
    if empty_above:
        for k in cols:
            if k != "z":
                cols[k] = np.where(z > h, np.nan, cols[k])
    return cols


def uniform(**vals):
    """A profile with every column constant in z (interpolation returns the constant exactly)."""
    z = np.linspace(0.0, 10.0, 11)
    return {"z": z, **{k: np.full_like(z, v) for k, v in vals.items()}}


# ------------------------------------------------------------------ placements and crossings
def test_default_placement_and_fraction_reach_the_crossing():
    prof = ramp()
    # measured_top's default placement is "pressure": p = 0.013 (20 - z) = 0.039 at z = 17
    top = measured_top(prof, TH, nu_core=0.6)
    assert top["z_t"] == pytest.approx(17.0, abs=RND) and top["p_t"] == pytest.approx(0.039, abs=RND)
    assert top["nu_t"] == pytest.approx(0.6 * 3.0 / 18.0, abs=RND) and top["T_t"] == pytest.approx(0.44, abs=RND)
    # the fraction is passed on: nu = 0.25 x 0.6 = 0.15 = 0.6 (20 - z)/18 at z = 15.5
    top = measured_top(prof, TH, nu_core=0.6, placement="nu_fraction", fraction=0.25)
    assert top["z_t"] == pytest.approx(15.5, abs=RND) and top["nu_t"] == pytest.approx(0.15, abs=RND)


def test_top_table_passes_nu_core_and_fraction_and_labels_each_definition():
    rows = {r["placement"]: r for r in top_table(ramp(), TH, nu_core=0.6, fraction=0.25)}
    # the definitions the module docstring gives for each placement
    assert rows["pressure"]["definition"] == "p = 0.039"
    assert rows["mean_free_path"]["definition"] == "d/(6 sqrt2 nu) = T/g"
    assert rows["nu_fraction"]["definition"] == "nu = 0.25 nu_core"
    assert rows["nu_fraction"]["z_t"] == pytest.approx(15.5, abs=RND)  # nu = 0.25 x 0.6 (above)
    assert rows["pressure"]["z_t"] == pytest.approx(17.0, abs=RND)


def test_a_crossing_between_the_two_highest_points_is_found():
    # nu_core = 0.6, fraction = 0.01 -> nu = 0.006 = 0.6 (20 - z)/18 at z = 19.82, between the
    # last two grid points 19.75 and 20
    z_t = top_heights(ramp(), nu_core=0.6, fraction=0.01)["nu_fraction"]
    assert z_t == pytest.approx(19.82, abs=RND)


def test_touching_the_level_without_passing_below_it_is_no_crossing():
    """The docstring's crossing is from f < 0 above to f >= 0 below: a profile that ends exactly
    at the level (nu = 0.25 = 0.5 x 0.5 at the highest point, above it everywhere else) has none."""
    prof = ramp()
    prof["nu"] = np.where(Z <= 2.0, prof["nu"], 0.6 - 0.35 * (Z - 2.0) / 18.0)  # 0.6 -> 0.25 at z = 20
    assert prof["nu"][-1] == 0.25
    assert math.isnan(top_heights(prof, nu_core=0.5, fraction=0.5)["nu_fraction"])
    # a level just above the end value is crossed: nu = 0.6 - 0.35 (z - 2)/18 = 0.26 at
    # z = 2 + 18 x 0.34/0.35
    assert top_heights(prof, nu_core=0.52, fraction=0.5)["nu_fraction"] == pytest.approx(2 + 18 * 0.34 / 0.35,
                                                                                          abs=RND)


def test_a_dip_below_the_densest_point_is_not_the_top():
    """The top is the highest crossing *above the densest point*: a profile whose nu never falls
    to half the core value above its densest point has no such top, even though a dip in the
    base layer (nu 0.5 -> 0.2 -> 0.6 over 0 <= z <= 2) crosses that level."""
    prof = ramp()
    prof["nu"] = np.interp(Z, [0.0, 1.0, 2.0, 20.0], [0.5, 0.2, 0.6, 0.4])
    assert math.isnan(top_heights(prof, nu_core=0.6, fraction=0.5)["nu_fraction"])


@pytest.mark.parametrize("fraction", [0.0, 1.0, 1.5, -0.2])
def test_fraction_outside_the_open_unit_interval_is_refused(fraction):
    with pytest.raises(ValueError, match=r"fraction must be in \(0, 1\)"):
        top_heights(ramp(), 0.6, fraction)


@pytest.mark.parametrize("nu_core", [0.0, -0.5, math.inf])
def test_nu_core_must_be_finite_and_positive(nu_core):
    with pytest.raises(ValueError, match="nu_core must be a finite number > 0"):
        top_heights(ramp(), nu_core)


@pytest.mark.parametrize("theta", [0.0, 90.0, 90.5])
def test_inclination_outside_zero_to_ninety_degrees_is_refused(theta):
    with pytest.raises(ValueError, match=r"theta_deg must be in \(0, 90\)"):
        values_at(ramp(), 17.0, theta)


def test_shallow_inclinations_inside_the_range_are_accepted():
    v = values_at(ramp(), 17.0, 0.5)  # 0 < 0.5 < 90: allowed
    # s = p/2 at every height: s/(p tan theta) = 1/(2 tan 0.5 deg)
    assert v["s_over_ptan"] == pytest.approx(0.5 / math.tan(math.radians(0.5)), rel=RND)


# ------------------------------------------------------------------ values and their errors
def propagated(f, x, sig, rel_step=1e-6):
    """First-order error of f(x) for independent inputs x_i with errors sig_i, the derivatives by
    central differences (an oracle independent of the module's closed forms)."""
    total = 0.0
    for i, (xi, si) in enumerate(zip(x, sig)):
        h = rel_step * abs(xi)
        up, dn = list(x), list(x)
        up[i], dn[i] = xi + h, xi - h
        total += ((f(*up) - f(*dn)) / (2 * h) * si) ** 2
    return math.sqrt(total)


@settings(max_examples=60, deadline=None)
@given(nu=st.floats(0.02, 0.6), T=st.floats(0.02, 2.0), p=st.floats(0.005, 2.0), s=st.floats(0.001, 1.0),
       Q=st.floats(1e-3, 1.0), q_sign=st.sampled_from([-1.0, 1.0]), theta=st.floats(5.0, 60.0),
       r=st.lists(st.one_of(st.just(0.0), st.floats(1e-4, 0.2)), min_size=5, max_size=5))
def test_ratio_errors_are_first_order_propagation_of_independent_inputs(nu, T, p, s, Q, q_sign, theta, r):
    """The ratios eqs. 36-38 predict to be 1 (module docstring) and their errors, against the
    formulas typed from the docstring and a finite-difference propagation of the fields' errors
    (relative errors r of nu, T, p, s, Q: 0 or >= 1e-4, so that no squared term underflows)."""
    Q = q_sign * Q
    x = (nu, T, p, s, Q)
    se = tuple(ri * abs(xi) for ri, xi in zip(r, x))
    prof = uniform(nu=nu, T=T, Txx=2.0 * T, Tyy=T, Tzz=T, p=p, s=s, Qz=Q,
                   **{f"{k}_se": e for k, e in zip(("nu", "T", "p", "s", "Qz"), se)})
    v = values_at(prof, 4.3, theta)
    tt = math.tan(math.radians(theta))
    want = {
        "nuT_over_0039": lambda nu, T, p, s, Q: nu * T / 0.039,                          # eq. 36
        "p_over_0039": lambda nu, T, p, s, Q: p / 0.039,                                 # eq. 36, full p
        "s_over_ptan": lambda nu, T, p, s, Q: s / (p * tt),                              # eq. 37
        "s_over_nuTtan": lambda nu, T, p, s, Q: s / (nu * T * tt),                       # eq. 37, nu T
        "Q_over_eq38": lambda nu, T, p, s, Q: Q / (-nu * T ** 1.5 * tt ** 2),            # eq. 38
    }
    for k, f in want.items():
        assert v[k] == pytest.approx(f(*x), rel=1e-12), k  # the same closed form: rounding only
        # central differences with step 1e-6 x on these monomials: truncation ~1e-12 and
        # rounding ~1e-10 relative, so 1e-6 relative is a wide margin; a wrong factor or a dropped
        # term in the module's propagation moves the error by O(1) of that term
        assert v[f"{k}_se"] == pytest.approx(propagated(f, x, se), rel=1e-6, abs=1e-300), k
    assert v["T_anisotropy"] == pytest.approx(0.5, rel=RND)  # Tzz/Txx = T/(2T)


def test_values_without_error_columns_have_zero_errors():
    """A profile without *_se columns: every field's error is 0, and so is every ratio's."""
    prof = uniform(nu=0.3, T=0.2, Txx=0.25, Tyy=0.2, Tzz=0.15, p=0.039, s=0.02, Qz=-0.005)
    v = values_at(prof, 3.0, TH)
    for k in ("nu", "T", "Txx", "Tyy", "Tzz", "p", "s", "Q"):
        assert v[f"{k}_t_se"] == 0.0, k
    for k in ("nuT_over_0039", "p_over_0039", "s_over_ptan", "s_over_nuTtan", "Q_over_eq38"):
        assert v[f"{k}_se"] == 0.0, k
    assert v["p_over_0039"] == pytest.approx(1.0, rel=RND)


def test_zero_shear_and_zero_flux_give_zero_ratios():
    """s_t = 0 or Q_t = 0 (the measured top flux changes sign near the top: DEM's points up,
    eq. 38's down) are values, not errors: the ratios are 0."""
    prof = uniform(nu=0.3, T=0.2, Txx=0.25, Tyy=0.2, Tzz=0.15, p=0.039, s=0.0, Qz=0.0,
                   s_se=0.001, Qz_se=0.002, p_se=0.001)
    v = values_at(prof, 3.0, TH)
    assert v["s_over_ptan"] == 0.0 and v["s_over_nuTtan"] == 0.0 and v["Q_over_eq38"] == 0.0


def test_error_of_a_zero_ratio_is_the_numerators_error_over_the_denominator():
    prof = uniform(nu=0.3, T=0.2, Txx=0.25, Tyy=0.2, Tzz=0.15, p=0.039, s=0.0, Qz=0.0,
                   s_se=0.001, Qz_se=0.002)
    v = values_at(prof, 3.0, TH)
    # r = s/(p tan th): dr/ds = 1/(p tan th), dr/dp = -s/(p^2 tan th) = 0 at s = 0
    assert v["s_over_ptan_se"] == pytest.approx(0.001 / (0.039 * TT), rel=RND)
    assert v["Q_over_eq38_se"] == pytest.approx(0.002 / (0.3 * 0.2 ** 1.5 * TT ** 2), rel=RND)


def test_a_zero_denominator_gives_a_non_finite_ratio():
    prof = uniform(nu=0.3, T=0.0, Txx=0.0, Tyy=0.0, Tzz=0.0, p=0.039, s=0.02, Qz=-0.005)
    v = values_at(prof, 3.0, TH)
    # a finite numerator over zero: an infinite ratio with the numerator's sign, an infinite error
    assert v["s_over_nuTtan"] == math.inf and v["Q_over_eq38"] == -math.inf
    assert v["s_over_nuTtan_se"] == math.inf
    # 0/0 has no value at all
    v = values_at(uniform(nu=0.3, T=0.0, Txx=0.0, Tyy=0.0, Tzz=0.0, p=0.039, s=0.0, Qz=0.0), 3.0, TH)
    assert math.isnan(v["s_over_nuTtan"]) and math.isnan(v["Q_over_eq38"])


def test_anisotropy_is_undefined_where_Txx_vanishes():
    prof = uniform(nu=0.3, T=0.2, Txx=0.0, Tyy=0.3, Tzz=0.3, p=0.039, s=0.02, Qz=-0.005)
    assert math.isnan(values_at(prof, 3.0, TH)["T_anisotropy"])


def test_a_profile_with_json_nulls_reads_them_as_empty_bins():
    """A profile written as JSON (NaN -> null, e.g. the empty bins above the free surface) and
    read back as lists: the nulls are NaN, ignored by the crossing, the interpolation away from
    them and the integrals (an empty bin holds nothing). Free surface at h = 18: p = 0.039 at
    z = 15, nu = 0.6 x 3/16 there, m_t = int_15^18 0.6 (18 - z)/16 dz = 0.6 x 4.5/16."""
    prof = ramp(h=18.0, empty_above=True)
    text = json.dumps({k: [None if math.isnan(x) else float(x) for x in v] for k, v in prof.items()})
    lists = json.loads(text)
    assert lists["nu"][-1] is None and lists["nu_se"][-1] is None
    top = measured_top(lists, TH, nu_core=0.6)
    assert top["z_t"] == pytest.approx(15.0, abs=RND) and top["nu_t"] == pytest.approx(0.6 * 3 / 16, abs=RND)
    v = values_at(lists, 15.0, TH)
    assert v["nu_t_se"] == pytest.approx(0.002, abs=RND) and v["Q_t_se"] == pytest.approx(0.0005, abs=RND)
    b = balance_at(lists, 15.0, TH)
    assert b["m_t"] == pytest.approx(0.6 * 4.5 / 16, rel=RND)


# ------------------------------------------------------------------ balances of the layer above
BALANCE_KEYS = {"m_t", "s_t_balance", "szz_t_balance", "Q_t_balance", "Q_t_balance_se", "s_t_over_balance",
                "szz_t_over_balance", "Q_t_minus_balance"}


def test_no_top_gives_every_balance_as_nan():
    b = balance_at(ramp(), math.nan, TH)
    assert set(b) == BALANCE_KEYS and all(math.isnan(x) for x in b.values())


@pytest.mark.parametrize("z_t", [17.0, 16.9])  # on a grid point and between two
def test_mass_and_energy_balance_of_the_layer_above(z_t):
    """Eqs. 18-20 integrated from z_t to the top of the profile (z = 20), by hand on the linear
    fields of `ramp`: m_t = 0.6 (20 - z_t)^2/36; Q_t_balance = -int (prod - Gamma) dz with
    prod - Gamma = -0.01 + 0.0015 z; its error int hypot(0.003, 0.004) dz = 0.005 (20 - z_t)."""
    prof = ramp()
    th = math.radians(TH)
    b = balance_at(prof, z_t, TH)
    assert set(b) == BALANCE_KEYS
    m = 0.6 * (20.0 - z_t) ** 2 / 36.0
    assert b["m_t"] == pytest.approx(m, rel=RND)
    assert b["s_t_balance"] == pytest.approx(m * math.sin(th), rel=RND)
    assert b["szz_t_balance"] == pytest.approx(m * math.cos(th), rel=RND)
    q_bal = -(-0.01 * (20.0 - z_t) + 0.00075 * (20.0**2 - z_t**2))
    assert b["Q_t_balance"] == pytest.approx(q_bal, rel=RND)
    assert b["Q_t_balance_se"] == pytest.approx(0.005 * (20.0 - z_t), rel=RND)
    assert b["Q_t_minus_balance"] == pytest.approx((-0.01 + 0.001 * z_t) - q_bal, rel=RND)
    p = 0.013 * (20.0 - z_t)
    assert b["s_t_over_balance"] == pytest.approx(0.5 * p / (m * math.sin(th)), rel=RND)
    assert b["szz_t_over_balance"] == pytest.approx(p / (m * math.cos(th)), rel=RND)


def test_energy_balance_needs_both_source_columns_and_both_errors():
    prof = ramp()
    only_prod = {k: v for k, v in prof.items() if k != "Gamma"}
    only_gamma = {k: v for k, v in prof.items() if k != "prod"}
    for p in (only_prod, only_gamma):
        b = balance_at(p, 17.0, TH)
        assert math.isnan(b["Q_t_balance"]) and math.isnan(b["Q_t_balance_se"]) and math.isnan(b["Q_t_minus_balance"])
        assert b["m_t"] == pytest.approx(0.15, rel=RND)  # 0.6 x 3^2/36
    for drop in ("prod_se", "Gamma_se"):
        b = balance_at({k: v for k, v in prof.items() if k != drop}, 17.0, TH)
        assert math.isnan(b["Q_t_balance_se"])
        assert b["Q_t_balance"] == pytest.approx(-(-0.03 + 0.00075 * (400.0 - 289.0)), rel=RND)


def test_empty_bins_above_the_free_surface_carry_nothing():
    """NaN in the bins above h = 18 (no particles there) count as 0 in the trapezoid rule: nu, which
    vanishes at h, gives m_t = 0.6 (18 - z_t)^2/32 exactly; a source still non-zero at h (prod -
    Gamma = 0.017, its error 0.005) adds the half cell from h to the first empty bin, where it is 0."""
    prof = ramp(h=18.0, empty_above=True)
    b = balance_at(prof, 15.0, TH)
    assert b["m_t"] == pytest.approx(0.6 * 9.0 / 32.0, rel=RND)
    # int_15^18 (-0.01 + 0.0015 z) dz, then the trapezoid (18, 0.017) -> (18.25, 0)
    assert b["Q_t_balance"] == pytest.approx(-(-0.03 + 0.00075 * (324.0 - 225.0) + 0.25 * 0.017 / 2), rel=RND)
    assert b["Q_t_balance_se"] == pytest.approx(0.005 * 3.0 + 0.25 * 0.005 / 2, rel=RND)


# ------------------------------------------------------------------ the width ladder
def test_width_ladder_skips_missing_widths_and_keeps_the_ladder_order():
    prof = ramp()
    no_p = {k: v for k, v in prof.items() if k != "p"}
    rows = width_ladder({"w1": no_p, "w05": prof, "w01": prof}, TH, nu_core=0.6)
    assert [r["w"] for r in rows] == [0.5, 0.1]  # w1 has no pressure column, w025 is absent
    for r in rows:
        assert r["z_t"] == pytest.approx(17.0, abs=RND)  # p = 0.039 at z = 17 (see `ramp`)
        assert r["m_t"] == pytest.approx(0.15, rel=RND)
        assert r["s_t_balance"] == pytest.approx(0.15 * math.sin(math.radians(TH)), rel=RND)


def test_width_ladder_passes_sidewalls_on():
    rows = width_ladder({"w025": ramp()}, TH, nu_core=0.6, sidewalls=True)
    assert len(rows) == 1 and rows[0]["w"] == 0.25
    # with sidewalls the wall friction carries part of the layer: no shear balance claimed
    assert math.isnan(rows[0]["s_t_balance"]) and math.isnan(rows[0]["s_t_over_balance"])
    assert rows[0]["szz_t_balance"] == pytest.approx(0.15 * math.cos(math.radians(TH)), rel=RND)
