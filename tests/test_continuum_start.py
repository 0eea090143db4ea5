"""A DEM packing built from a continuum profile (`harness.dem.continuum_start`), on synthetic
profiles with a known answer: counts, hold-up, no overlaps, the density and velocity profiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.dem.continuum_start import OVERLAP_TOL, packing_from_profile

Z_B = 1.5


def _profile(nu_core=0.5, h=12.0):
    z = np.linspace(Z_B, h, 120)
    nu = np.where(z < h - 2.0, nu_core, nu_core * np.exp(-(z - (h - 2.0))))
    u = 0.4 * (z - Z_B) ** 1.5
    T = 0.01 + 0.005 * (z - Z_B)
    return z, nu, u, T


@pytest.fixture(scope="module")
def dense():
    z, nu, u, T = _profile()
    n = int(round(np.trapezoid(nu, z) * 10 * 10 * 6 / math.pi))
    return (z, nu, u, T), n, packing_from_profile(z, nu, u, T, n=n, lx=10.0, ly=10.0, z_b=Z_B, walls=False, seed=7)


def test_the_packing_has_the_continuum_hold_up_and_no_overlaps(dense):
    (z, nu, _u, _T), n, st = dense
    assert st["pos"].shape == (n, 3) and st["vel"].shape == (n, 3)
    # hold-up: n spheres of volume pi/6 over the 10 x 10 base equal the integral of nu up to rounding of n
    assert st["holdup"] == pytest.approx(np.trapezoid(nu, z), abs=(math.pi / 6) / 100)
    assert st["min_distance"] >= 1.0 - OVERLAP_TOL
    assert st["pos"][:, 2].min() >= Z_B  # >= 1 d above the glued centres at z = 1/2
    x, y = st["pos"][:, 0], st["pos"][:, 1]
    assert x.min() >= 0 and x.max() < 10.0 and y.min() >= 0 and y.max() < 10.0


def test_the_density_profile_follows_the_continuum_in_the_core(dense):
    (z, nu, _u, _T), _n, st = dense
    zg, ng = st["z_generated"], st["nu_generated"]
    core = (zg > 3.0) & (zg < 8.0)
    # bins of 0.5 d hold ~48 spheres at nu 0.5: Poisson-like scatter ~15 %; over 10 bins the mean to ~5 %
    assert np.mean(ng[core]) == pytest.approx(0.5, rel=0.08)
    assert np.mean(ng[zg > 11.5]) < 0.25  # the dilute top stays dilute


def test_velocities_are_the_continuum_mean_flow_plus_fluctuations_of_variance_T(dense):
    (z, _nu, u, T), _n, st = dense
    zc, v = st["pos"][:, 2], st["vel"]
    sel = (zc > 4.0) & (zc < 6.0)
    du = v[sel, 0] - np.interp(zc[sel], z, u)
    Tz = np.interp(zc[sel], z, T)
    # ~200 spheres: the mean of N(0, T) is within 3 sqrt(T/N) of 0; the variance within 3 sqrt(2/N) relative
    assert abs(du.mean()) < 3 * math.sqrt(Tz.mean() / sel.sum()) + 1e-3
    for comp in (du, v[sel, 1], v[sel, 2]):
        assert np.mean(comp**2 / Tz) == pytest.approx(1.0, abs=3 * math.sqrt(2.0 / sel.sum()))


def test_sidewalls_keep_every_centre_half_a_diameter_from_the_walls():
    z, nu, u, T = _profile(nu_core=0.45, h=8.0)
    n = int(round(np.trapezoid(nu, z) * 8 * 12 * 6 / math.pi))
    st = packing_from_profile(z, nu, u, T, n=n, lx=8.0, ly=12.0, z_b=Z_B, walls=True, seed=2)
    y = st["pos"][:, 1]
    assert y.min() >= 0.5 and y.max() <= 11.5 and st["min_distance"] >= 1.0 - OVERLAP_TOL


@pytest.mark.parametrize("change, field", [({"nu": "neg"}, "nu"), ({"T": "neg"}, "T"), ({"z": "rev"}, "z"),
                                           ({"u": "nan"}, "u")])
def test_bad_profiles_name_the_field(change, field):
    z, nu, u, T = _profile()
    arrays = {"z": z, "nu": nu, "u": u, "T": T}
    (k, how), = change.items()
    a = arrays[k].copy()
    if how == "neg":
        a[3] = -0.1
    elif how == "rev":
        a = a[::-1]
    else:
        a[5] = np.nan
    arrays[k] = a
    with pytest.raises(ValueError, match=field):
        packing_from_profile(arrays["z"], arrays["nu"], arrays["u"], arrays["T"], n=100, lx=10.0, ly=10.0,
                             z_b=Z_B, walls=False)


def test_a_calibrated_start_solves_the_calibrated_model(tmp_path):
    """--continuum-laws calibrated: the start is the steady state of the model with the DEM-calibrated
    factors of the scene's e_n (from the committed data set), recorded in the start's origin; the
    printed start of the same scene is another state (the calibrated core is denser and slower)."""
    from harness import scenarios
    from harness.commands.run import continuum_start
    from validation.stage_calibrated import law_factors_from_dataset

    sc = scenarios.get("en0.7-th26")
    cal = continuum_start(sc, "smoke", "bvp", "full_pressure", str(tmp_path), "lammps", laws="calibrated")
    pri = continuum_start(sc, "smoke", "bvp", "full_pressure", str(tmp_path), "lammps")
    want = law_factors_from_dataset()["by_en"]["0.7"]
    assert cal.origin["laws"] == "calibrated" and pri.origin["laws"] == "printed" and "factors" not in pri.origin
    assert all(cal.origin["factors"][k] == pytest.approx(want[k]) for k in ("k_p", "k_s", "k_gamma", "k_q"))
    assert cal.path != pri.path and cal.origin["h"] != pytest.approx(pri.origin["h"], rel=1e-6)
    with pytest.raises(ValueError, match="continuum-laws"):
        continuum_start(sc, "smoke", "bvp", "full_pressure", str(tmp_path), "lammps", laws="fitted")
