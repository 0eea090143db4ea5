"""Pointwise constitutive tests (`harness.constitutive_tests`) on synthetic profiles with a known
answer: profiles built from EKT's own laws give ratios of 1; a law scaled by a factor gives that
factor; the fit recovers known factors within its reported errors. Units d = ρ_p = g = 1."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from continuum import constitutive as c
from harness import constitutive_tests as ct

EN, MU = 0.7, 0.45


def ekt_profile(scale=None, noise=0.0, seed=0):
    """A dense flow whose fields obey eqs. 21–24 exactly at every point (ν, T, u′ smooth in z),
    with optional factors on a law's DEM value and relative noise (with matching s.e. columns)."""
    scale = scale or {}
    rng = np.random.default_rng(seed)
    z = np.linspace(0.0, 20.0, 401)
    nu = np.where((z > 1.0) & (z < 19.0), 0.50 + 0.04 * np.sin(z / 6.0), 0.0)
    T = 0.05 + 0.01 * z
    gd = 0.3 + 0.02 * z
    eps = c.epsilon(EN, MU)
    f = c.functions(np.clip(nu, 0.1, 0.58), EN, eps)
    L = f["f0"] * gd / np.sqrt(T)
    cols = {"z": z, "nu": nu, "T": T, "gamma_dot": gd,
            "p": scale.get("p", 1.0) * f["f1"] * T,
            "s": scale.get("s", 1.0) * f["f2"] * np.sqrt(T) * gd,
            "Gamma": scale.get("Gamma", 1.0) * f["f3"] * T ** 1.5 / L}
    cols["Qz"] = scale.get("Q", 1.0) * (-f["f4"] * np.sqrt(T) * np.gradient(T, z)
                                        - f["f5"] * T ** 1.5 * np.gradient(nu, z))
    df = pd.DataFrame(cols)
    for k in ("p", "s", "Gamma"):
        if noise:
            df[k] = df[k] * (1 + noise * rng.standard_normal(len(z)))
        df[f"{k}_se"] = noise * np.abs(df[k])
    return df


def test_ekts_own_profile_gives_ratios_of_one():
    pts = ct.pointwise(ekt_profile(), EN, MU)
    core = pts[pts.region == "core"]
    for law in ("p", "s", "Gamma", "L"):
        r = core[f"ratio_{law}"].dropna()
        assert len(r) > 100 and np.allclose(r, 1.0, rtol=1e-9), law
    # eq. 24 where resolved (the gradients of the profile itself: central differences, exact here
    # up to the difference of np.gradient's stencil at the same points)
    q = core["ratio_Q"].dropna()
    assert len(q) > 50 and np.allclose(q, 1.0, rtol=1e-9)


@pytest.mark.parametrize("law,factor", [("p", 1.3), ("s", 1.5), ("Gamma", 0.8), ("Q", 2.0)])
def test_a_scaled_law_gives_its_factor(law, factor):
    pts = ct.pointwise(ekt_profile({law: factor}), EN, MU)
    core = pts[pts.region == "core"]
    assert np.allclose(core[f"ratio_{law}"].dropna(), factor, rtol=1e-9)
    others = [k for k in ("p", "s", "Gamma") if k != law]
    for k in others:
        assert np.allclose(core[f"ratio_{k}"].dropna(), 1.0, rtol=1e-9)
    if law == "Gamma":  # L_DEM = f3 T^3/2/Γ: a Γ too large by 0.8^-1 ... is a length shorter by it
        assert np.allclose(core["ratio_L"].dropna(), 1 / factor, rtol=1e-9)


def test_the_fit_recovers_known_factors_within_its_errors():
    """Six noisy scenes (3 % noise per point) with p scaled by 1.2 at e_n 0.7 and s by 1.4: the
    fitted factors land within three of their reported errors."""
    per = {}
    for k in range(6):
        pts = ct.pointwise(ekt_profile({"p": 1.2, "s": 1.4}, noise=0.03, seed=k), EN, MU)
        per[f"x{k}"] = {"en": EN, "theta": 26.0, "summary": ct.summarize(pts)}
    fits = {(f["law"], f["en"]): f for f in ct.fit_factors(per)}
    for law, want in (("p", 1.2), ("s", 1.4), ("Gamma", 1.0)):
        f = fits[(law, "all")]
        assert abs(f["factor"] - want) <= 3 * f["factor_se"], (law, f)
        assert f["factor_se"] < 0.05
    assert fits[("p", "all")]["differs"] and not fits[("Gamma", "all")]["differs"]


def test_layered_points_are_excluded_at_small_width():
    df = ekt_profile()
    df.loc[100:110, "nu"] = 1.05  # a layer's centre plane at w = 0.1 d
    pts = ct.pointwise(df, EN, MU, w=0.1)
    assert pts.loc[100:110, "ratio_p"].isna().all()
