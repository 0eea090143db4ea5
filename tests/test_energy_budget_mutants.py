"""The energy budget (harness/energy_budget.py, paper eq. 20) on profiles whose every term has a
closed form: fields linear in z. For a linear field the trapezoid rule and the linear interpolation
at the end points are exact, so each reported number (integrals, residuals, their standard errors,
the pointwise closure) is known by hand, independently of the code, to rounding. The threshold
tests use dyadic numbers, for which the arithmetic is exact, so "exactly at k standard errors" is
exact too.

Units d = rho_p = g = 1; Q > 0 upward (eq. 24). The error propagation checked here is the one the
module docstring states: terms independent, errors at different heights fully correlated.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harness.energy_budget import K_CLOSE, Z_B, energy_budget

Z = np.linspace(0.0, 12.0, 25)  # dz = 0.5: a spacing != 1, so derivatives and integrals see it


def I(c, a, b):  # noqa: E743 - the integral of c0 + c1 z over [a, b]
    return c[0] * (b - a) + c[1] * (b * b - a * a) / 2.0


def lin(c, z):
    return c[0] + c[1] * np.asarray(z, float)


# coefficients (value at 0, slope) of every column; the *_se of P, G, S are constants
BASE = dict(Qz=(-0.30, 0.05), prod=(0.9, -0.04), Gamma=(0.7, -0.04), dEf_dt=(0.02, 0.003),
            Qz_se=(0.011, 0.0023), prod_se=0.013, Gamma_se=0.017, dEf_dt_se=0.007,
            budget_defect=(0.004, 0.012), budget_defect_se=(0.009, 0.0017), Gamma_base=(0.8, -0.05),
            s=(2.0, -0.15), vx=(1.1, 0.6), gamma_dot=0.6)


def make(coef, keys, z=Z):
    out = {"z": np.array(z, float)}
    for k in keys:
        v = coef[k]
        out[k] = lin(v, z) if isinstance(v, tuple) else np.full(len(z), float(v))
    return out


def oracle(coef, keys, z_b, z_t, k=K_CLOSE, z=Z):
    """Every number energy_budget reports, in closed form for linear columns (module docstring)."""
    def c(name, default=(0.0, 0.0)):
        if name not in keys:
            return default
        v = coef[name]
        return v if isinstance(v, tuple) else (float(v), 0.0)
    Q, P, G, S = c("Qz"), c("prod"), c("Gamma"), c("dEf_dt")
    Qs, B, Bs = c("Qz_se"), c("budget_defect"), c("budget_defect_se")
    ps, gs, ss = c("prod_se")[0], c("Gamma_se")[0], c("dEf_dt_se")[0]
    src = (P[0] - G[0] - S[0], P[1] - G[1] - S[1])
    src_se = math.sqrt(ps**2 + gs**2 + ss**2)
    z0 = float(z[0])
    at = lambda f, x: f[0] + f[1] * x  # noqa: E731
    o = {"z_b": z_b, "z_t": z_t, "k_close": k, "convention": "Q > 0 upward (+z), eq. 24"}
    o["Q_b"], o["Q_b_se"], o["Q_t"], o["Q_t_se"] = at(Q, z_b), at(Qs, z_b), at(Q, z_t), at(Qs, z_t)
    o["production"], o["dissipation"], o["storage"] = I(P, z_b, z_t), I(G, z_b, z_t), I(S, z_b, z_t)
    L = z_t - z_b
    o["production_se"], o["dissipation_se"], o["storage_se"] = ps * L, gs * L, ss * L
    o["flux_difference"] = o["Q_t"] - o["Q_b"]
    zz = z[(z >= z_b) & (z <= z_t)]
    defect = "budget_defect" in keys
    o["error_model"] = "defect" if defect else "terms"
    if defect:
        res = at(B, z_t) - at(B, z_b) + o["storage"]
        res_se = math.sqrt(at(Bs, z_t) ** 2 + at(Bs, z_b) ** 2 + o["storage_se"] ** 2)
        R = np.array([at(B, x) - at(B, z_b) + I(S, z_b, x) for x in zz])
        Re = np.array([math.sqrt(at(Bs, x) ** 2 + at(Bs, z_b) ** 2 + (ss * (x - z_b)) ** 2) for x in zz])
        bres = at(B, z_b) + I(S, z0, z_b)
        bres_se = math.sqrt(at(Bs, z_b) ** 2 + (ss * (z_b - z0)) ** 2)
    else:
        res = o["flux_difference"] - (o["production"] - o["dissipation"] - o["storage"])
        res_se = math.sqrt(o["Q_t_se"] ** 2 + o["Q_b_se"] ** 2 + (src_se * L) ** 2)
        R = np.array([at(Q, x) - o["Q_b"] - I(src, z_b, x) for x in zz])
        Re = np.array([math.sqrt(at(Qs, x) ** 2 + o["Q_b_se"] ** 2 + (src_se * (x - z_b)) ** 2) for x in zz])
        bres = o["Q_b"] - at(Q, z0) - (I(P, z0, z_b) - I(G, z0, z_b) - I(S, z0, z_b))
        bres_se = math.sqrt(o["Q_b_se"] ** 2 + at(Qs, z0) ** 2 + (src_se * (z_b - z0)) ** 2)
    o["integral_residual"], o["integral_residual_se"] = res, res_se
    o["integral_closes"] = abs(res) <= k * res_se if res_se > 0 else res == 0
    ratio = np.array([abs(r) / e if e > 0 else (0.0 if r == 0 else math.inf) for r, e in zip(R, Re)])
    o["pointwise_max_abs_residual"] = float(np.max(np.abs(R)))
    o["pointwise_max_residual_over_se"] = float(np.max(ratio))
    o["pointwise_fraction_within_2se"] = float(np.mean(ratio <= 2.0))
    o["pointwise_closes"] = bool(np.all(ratio <= k))
    # dQ/dz of a linear Q is its slope, exactly (np.gradient is exact for linear data)
    scale = max(abs(at(P, x)) + abs(at(G, x)) for x in zz) or 1.0
    o["differential_rms_residual_rel"] = math.sqrt(np.mean([(Q[1] - at(src, x)) ** 2 for x in zz])) / scale
    o["below_b_production"], o["below_b_dissipation"] = I(P, z0, z_b), I(G, z0, z_b)
    o["below_b_storage"] = I(S, z0, z_b)
    if "Gamma_base" in keys:
        o["below_b_dissipation_base_contacts"] = I(c("Gamma_base"), z0, z_b)
    o["base_residual"], o["base_residual_se"] = bres, bres_se
    o["base_closes"] = abs(bres) <= k * bres_se if bres_se > 0 else bres == 0
    o["grid_bottom_Q"] = at(Q, z0)
    sh = c("s") if "s" in keys else tuple(-x for x in c("sxz"))
    o["s_b"], o["u_b"] = at(sh, z_b), at(c("vx"), z_b)
    o["slip_work"] = o["s_b"] * o["u_b"]
    if "gamma_dot" in keys:
        gd = c("gamma_dot")[0]
        o["production_ekt"] = I((sh[0] * gd, sh[1] * gd), z_b, z_t)
    o["closes"] = bool(o["integral_closes"] and o["base_closes"] and o["pointwise_closes"])
    return o


def assert_matches(out, exp):
    assert set(out) == set(exp), set(out) ^ set(exp)
    for key, v in exp.items():
        if isinstance(v, (bool, np.bool_, str)) or v is None:
            assert out[key] == v, key
        else:  # rounding of sums of ~25 terms of O(1): 1e-12 relative, 1e-13 absolute
            assert out[key] == pytest.approx(v, rel=1e-12, abs=1e-13), key


TERMS = ["Qz", "Qz_se", "prod", "prod_se", "Gamma", "Gamma_se", "dEf_dt", "dEf_dt_se", "s", "vx"]
DEFECT = TERMS + ["budget_defect", "budget_defect_se", "Gamma_base", "gamma_dot"]


@pytest.mark.parametrize("keys", [TERMS, DEFECT], ids=["terms", "defect"])
@pytest.mark.parametrize("z_b,z_t", [(1.3, 10.7), (Z_B, None), (0.25, 11.9)])
def test_budget_of_linear_profiles_matches_the_closed_forms(keys, z_b, z_t):
    # (1.3, 10.7): both ends between grid nodes; (1.5, None): the paper's base (a node) and the grid
    # top (default z_t); (0.25, 11.9): ends in the first and last cells of the grid.
    out = energy_budget(make(BASE, keys), z_b=z_b, z_t=z_t)
    assert_matches(out, oracle(BASE, keys, z_b, Z[-1] if z_t is None else z_t))


def test_shear_from_sxz_and_the_base_scalars():
    # Without an "s" column the shear stress is s = -sigma_xz (harness.cg.fields' sign convention);
    # the base scalars are reported as given, and slip work minus base power is their difference.
    coef = dict(BASE, sxz=(-2.0, 0.15))
    keys = [k for k in TERMS if k != "s"] + ["sxz", "gamma_dot"]
    scal = {"base_power": 0.625, "base_power_se": 0.0625, "base_drag": 1.75, "base_drag_se": 0.125}
    out = energy_budget(make(coef, keys), scalars=scal)
    exp = oracle(coef, keys, Z_B, Z[-1])
    exp.update(scal, slip_work_minus_base_power=exp["slip_work"] - 0.625)
    assert_matches(out, exp)
    assert out["s_b"] == pytest.approx(2.0 - 0.15 * Z_B, rel=1e-14)  # s_b = -sxz(z_b) > 0


def test_dataframe_attrs_give_the_base_scalars_and_the_yz_note():
    # A CG profile is a DataFrame whose attrs carry the base scalars (harness.cg.fields.boundary_work)
    # and the averaging axis; explicit scalars take their place when passed.
    df = pd.DataFrame(make(BASE, TERMS))
    df.attrs.update(base_power=0.5, base_drag=1.25, axis="yz")
    out = energy_budget(df)
    assert (out["base_power"], out["base_drag"]) == (0.5, 1.25) and "base_power_se" not in out
    assert out["slip_work_minus_base_power"] == pytest.approx(out["slip_work"] - 0.5, rel=1e-14)
    assert out["note"] == ("spanwise-averaged (yz) profile: the 1-D budget lacks the sidewall flux and the "
                           "y-gradient production, so it is not expected to close")
    out2 = energy_budget(df, scalars={"base_drag": 2.0})
    assert out2["base_drag"] == 2.0 and "base_power" not in out2 and "slip_work_minus_base_power" not in out2
    df.attrs["axis"] = "z"
    assert "note" not in energy_budget(df)
    # a plain dict has no attrs: no scalars, no note
    out3 = energy_budget(make(BASE, TERMS))
    assert not {"base_power", "base_drag", "note", "slip_work_minus_base_power"} & set(out3)


# ---------------------------------------------------------------- the verdicts at their thresholds
def _dyadic(eps_Q: float = 0.0, k_terms=None):
    """A terms-model profile on z = 0..10 (dz = 1) with z_b = 2, z_t = 10 (nodes), exact in binary:
    P_se = 3/8, G_se = 1/2 give src_se = 5/8, so over the 8 of the flow the integral's error is 5;
    Q has slope 0.25 + 1.875 + eps_Q against src = 0.25: residual (1.875 + eps_Q) x 8 = 15 + 8 eps_Q,
    exactly 3 x 5 at eps_Q = 0, and |R(z)|/Re(z) = (1.875 + eps_Q)/(5/8) = 3 + 1.6 eps_Q at every z > z_b.
    Below z_b, Q(0) = 0 makes the base residual Q_b - 0 - 2 x 0.25 = 2 (1.875 + eps_Q), and its error
    5/8 x 2 = 1.25: ratio 3 + 1.6 eps_Q too."""
    z = np.arange(0.0, 11.0)
    return {"z": z, "Qz": (2.125 + eps_Q) * z, "prod": np.full(11, 1.0), "prod_se": np.full(11, 0.375),
            "Gamma": np.full(11, 0.75), "Gamma_se": np.full(11, 0.5), "s": np.ones(11), "vx": z}


def test_verdicts_exactly_at_k_standard_errors_close():
    out = energy_budget(_dyadic(), z_b=2.0)
    assert (out["integral_residual"], out["integral_residual_se"]) == (15.0, 5.0)
    assert (out["base_residual"], out["base_residual_se"]) == (3.75, 1.25)
    assert out["pointwise_max_residual_over_se"] == 3.0
    assert out["integral_closes"] and out["base_closes"] and out["pointwise_closes"] and out["closes"]
    # at z_b itself R = 0 with Re = 0 (no Q_se): ratio 0; the other 8 nodes sit at 3 > 2
    assert out["pointwise_fraction_within_2se"] == pytest.approx(1 / 9, rel=1e-15)
    assert out["pointwise_max_abs_residual"] == 15.0


def test_verdicts_just_beyond_k_standard_errors_fail():
    eps = 2.0**-20  # the smallest step that keeps the arithmetic exact here: residual 15 + 2^-17
    out = energy_budget(_dyadic(eps), z_b=2.0)
    assert out["integral_residual"] == 15.0 + 8 * eps and out["integral_residual_se"] == 5.0
    assert not out["integral_closes"] and not out["base_closes"] and not out["pointwise_closes"]
    assert not out["closes"]


def test_fraction_within_two_standard_errors_counts_the_boundary():
    # Q slope 1.5 against src = 0.25: |R|/Re = 1.25/0.625 = 2 exactly at every node above z_b, and
    # 0 at z_b: "within 2 se" includes 2 itself, so all 9 nodes of the flow are within.
    prof = dict(_dyadic(), Qz=1.5 * np.arange(0.0, 11.0))
    out = energy_budget(prof, z_b=2.0)
    assert out["pointwise_max_residual_over_se"] == 2.0 and out["pointwise_fraction_within_2se"] == 1.0


def _dyadic_defect(scale: float, eps: float = 0.0, with_se: bool = True):
    """A defect-model profile on z = 0..10 with z_b = 2, z_t = 10 and no storage: budget_defect
    B = b z with b = (15/8 + eps) scale, its error linear from 3 scale at z_b to 4 scale at z_t, so
    the integral residual B(10) - B(2) = (15 + 8 eps) scale has the error 5 scale (exact in binary)."""
    z = np.arange(0.0, 11.0)
    prof = {"z": z, "Qz": np.zeros(11), "prod": np.zeros(11), "Gamma": np.zeros(11), "s": np.ones(11), "vx": z,
            "budget_defect": (1.875 + eps) * scale * z}
    if with_se:
        prof["budget_defect_se"] = (2.75 + 0.125 * z) * scale
    return prof


@pytest.mark.parametrize("scale", [1.0, 0.125])  # an error of 5 and one of 0.625 (below 1)
def test_defect_model_integral_verdict_at_its_threshold(scale):
    out = energy_budget(_dyadic_defect(scale), z_b=2.0)
    assert out["error_model"] == "defect"
    assert (out["integral_residual"], out["integral_residual_se"]) == (15 * scale, 5 * scale)
    assert out["integral_closes"]  # exactly 3 standard errors
    out = energy_budget(_dyadic_defect(scale, eps=2.0**-20), z_b=2.0)
    assert out["integral_residual"] == (15 + 8 * 2.0**-20) * scale and not out["integral_closes"]
    out = energy_budget(_dyadic_defect(scale, eps=-1.0), z_b=2.0)  # 7 scale: well within
    assert out["integral_residual"] == 7 * scale and out["integral_closes"]


def test_defect_model_without_errors_closes_only_exactly():
    # no budget_defect_se (optional, missing -> 0) and no storage: the error is 0, so the residual
    # must be exactly 0 to close
    flat = _dyadic_defect(1.0, eps=-1.875, with_se=False)  # B = 0
    out = energy_budget(flat, z_b=2.0)
    assert (out["integral_residual"], out["integral_residual_se"]) == (0.0, 0.0) and out["integral_closes"]
    off = dict(flat, budget_defect=0.125 * (flat["z"] >= 6))
    out = energy_budget(off, z_b=2.0)
    assert (out["integral_residual"], out["integral_residual_se"]) == (0.125, 0.0) and not out["integral_closes"]


@pytest.mark.parametrize("k", [2.0, 4.0])
def test_the_closure_level_k_is_the_callers(k):
    # the same profile: 3 standard errors out, so it fails at k = 2 and passes at k = 4
    out = energy_budget(_dyadic(), z_b=2.0, k=k)
    assert out["k_close"] == k
    assert out["integral_closes"] == out["base_closes"] == out["pointwise_closes"] == out["closes"] == (k > 3)


@pytest.mark.parametrize("which", ["integral", "base", "pointwise"])
def test_closes_needs_all_three_verdicts(which):
    # Break one closure of the dyadic profile (all three exactly at 3 sigma) at a time; the overall
    # verdict is their conjunction.
    prof, z_t = _dyadic(), 10.0
    z = prof["z"]
    if which == "base":         # Q(0) lowered by 1/8: only the base residual grows (3.875 > 3.75)
        prof["Qz"] = prof["Qz"] - 0.125 * (z == 0)
    if which == "pointwise":    # Q(6) raised by 1/4: only R(6) moves, 7.75 against 3 x 2.5
        prof["Qz"] = prof["Qz"] + 0.25 * (z == 6)
    if which == "integral":     # z_t = 9.5 between nodes: residual 1.875 x 7.5 = 14.0625 = 3 x 4.6875;
        z_t = 9.5               # Q(10) raised by 1/4 moves Q_t (by 1/8) and no node of the flow
        prof["Qz"] = prof["Qz"] + 0.25 * (z == 10)
    out = energy_budget(prof, z_b=2.0, z_t=z_t)
    verdicts = {w: out[f"{w}_closes"] for w in ("integral", "base", "pointwise")}
    assert verdicts == {w: w != which for w in verdicts}
    assert not out["closes"]


# ---------------------------------------------------------------- degenerate input
def test_a_profile_without_errors_closes_only_exactly_and_quietly():
    # No *_se columns at all (the columns are optional): every standard error is 0, so a closure
    # holds only for a residual of exactly 0 (dyadic profile with Q' = P - Gamma exactly), a zero
    # over a zero error counts as 0 sigma, and no RuntimeWarning (0/0) escapes.
    z = np.arange(0.0, 11.0)
    exact = {"z": z, "Qz": 0.25 * z, "prod": np.full(11, 1.0), "Gamma": np.full(11, 0.75), "s": np.ones(11),
             "vx": z}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = energy_budget(exact, z_b=2.0)
    assert out["integral_residual"] == 0.0 and out["integral_residual_se"] == 0.0 and out["base_residual"] == 0.0
    assert out["integral_closes"] and out["base_closes"] and out["pointwise_closes"] and out["closes"]
    assert out["pointwise_max_residual_over_se"] == 0.0 and out["pointwise_fraction_within_2se"] == 1.0
    off = dict(exact, Qz=0.25 * z + 0.125 * (z >= 6))  # a step in Q: residual 1/8, error 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = energy_budget(off, z_b=2.0)
    assert out["integral_residual"] == 0.125 and out["integral_residual_se"] == 0.0
    assert not out["integral_closes"] and out["base_closes"] and not out["pointwise_closes"]
    assert out["pointwise_max_residual_over_se"] == math.inf
    assert out["pointwise_fraction_within_2se"] == pytest.approx(4 / 9, rel=1e-15)  # z = 2..5 of 2..10


def test_a_small_nonzero_error_is_used_not_treated_as_zero():
    # standard errors below 1 are ordinary: residual 0.75 within 3 x 0.3125 = 0.9375 closes
    z = np.arange(0.0, 11.0)
    prof = {"z": z, "Qz": 0.25 * z + 0.75 * (z == 10), "Qz_se": 0.3125 * (z == 10),
            "prod": np.full(11, 1.0), "Gamma": np.full(11, 0.75), "s": np.ones(11), "vx": z}
    out = energy_budget(prof, z_b=2.0)
    assert out["integral_residual"] == 0.75 and out["integral_residual_se"] == 0.3125
    assert out["integral_closes"]


def test_empty_cells_above_the_flow_count_as_zero():
    # the CG leaves NaN ratios in empty cells above the flow; they are zero fields, so the budget of
    # a profile with NaN there equals the budget of the same profile with zeros there
    prof = make(BASE, DEFECT)
    top = prof["z"] > 10.0
    zero = {k: (np.where(top, 0.0, v) if k != "z" else v) for k, v in prof.items()}
    nan = {k: (np.where(top, np.nan, v) if k not in ("z", "s", "vx") else v) for k, v in zero.items()}
    a, b = energy_budget(zero, z_t=11.5), energy_budget(nan, z_t=11.5)
    assert a.keys() == b.keys()
    for key in a:
        assert a[key] == b[key] or (a[key] != a[key] and b[key] != b[key]), key


def test_integer_columns_are_numbers():
    # columns given as integers (e.g. a hand-written profile) are read as floats: same budget as the
    # float profile, in particular the storage integral of an integer dEf_dt is not truncated
    z = list(range(11))
    ints = {"z": z, "Qz": [3 * x for x in z], "prod": [5] * 11, "Gamma": [1] * 11, "dEf_dt": [x % 3 for x in z],
            "dEf_dt_se": [1] * 11, "s": [2] * 11, "vx": z}
    flts = {k: np.asarray(v, float) for k, v in ints.items()}
    a, b = energy_budget(ints, z_b=2.0), energy_budget(flts, z_b=2.0)
    for key in b:
        assert a[key] == b[key], key


def test_differential_scale_when_production_and_dissipation_vanish():
    # the differential residual is relative to max(|P| + |Gamma|) over the flow, or to 1 where both
    # vanish there: P = Gamma = 0, Q' = 0.5 gives an rms residual of 0.5 (absolute)
    z = np.linspace(0.0, 6.0, 13)
    prof = {"z": z, "Qz": 0.5 * z, "prod": np.zeros(13), "Gamma": np.zeros(13), "s": np.ones(13), "vx": z}
    assert energy_budget(prof)["differential_rms_residual_rel"] == pytest.approx(0.5, rel=1e-14)


def test_the_smallest_grid_and_the_grid_ends():
    # 3 points are enough; z_b may lie in the first cell and z_t at the grid top
    z = np.array([0.0, 1.0, 2.0])
    prof = {"z": z, "Qz": 0.25 * z, "prod": np.ones(3), "Gamma": 0.75 * np.ones(3), "s": np.ones(3), "vx": z}
    out = energy_budget(prof, z_b=0.5, z_t=2.0)
    assert out["integral_residual"] == pytest.approx(0.0, abs=1e-15) and out["closes"]
    assert out["below_b_production"] == pytest.approx(0.5, rel=1e-15)


@pytest.mark.parametrize("z", [[0.0, 1.0], [0.0, 1.0, 1.0, 2.0], [0.0, 2.0, 1.0, 3.0], [[0.0, 1.0, 2.0, 3.0]]],
                         ids=["2 points", "repeated", "decreasing", "2-D"])
def test_bad_grids_are_rejected_with_the_message(z):
    n = np.asarray(z).size
    prof = {"z": z, "Qz": np.zeros(n), "prod": np.zeros(n), "Gamma": np.zeros(n), "s": np.ones(n), "vx": np.ones(n)}
    with pytest.raises(ValueError, match=r"^profile: field 'z' must be increasing with at least 3 points$"):
        energy_budget(prof, z_b=0.5, z_t=1.0)


@pytest.mark.parametrize("z_b,z_t", [(0.0, 5.0), (1.0, 1.0), (2.0, 1.0), (1.0, 6.5)])
def test_bad_base_or_top_are_rejected_with_the_message(z_b, z_t):
    # z = 0..6: z_b must be above the grid bottom and below z_t, z_t at most the grid top
    z = np.linspace(0.0, 6.0, 13)
    prof = {"z": z, "Qz": np.zeros(13), "prod": np.zeros(13), "Gamma": np.zeros(13), "s": np.ones(13), "vx": z}
    msg = f"z_b, z_t must satisfy 0 < z_b < z_t <= 6; got z_b = {z_b:g}, z_t = {z_t:g}"
    with pytest.raises(ValueError) as e:
        energy_budget(prof, z_b=z_b, z_t=z_t)
    assert str(e.value) == msg


def test_a_missing_column_is_named():
    prof = make(BASE, TERMS)
    del prof["prod"]
    with pytest.raises(ValueError) as e:
        energy_budget(prof)
    assert str(e.value) == "profile: missing column 'prod'"


# ---------------------------------------------------------------- the two error models agree on residuals
@given(q=st.tuples(st.floats(-1, 1), st.floats(-0.2, 0.2)), p=st.tuples(st.floats(0, 2), st.floats(-0.1, 0.1)),
       g=st.floats(0, 2), s=st.tuples(st.floats(-0.1, 0.1), st.floats(-0.01, 0.01)), z_b=st.floats(0.2, 5.0))
@settings(max_examples=25, deadline=None)
def test_defect_and_terms_give_the_same_residuals(q, p, g, s, z_b):
    # budget_defect = Q(z) - Q(z0) - int_{z0}^{z} (P - Gamma) (harness.cg.fields) carries the same
    # information as the separate columns: the residuals of both error models must agree (their
    # standard errors differ by design). Linear Q, P - Gamma and S keep every integral exact.
    z = Z
    P, G = lin(p, z), lin((g, p[1]), z)  # P - Gamma constant: B linear, so interpolation is exact
    Q, S = lin(q, z), lin(s, z)
    B = Q - Q[0] - (p[0] - g) * (z - z[0])
    terms = {"z": z, "Qz": Q, "prod": P, "Gamma": G, "dEf_dt": S, "s": np.ones_like(z), "vx": z}
    a, b = energy_budget(terms, z_b=z_b), energy_budget(dict(terms, budget_defect=B), z_b=z_b)
    assert (a["error_model"], b["error_model"]) == ("terms", "defect")
    scale = 1.0 + abs(q[1]) * 12 + (abs(p[0]) + abs(g) + 1) * 12  # size of the integrated terms
    for key in ("integral_residual", "base_residual", "pointwise_max_abs_residual"):
        assert a[key] == pytest.approx(b[key], abs=1e-12 * scale), key
