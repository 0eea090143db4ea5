"""Fits of μ(I), φ(I) and the NGF amplitude (validation/baseline_fit.py) and the committed sets."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from continuum import mu_i, ngf
from harness import layout
from validation import baseline_fit as rf
from continuum.model import EKTModel

ROOT = Path(__file__).resolve().parent.parent


@settings(max_examples=6, deadline=None, derandomize=True)
@given(mu_s=st.floats(0.25, 0.45), dmu=st.floats(0.15, 0.35), I_0=st.floats(0.15, 0.5), seed=st.integers(0, 2**31))
def test_friction_fit_recovers_known_parameters(mu_s, dmu, I_0, seed):
    """Synthetic points on (μ1) at 6 friction levels, Gaussian noise in I (σ = 0.004) and μ
    (σ = 0.001): each parameter within 4 reported standard errors (a 4σ miss has p ≈ 6e-5)."""
    rng = np.random.default_rng(seed)
    mu = np.repeat(mu_s + dmu * np.linspace(0.15, 0.7, 6), 20)
    I_true = I_0 * (mu - mu_s) / (mu_s + dmu - mu)
    sI, smu = np.full(mu.size, 0.004), np.full(mu.size, 0.001)
    r = rf.fit_friction(I_true + rng.normal(0, sI), mu + rng.normal(0, smu), sI, smu, free=rf.FRICTION_NAMES)
    for k, v in {"mu_s": mu_s, "dmu": dmu, "I_0": I_0}.items():
        assert abs(r.values[k] - v) < 4 * r.se[k], (k, r.values[k], v, r.se[k])
        assert r.se[k] < 0.1 * v  # and the fit actually constrains it
    assert np.allclose(np.asarray(r.cov), np.asarray(r.cov).T)


@settings(max_examples=6, deadline=None, derandomize=True)
@given(phi_max=st.floats(0.55, 0.65), dphi=st.floats(0.05, 0.4), seed=st.integers(0, 2**31))
def test_dilatancy_fit_recovers_known_parameters(phi_max, dphi, seed):
    rng = np.random.default_rng(seed)
    I = np.linspace(0.05, 0.5, 40)
    sI, snu = np.full(I.size, 0.005), np.full(I.size, 0.002)
    nu = phi_max - dphi * I
    r = rf.fit_dilatancy(I + rng.normal(0, sI), nu + rng.normal(0, snu), sI, snu)
    assert abs(r.values["phi_max"] - phi_max) < 4 * r.se["phi_max"]
    assert abs(r.values["phi_min"] - (phi_max - dphi)) < 4 * r.se["phi_min"]


def test_one_inclination_frees_mu_s_only():
    """At one θ every point has μ = tan θ: only one combination of (μ_s, Δμ, I_0) is identifiable."""
    mu = np.full(30, math.tan(math.radians(26.0)))
    assert rf.free_friction_parameters(mu) == ("mu_s",)
    assert rf.free_friction_parameters(np.repeat([0.45, 0.5, 0.55], 5)) == rf.FRICTION_NAMES
    I = np.full(30, 0.25) + np.random.default_rng(1).normal(0, 0.01, 30)
    r = rf.fit_friction(I, mu, np.full(30, 0.01), np.zeros(30))
    assert r.free == ["mu_s"] and r.fixed == {"dmu": rf.JOP_FRICTION["dmu"], "I_0": rf.JOP_FRICTION["I_0"]}
    # μ_s is then what makes μ(⟨I⟩) = tan θ with Jop's Δμ, I_0
    expect = mu[0] - rf.JOP_FRICTION["dmu"] * 0.25 / (0.25 + rf.JOP_FRICTION["I_0"])
    assert abs(r.values["mu_s"] - expect) < 4 * r.se["mu_s"] + 1e-3


def test_amplitude_fit_recovers_A_from_a_synthetic_profile():
    P = {"mu_s": 0.38, "mu_2": 0.64, "I_0": 0.28, "phi_max": 0.60, "phi_min": 0.45}
    m = EKTModel(en=0.7, theta_deg=26.0)
    truth = ngf.solve(m, params=P, A=0.4, base_slip=1.0, n=200)
    z = np.linspace(m.z_b, truth.profile["z"][-1] - 0.5, 60)
    se = np.full(z.size, 0.02)
    u = np.interp(z, truth.profile["z"], truth.profile["u"]) + np.random.default_rng(3).normal(0, 0.02, z.size)
    r = rf.fit_amplitude(m, z, u, se, P, base_slip=1.0, A0=0.2, n=200)
    assert abs(r.values["A"] - 0.4) < 4 * r.se["A"] and r.se["A"] < 0.05


def test_dem_points_hydrostatic_and_shear_rate(tmp_path):
    """Long layout, uniform ν and linear u: p = ν cos θ (z_top − z), I = (du/dz)/p^½ exactly."""
    z = np.linspace(0.0, 20.0, 201)
    nu = np.where(z < 18.0, 0.55, 0.0)
    u = 0.5 * z
    lines = ["source,field,z,value,se"]
    for f, v in (("nu", nu), ("u", u), ("T", np.ones_like(z))):
        lines += [f"DEM (yade),{f},{zz},{vv},0.001" for zz, vv in zip(z, v)]
    lines += [f"algebraic,u,{zz},0,0" for zz in z[:3]]
    path = tmp_path / "profiles_en0.7-th26.csv"
    path.write_text("\n".join(lines) + "\n")
    prof = rf.read_dem_profile(path)
    pt = rf.dem_points(prof, 26.0)
    p = 0.55 * math.cos(math.radians(26.0)) * (18.0 - pt["z"])
    assert pt["hydrostatic"] and pt["n"] > 5
    assert np.allclose(pt["I"], 0.5 / np.sqrt(p), rtol=2e-2)  # trapezoid of a step profile: ≤ 1 % in p
    assert np.allclose(pt["mu"], math.tan(math.radians(26.0)))
    assert pt["u_b"] == pytest.approx(0.75)
    assert np.min(np.diff(pt["z"])) >= 1.0 - 1e-9  # thinned to the CG width


def test_wide_layout_uses_measured_stresses(tmp_path):
    z = np.linspace(0.0, 20.0, 101)
    cols = {"z": z, "nu": np.where(z < 18, 0.55, 0.0), "vx": z.copy(), "p": np.clip(18 - z, 0, None),
            "sxz": -0.5 * np.clip(18 - z, 0, None)}
    cols.update({k + "_se": np.full(z.size, 0.01) for k in ("nu", "vx", "p", "sxz")})
    path = tmp_path / "profiles_w1.csv"
    path.write_text(",".join(cols) + "\n" + "\n".join(",".join(f"{cols[k][i]}" for k in cols) for i in range(z.size)))
    pt = rf.dem_points(rf.read_dem_profile(path), 26.0)
    assert not pt["hydrostatic"] and np.allclose(pt["mu"], 0.5)


def test_committed_parameter_file_is_consistent():
    d = rf.load_sets()
    assert d == json.loads(layout.BASELINE_PARAMS.read_text())
    jop = d["mu_i"]["jop2006"]["values"]
    assert jop["mu_s"] == pytest.approx(math.tan(math.radians(20.9)), abs=1e-12)
    assert "Jop" in d["mu_i"]["jop2006"]["label"] and d["ngf"]["jop2006"]["values"]["A"] == 0.48
    fit = d["mu_i"]["fit"]
    for inp in fit["provenance"]["inputs"]:  # the DEM data of each input is what was fitted
        # fitted from the committed data set, never from a report's output
        assert inp["file"].startswith("validation/results/dem_"), inp["file"]
        f = ROOT / inp["file"]
        assert f.exists(), inp["file"]
        # if this fails, rerun `python -m validation.baseline_fit` (the data set changed: stale fit)
        assert rf.data_sha256(rf.read_dem_profile(f)) == inp["data_sha256"], inp["file"]
    v = fit["values"]
    assert 0 < v["mu_s"] < v["mu_2"] and set(fit["se"]) == set(v)
    mu_i.MuIParams(**v)  # a valid parameter set


def test_bad_input():
    with pytest.raises(ValueError, match="free"):
        rf.fit_friction([0.1], [0.5], [0.01], [0.01], free=("bogus",))
    with pytest.raises(ValueError, match="finite"):
        rf.fit_dilatancy([0.1, np.nan], [0.5, 0.5], [0.01, 0.01], [0.01, 0.01])


def test_the_friction_fit_frees_only_the_parameters_the_points_determine():
    """Points on (μ1) over a short, nearly straight stretch of I (0.15–0.4, as the paper's three
    inclinations give) cannot separate μ_2 from I_0: the three-parameter fit's errors exceed its
    values and the fit keeps I_0 fixed. Points over 1e-3 <= I <= 3 see the whole saturating curve
    and determine all three. 30 points (the thinned core points of three scenes), noise 0.005 in
    μ (the committed DEM's is ~0.01), 1 % in I; true μ_s = 0.38, Δμ = 0.26, I_0 = 0.28."""
    rng = np.random.default_rng(11)

    def points(lo, hi, n=30):
        I = np.geomspace(lo, hi, n)
        mu = 0.38 + 0.26 * I / (I + 0.28) + rng.normal(0, 0.005, n)
        return I * (1 + rng.normal(0, 0.01, n)), mu, 0.01 * I, np.full(n, 0.005)

    short = rf.fit_friction_identifiable(*points(0.15, 0.4))
    assert short.free == ["mu_s", "dmu"] and short.fixed == {"I_0": pytest.approx(0.279)}
    tried = short.provenance["identifiability"]["tried"]
    assert not tried[0]["determined"] and max(tried[0]["relative_se"].values()) >= rf.MAX_RELATIVE_SE
    wide = rf.fit_friction_identifiable(*points(1e-3, 3.0))
    assert wide.free == ["mu_s", "dmu", "I_0"]
    assert wide.values["I_0"] == pytest.approx(0.28, rel=0.2) and wide.values["mu_s"] == pytest.approx(0.38, abs=0.01)
