"""The measured top of the collisional layer (harness.top_layer) on profiles with known answers.

Units d = rho_p = g = 1. Expected values are solved by hand from the synthetic profiles' formulas.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from harness.top_layer import NU_T_MFP, P_TOP, PLACEMENTS, measured_top, top_heights, top_table, values_at

TH = 26.0


def profile(h=18.0, nu0=0.55, T0=0.1, T1=0.5):
    """nu falls linearly from nu0 at z = h - 5 to 0 at h; T rises linearly from T0 to T1 over the same
    layer; p = nu T (1 + 2 nu); s = p tan(theta); Qz = -nu T^1.5 tan^2(theta) (eqs. 36–38's form)."""
    z = np.linspace(0.0, 25.0, 2501)
    x = np.clip((z - (h - 5.0)) / 5.0, 0.0, 1.0)
    nu = nu0 * (1.0 - x)
    nu[:50] = np.linspace(0.2, nu0, 50)  # a base layer below the densest point (must be ignored)
    T = T0 + (T1 - T0) * x
    p = nu * T * (1 + 2 * nu)
    tt = math.tan(math.radians(TH))
    cols = {"z": z, "nu": nu, "T": T, "Txx": 1.2 * T, "Tyy": 0.9 * T, "Tzz": 0.9 * T, "p": p, "s": p * tt,
            "Qz": -nu * T**1.5 * tt**2}
    cols.update({f"{k}_se": 0.01 * np.abs(v) for k, v in list(cols.items()) if k != "z"})
    return cols


def test_heights_at_known_crossings():
    prof = profile(T1=1.5)
    zt = top_heights(prof, nu_core=0.55, fraction=0.5)
    assert set(zt) == set(PLACEMENTS)
    assert zt["nu_fraction"] == pytest.approx(15.5, abs=1e-9)  # nu = 0.275 halfway down the layer
    # p = 0.039 and nu T = 1/(6 sqrt2) on the layer (x = (z - 13)/5): solve the formulas directly
    for key, f, target in (("pressure", lambda x: 0.55 * (1 - x) * (0.1 + 1.4 * x) * (1 + 1.1 * (1 - x)), P_TOP),
                           ("mean_free_path", lambda x: 0.55 * (1 - x) * (0.1 + 1.4 * x), NU_T_MFP)):
        xs = np.linspace(0, 1, 200001)
        vals = f(xs) - target
        k = np.nonzero((vals[:-1] >= 0) & (vals[1:] < 0))[0][-1]  # highest crossing
        # grid spacing 0.01 d: linear interpolation of a smooth product is good to ~1e-4 d
        assert zt[key] == pytest.approx(13.0 + 5.0 * xs[k], abs=1e-3)


def test_ratios_of_eqs_36_to_38_are_one_where_the_profile_obeys_them():
    prof = profile(T1=1.5)
    rows = top_table(prof, TH, nu_core=0.55)
    assert [r["placement"] for r in rows] == list(PLACEMENTS)
    for r in rows:
        # the synthetic profile has s = p tan th and Q = -nu T^1.5 tan^2 th exactly: interpolation error only
        assert r["s_over_ptan"] == pytest.approx(1.0, abs=1e-3)
        assert r["Q_over_eq38"] == pytest.approx(1.0, abs=2e-3)
        assert r["s_over_nuTtan"] == pytest.approx(1 + 2 * r["nu_t"], abs=2e-3)  # p / (nu T) = 1 + 2 nu
        assert r["T_anisotropy"] == pytest.approx(0.75, rel=1e-9)
        assert r["s_over_ptan_se"] > 0 and math.isfinite(r["Q_over_eq38_se"])
    pr = rows[0]
    assert pr["p_over_0039"] == pytest.approx(1.0, abs=1e-4)
    # first-order error propagation, 1 % on each input: ratio of two -> sqrt(2) %, nu T / 0.039 -> sqrt(2) %
    assert pr["s_over_ptan_se"] == pytest.approx(math.sqrt(2) * 0.01 * pr["s_over_ptan"], rel=1e-6)
    assert pr["nuT_over_0039_se"] == pytest.approx(math.sqrt(2) * 0.01 * pr["nuT_over_0039"], rel=1e-6)


def test_measured_top_for_the_continuum_closure():
    prof = profile()
    top = measured_top(prof, TH, nu_core=0.55, placement="nu_fraction")
    assert set(top) == {"z_t", "p_t", "nu_t", "T_t", "s_t", "Q_t"}
    assert top["z_t"] == pytest.approx(15.5) and top["nu_t"] == pytest.approx(0.275, abs=1e-9)
    assert top["T_t"] == pytest.approx(0.3, abs=1e-9)


def test_missing_crossing_and_bad_input():
    prof = profile(T0=0.01, T1=0.02)  # nu T < 1/(6 sqrt2) everywhere: no mean-free-path top
    assert math.isnan(top_heights(prof, 0.55)["mean_free_path"])
    row = top_table(prof, TH, 0.55)[1]
    assert row["placement"] == "mean_free_path" and math.isnan(row["nu_t"])
    with pytest.raises(ValueError, match="mean_free_path"):
        measured_top(prof, TH, 0.55, placement="mean_free_path")
    with pytest.raises(ValueError, match="placement"):
        measured_top(prof, TH, 0.55, placement="top")
    with pytest.raises(ValueError, match="nu_core"):
        top_heights(prof, float("nan"))
    with pytest.raises(ValueError, match="theta_deg"):
        values_at(prof, 15.0, 95.0)
    with pytest.raises(ValueError, match="'p'"):
        top_heights({k: v for k, v in prof.items() if k != "p"}, 0.55)


@settings(max_examples=30, deadline=None)
@given(h=st.floats(8.0, 22.0), nu0=st.floats(0.3, 0.6), T0=st.floats(0.05, 0.5), frac=st.floats(0.1, 0.9))
def test_nu_fraction_top_is_where_nu_has_that_value(h, nu0, T0, frac):
    prof = profile(h=h, nu0=nu0, T0=T0, T1=2 * T0)
    zt = top_heights(prof, nu_core=nu0, fraction=frac)["nu_fraction"]
    assert zt == pytest.approx(h - 5.0 * frac, abs=1e-6)  # linear layer: exact by interpolation
    v = values_at(prof, zt, TH)
    assert v["nu_t"] == pytest.approx(frac * nu0, abs=1e-9)
    # p = 0.039 lies above the densest point whenever the layer's p passes through it
    zp = top_heights(prof, nu_core=nu0)["pressure"]
    if math.isfinite(zp):
        assert values_at(prof, zp, TH)["p_over_0039"] == pytest.approx(1.0, abs=1e-3)


def test_the_committed_top_values_hold_the_momentum_balance_of_the_layer_above():
    """Engine-free, on every committed paper-level entry without sidewalls: at the p = 0.039
    placement of the w = 1 d profile, s_t and sigma_zz_t equal the weight of the layer above
    (sin/cos theta x its hold-up). The top has no boundary interaction, so the CG balance holds
    at any w up to noise; tolerance 25 %: over 500 (d/g)^1/2 windows the nine paper scenes gave
    0.92-1.08 (relative s.e. 3-6 % on a hold-up of ~0.04 above z_t), while the 160 (d/g)^1/2
    windows averaged again from the same flows scatter further (en0.5-th26: s_t 0.81, sigma_zz
    0.88 of the balance, 4 of its quoted s.e.: at the free surface a short window's s.e. are too
    small). A wrong stress formula (a factor 2, a sign) is still caught."""
    import glob
    import pandas as pd
    from harness import layout, top_layer as tl

    n = 0
    for d in sorted(glob.glob(str(layout.RESULTS_DIR / "dem_paper" / "lammps" / "en*-th2?"))):
        p = pd.read_csv(f"{d}/profiles_w1.csv")
        theta = float(d.rsplit("-th", 1)[1])
        z = p["z"].to_numpy()
        nu_core = float(p["nu"][(z > 5) & (z < 10)].mean())
        rows = tl.width_ladder({"w1": p}, theta, nu_core)
        assert len(rows) == 1 and rows[0]["w"] == 1.0
        r = rows[0]
        assert abs(r["s_t_over_balance"] - 1) < 0.25, (d, r)
        assert abs(r["szz_t_over_balance"] - 1) < 0.25, (d, r)
        n += 1
    assert n >= 9


def test_balance_at_refuses_the_shear_balance_with_sidewalls_and_catches_a_wrong_stress():
    import numpy as np
    from harness import top_layer as tl

    z = np.linspace(0.0, 20.0, 401)
    th = np.radians(28.0)
    prof = {"z": z, "nu": np.full_like(z, 0.5), "s": 1.1 * np.sin(th) * 0.5 * (20.0 - z),
            "szz": np.cos(th) * 0.5 * (20.0 - z), "Qz": np.zeros_like(z)}
    b = tl.balance_at(prof, 12.0, 28.0)
    assert abs(b["s_t_over_balance"] - 1.1) < 1e-9  # a 10 % error in s is seen as 10 %
    assert np.isnan(b["Q_t_balance"])  # no prod/Gamma columns: no energy balance claimed
    w = tl.balance_at(prof, 12.0, 28.0, sidewalls=True)
    assert np.isnan(w["s_t_balance"]) and abs(w["szz_t_over_balance"] - 1) < 1e-9


def test_sharp_top_reads_the_narrowest_width_with_the_change_from_the_next_wider_as_systematic():
    from harness.top_layer import sharp_top

    narrow, wider = profile(h=18.0), profile(h=18.2)  # the wider kernel smears the surface upwards
    got = sharp_top({"w1": profile(h=19.0), "w025": wider, "w01": narrow}, TH, 0.55)
    assert got["w"] == 0.1 and got["basis"].startswith("sharp interface")
    assert got["measured"] == measured_top(narrow, TH, 0.55)
    assert got["sys"]["z_t"] == pytest.approx(0.2, abs=1e-9)  # the crossing moves with h
    assert got["se"]["s_t"] > 0 and got["se"]["Q_t"] > 0
    coarse = sharp_top({"w1": profile(h=19.0), "w01": narrow}, TH, 0.55)  # no w = 0.25: no ladder
    assert coarse["w"] == 1.0 and "no w = 0.25" in coarse["basis"] and math.isnan(coarse["sys"]["s_t"])
    assert coarse["measured"] == measured_top(profile(h=19.0), TH, 0.55)


def test_the_committed_sharp_top_values_hold_the_balances_of_the_layer_above():
    """Engine-free, on every committed paper-level entry with the width ladder, no sidewalls: the
    s_t and Q_t the measured closure receives (`sharp_top`, w = 0.1 d) equal the weight of the
    layer above (sin theta m_t) and minus the integrated energy source above z_t (eq. 20), within
    3 combined standard errors plus the systematic error — a balance, since nothing touches the
    flow at its top. (The balance's own Q error is an upper bound: the source's points taken fully
    correlated; measured |z| <= 1.6 on the first entries with the ladder.)"""
    import glob
    import pandas as pd
    from harness import layout, top_layer as tl

    n = 0
    for d in sorted(glob.glob(str(layout.RESULTS_DIR / "dem_paper" / "lammps" / "en*-th2?"))):
        if not glob.glob(f"{d}/profiles_w025.csv"):
            continue
        profs = {k: pd.read_csv(f"{d}/profiles_{k}.csv") for k in ("w1", "w025", "w01")}
        theta = float(d.rsplit("-th", 1)[1])
        z = profs["w1"]["z"].to_numpy()
        nu_core = float(profs["w1"]["nu"][(z > 5) & (z < 10)].mean())
        top = tl.sharp_top(profs, theta, nu_core)
        b = tl.balance_at(profs["w01"], top["measured"]["z_t"], theta)
        ds = top["measured"]["s_t"] - b["s_t_balance"]
        assert abs(ds) <= 3 * top["se"]["s_t"] + top["sys"]["s_t"], (d, ds, top)
        dq = top["measured"]["Q_t"] - b["Q_t_balance"]
        assert abs(dq) <= 3 * math.hypot(top["se"]["Q_t"], b["Q_t_balance_se"]) + top["sys"]["Q_t"], (d, dq, top)
        n += 1
    assert n >= 4
