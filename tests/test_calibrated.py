"""EKT with calibrated laws (`continuum.model.EKTModel` k_p, k_s, k_gamma, k_q) and its fit from
the DEM (`validation.stage_calibrated.law_factors`). Units d = ρ_p = g = 1."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from continuum import constitutive as c
from continuum import routes
from continuum.model import EKTModel
from harness import constitutive_tests as ct
from validation import stage_calibrated

M = EKTModel(en=0.7, theta_deg=24.0, top="full_pressure")


def test_factors_of_one_give_the_printed_solution_bit_for_bit():
    a = routes.solve("bvp", M)
    b = routes.solve("bvp", M.with_(k_p=1.0, k_s=1.0, k_gamma=1.0, k_q=1.0, calibration="all ones"))
    assert a.status == b.status == "ok"
    for k in ("z", "nu", "u", "T", "s", "Q"):
        assert np.array_equal(np.asarray(a.profile[k]), np.asarray(b.profile[k])), k


def test_a_calibrated_solution_read_as_dem_gives_its_factors_back():
    """A BVP solution with k_p = 1.1 and k_s = 1.3, turned into a "DEM" profile (with Γ from the
    calibrated law), tested pointwise against the printed laws: the ratios are the factors."""
    m = M.with_(k_p=1.1, k_s=1.3, k_gamma=0.9, calibration="test")
    r = routes.solve("bvp", m)
    assert r.status == "ok", r.message
    z, nu, T, s, u = (np.asarray(r.profile[k], float) for k in ("z", "nu", "T", "s", "u"))
    f = m.functions(nu)
    gd = s / (f["f2"] * np.sqrt(T))  # u' of the calibrated viscosity (eq. 22)
    L = f["f0"] * gd / np.sqrt(T)
    prof = pd.DataFrame({"z": z, "nu": nu, "T": T, "gamma_dot": gd, "p": f["f1"] * T, "s": s,
                         "Gamma": f["f3"] * T ** 1.5 / L, "Qz": np.asarray(r.profile["Q"], float)})
    pts = ct.pointwise(prof, 0.7, 0.45, z_b=float(z[0]))
    ok = np.isfinite(pts["ratio_p"])
    assert ok.sum() > 50
    # the BVP's collocation solution satisfies eq. 22 to its tolerance (1e-6 relative)
    assert np.allclose(pts["ratio_p"][ok], 1.1, rtol=1e-9)
    assert np.allclose(pts["ratio_s"][ok], 1.3, rtol=1e-9)
    assert np.allclose(pts["ratio_Gamma"][ok], 0.9, rtol=1e-9)


def test_the_algebraic_route_refuses_calibration():
    r = routes.solve("algebraic", M.with_(k_s=1.3))
    assert r.status == "invalid_input" and "no calibration" in r.message


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), 20.0])
def test_a_factor_out_of_range_is_a_clear_error(bad):
    with pytest.raises(ValueError, match="k_s \\(calibration factor\\) must satisfy 0.1 <= k_s <= 10"):
        M.with_(k_s=bad)


def test_law_factors_are_fitted_on_paper_scenes_only():
    summ = lambda r: [{"law": "p", "region": "core", "ratio": r, "ratio_se": 0.01, "n_points": 100},  # noqa: E731
                      {"law": "s", "region": "core", "ratio": 1.5, "ratio_se": 0.02, "n_points": 100}]
    res = {"scenarios": {
        "en0.7-th26": {"constitutive": {"status": "ok", "en": 0.7, "theta": 26.0, "summary_w1": summ(1.1)}},
        "en0.7-th28": {"constitutive": {"status": "ok", "en": 0.7, "theta": 28.0, "summary_w1": summ(1.2)}},
        "en0.7-th25": {"constitutive": {"status": "ok", "en": 0.7, "theta": 25.0, "summary_w1": summ(3.0)}}}}
    lf = stage_calibrated.law_factors(res)
    row = lf["by_en"]["0.7"]
    assert row["k_p"] == pytest.approx(1.15) and row["k_s"] == pytest.approx(1.5)
    assert row["scenes"] == ["en0.7-th26", "en0.7-th28"]  # the user's en0.7-th25 is not a paper scene
    assert row["k_gamma"] == 1.0 and any("Gamma" in n for n in row["notes"])
