"""EKT's constitutive laws tested point by point against the DEM (paper eqs. 20–24, 28).

Units d = ρ_p = g = 1. For each point of a coarse-grained steady profile (ν, u′ = γ̇, T, p, s,
Γ, Q_z and their standard errors) the ratio of the DEM's value to the law's prediction at the
DEM's own ν, T, u′:

- ``p``: p / (f1 T)                         (eq. 21, the pressure)
- ``s``: s / (f2 T^½ u′)                    (eq. 22, the viscosity)
- ``Gamma``: Γ / (f3 T^{3/2} / L), L = f0 u′ / T^½ as printed (eq. 23 with eq. 28)
- ``Gamma_Lfloor``: the same with L floored at 1 d (the usual reading, ``--L-floor 1``)
- ``L``: L_DEM / L, L_DEM = f3 T^{3/2} / Γ the correlation length the DEM implies (eq. 28)
- ``Q``: Q_z / (−f4 T^½ T′ − f5 T^{3/2} ν′)  (eq. 24, conduction and the ν′ term), only where the
  predicted flux exceeds three times its propagated error ("resolved"; elsewhere NaN)
- ``balance``: (s u′ − Γ) / Q_z′            (eq. 20 pointwise: a check of the measurement itself)

A ratio of 1 is the law. Errors are first-order propagations of the profiles' standard errors,
the fields taken as independent (ν's error enters through df/dν); gradients by central
differences of the profile (a w = 1 d profile is smooth on its grid, so they are resolved there).
Points are used where 0.05 < ν < ν_c − 0.005 (the functions are singular at ν_c) and T > 0; at
w = 0.1 d the layering makes ν a density of sphere centres (up to 1.1 in a layer's centre plane):
there points with ν ≥ 0.64 are excluded, and the rest are not solid fractions either, so the
w = 0.1 ratios are shown, never fitted.

Regions (`harness.dem.regions.region_masks`): ``base``, the 3 d above z_b = 1.5 d;
``top``, the 3 d below the free surface h; ``core``, between.

>>> import numpy as np, pandas as pd
>>> from continuum import constitutive as c
>>> z = np.linspace(0.0, 20.0, 201); nu = np.where((z > 1) & (z < 19), 0.55, 0.0); T = 0.1 + 0 * z
>>> eps = c.epsilon(0.7, 0.45); f = c.functions(np.clip(nu, 0.3, 0.58), 0.7, eps)
>>> prof = pd.DataFrame({"z": z, "nu": nu, "T": T, "gamma_dot": 0.5 + 0 * z, "p": 1.1 * f["f1"] * T,
...                      "s": f["f2"] * T ** 0.5 * 0.5, "Gamma": 0 * z + 1.0, "Qz": 0 * z})
>>> r = pointwise(prof, en=0.7, mu=0.45)
>>> core = r[r.region == "core"]
>>> round(float(core.ratio_p.median()), 6), round(float(core.ratio_s.median()), 6)
(1.1, 1.0)
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
import pandas as pd

from continuum import constitutive as c
from harness.dem import regions

__all__ = ["LAWS", "pointwise", "summarize", "fit_factors", "Z_B", "REGION_DEPTH"]

#: The laws tested, with a label for tables and figures.
LAWS = {
    "p": "eq. 21: p / (f1 T)",
    "s": "eq. 22: s / (f2 T^1/2 u')",
    "Gamma": "eq. 23: Gamma / (f3 T^3/2 / L), L as printed",
    "Gamma_Lfloor": "eq. 23: the same, L >= 1 d",
    "L": "eq. 28: L_DEM / (f0 u' / T^1/2)",
    "Q": "eq. 24: Q / (-f4 T^1/2 T' - f5 T^3/2 nu')",
    "balance": "eq. 20: (s u' - Gamma) / Q'",
}
#: The base's height (d) and the depth (d) of the base and top regions: the project's one
#: definition (`harness.dem.regions`).
Z_B = regions.Z_B
REGION_DEPTH = regions.LAYER
#: Solid fractions where the laws are evaluated: away from dilute gas and from ν_c's singularity.
NU_MIN, NU_GAP = 0.05, 0.005
#: Above this, a w = 0.1 d "solid fraction" is a density of centres (layering), not a solid fraction.
NU_LAYERED = 0.64


def _col(p: pd.DataFrame, name: str) -> np.ndarray:
    return p[name].to_numpy(float) if name in p else np.full(len(p), np.nan)


def _se(p: pd.DataFrame, name: str) -> np.ndarray:
    return _col(p, f"{name}_se") if f"{name}_se" in p else np.zeros(len(p))


def pointwise(profile: pd.DataFrame, en: float, mu: float, z_b: float = Z_B, w: float = 1.0,
              nu_c: float = c.NU_C) -> pd.DataFrame:
    """Per-point ratios (module docstring) of one steady profile: columns z, nu, region,
    ``ratio_<law>`` and ``ratio_<law>_se`` for each of `LAWS` (NaN where not evaluated), and
    ``L_dem`` (d). ``w``: the profile's CG width (d); at w < 0.5 d points with ν ≥ 0.64 are
    excluded (layering)."""
    z = _col(profile, "z")
    nu, T, gd = _col(profile, "nu"), _col(profile, "T"), _col(profile, "gamma_dot")
    p, s, G, Q = _col(profile, "p"), _col(profile, "s"), _col(profile, "Gamma"), _col(profile, "Qz")
    nu_se, T_se, gd_se = _se(profile, "nu"), _se(profile, "T"), _se(profile, "gamma_dot")
    p_se, s_se, G_se, Q_se = _se(profile, "p"), _se(profile, "s"), _se(profile, "Gamma"), _se(profile, "Qz")
    eps = c.epsilon(en, mu)
    ok = np.isfinite(nu) & np.isfinite(T) & (nu > NU_MIN) & (nu < nu_c - NU_GAP) & (T > 0)
    if w < 0.5:
        ok &= nu < NU_LAYERED
    nuq = np.where(ok, nu, 0.5 * nu_c)  # evaluate the functions only at valid points
    f = c.functions(nuq, en, eps, nu_c)
    dn = 1e-6
    fp = c.functions(nuq + dn, en, eps, nu_c)
    dlog = {k: (np.asarray(fp[k]) - np.asarray(f[k])) / (dn * np.asarray(f[k])) for k in ("f0", "f1", "f2", "f3", "f4", "f5")}

    def rel(*pairs):
        return np.sqrt(sum((a / np.where(b != 0, b, np.nan)) ** 2 for a, b in pairs))

    out: dict[str, Any] = {"z": z, "nu": nu, "w": np.full(len(z), w)}
    masks = regions.region_masks(z, z_b, regions.free_surface(z, np.nan_to_num(nu)), REGION_DEPTH)
    region = np.full(len(z), "", dtype=object)
    for name, m in masks.items():
        region[m] = name
    out["region"] = region
    sqT = np.sqrt(np.where(ok, T, np.nan))
    with np.errstate(divide="ignore", invalid="ignore"):
        # eq. 21
        pred = f["f1"] * T
        out["ratio_p"] = np.where(ok, p / pred, np.nan)
        out["ratio_p_se"] = np.abs(out["ratio_p"]) * rel((p_se, p), (T_se, T), (dlog["f1"] * nu_se, 1.0))
        # eq. 22
        pred = f["f2"] * sqT * gd
        out["ratio_s"] = np.where(ok & (gd > 0), s / pred, np.nan)
        out["ratio_s_se"] = np.abs(out["ratio_s"]) * rel((s_se, s), (0.5 * T_se, T), (gd_se, gd), (dlog["f2"] * nu_se, 1.0))
        # eqs. 23 and 28
        L = f["f0"] * np.abs(gd) / sqT
        L_se_rel = rel((gd_se, gd), (0.5 * T_se, T), (dlog["f0"] * nu_se, 1.0))
        pred = f["f3"] * T ** 1.5 / L
        out["ratio_Gamma"] = np.where(ok & (gd > 0), G / pred, np.nan)
        g_rel = rel((G_se, G), (1.5 * T_se, T), (dlog["f3"] * nu_se, 1.0))
        out["ratio_Gamma_se"] = np.abs(out["ratio_Gamma"]) * np.sqrt(g_rel ** 2 + L_se_rel ** 2)
        Lf = np.maximum(L, 1.0)
        out["ratio_Gamma_Lfloor"] = np.where(ok & (gd > 0), G / (f["f3"] * T ** 1.5 / Lf), np.nan)
        out["ratio_Gamma_Lfloor_se"] = np.abs(out["ratio_Gamma_Lfloor"]) * np.sqrt(
            g_rel ** 2 + np.where(L > 1.0, L_se_rel, 0.0) ** 2)
        L_dem = f["f3"] * T ** 1.5 / G
        out["L_dem"] = np.where(ok & (G > 0), L_dem, np.nan)
        out["L_printed"] = np.where(ok, L, np.nan)
        out["ratio_L"] = np.where(ok & (G > 0) & (gd > 0), L_dem / L, np.nan)
        out["ratio_L_se"] = np.abs(out["ratio_L"]) * np.sqrt(g_rel ** 2 + L_se_rel ** 2)
        # eq. 24: gradients by central differences
        dT, dnu = np.gradient(T, z), np.gradient(nu, z)
        dz = np.gradient(z)
        dT_se, dnu_se = T_se / (np.sqrt(2.0) * dz), nu_se / (np.sqrt(2.0) * dz)
        pred = -f["f4"] * sqT * dT - f["f5"] * T ** 1.5 * dnu
        pred_se = np.sqrt((f["f4"] * sqT * dT_se) ** 2 + (f["f5"] * T ** 1.5 * dnu_se) ** 2)
        resolved = ok & (np.abs(pred) > 3.0 * pred_se)
        out["ratio_Q"] = np.where(resolved, Q / pred, np.nan)
        out["ratio_Q_se"] = np.abs(out["ratio_Q"]) * rel((Q_se, Q), (pred_se, pred))
        # eq. 20: the balance itself (production − dissipation against the flux divergence)
        dQ = np.gradient(Q, z)
        dQ_se = Q_se / (np.sqrt(2.0) * dz)
        src = s * gd - G
        src_se = np.sqrt((s_se * gd) ** 2 + (s * gd_se) ** 2 + G_se ** 2)
        good = ok & (np.abs(dQ) > 3.0 * dQ_se)
        out["ratio_balance"] = np.where(good, src / dQ, np.nan)
        out["ratio_balance_se"] = np.abs(out["ratio_balance"]) * rel((src_se, src), (dQ_se, dQ))
    return pd.DataFrame(out)


def summarize(points: pd.DataFrame, w: float = 1.0) -> list[dict[str, Any]]:
    """Per law and region: the median ratio, the number of points, and the error of the region's
    mean ratio: the larger of the median pointwise s.e. (errors of neighbouring points are
    correlated through the kernel, so they do not average down) and the scatter over the region
    divided by √n_eff, n_eff = the region's extent / (2 w) (independent kernel widths)."""
    rows = []
    for region in ("base", "core", "top"):
        m = points["region"] == region
        if not m.any():
            continue
        extent = float(points.loc[m, "z"].max() - points.loc[m, "z"].min())
        n_eff = max(1.0, extent / (2.0 * w))
        for law in LAWS:
            r = points.loc[m, f"ratio_{law}"].to_numpy(float)
            se = points.loc[m, f"ratio_{law}_se"].to_numpy(float)
            good = np.isfinite(r)
            row = {"law": law, "region": region, "n_points": int(good.sum())}
            if good.sum() >= 3:
                med = float(np.median(r[good]))
                scatter = float(np.std(r[good])) / math.sqrt(n_eff)
                row.update(ratio=med, ratio_mean=float(np.mean(r[good])),
                           ratio_se=max(float(np.nanmedian(se[good])), scatter),
                           nu_min=float(points.loc[m, "nu"][good].min()), nu_max=float(points.loc[m, "nu"][good].max()))
            else:
                row.update(ratio=float("nan"), ratio_se=float("nan"), why="fewer than 3 resolved points")
            rows.append(row)
    return rows


def fit_factors(per_scene: Mapping[str, Mapping[str, Any]], region: str = "core") -> list[dict[str, Any]]:
    """One correction factor per law (and per law and e_n) over the scenes' ``region``: the
    inverse-variance weighted mean of the scenes' ratios, its error the larger of the weighted
    mean's and the between-scene scatter / √n (scenes differ by more than their errors where a
    law fails differently from scene to scene). ``per_scene``: {scene: {"en": e_n, "theta": θ,
    "summary": rows of `summarize`}}. ``differs`` = |factor − 1| > 2 errors."""
    out = []
    groups: dict[tuple, list[tuple[float, float, str]]] = {}
    for sid, d in per_scene.items():
        for r in d["summary"]:
            if r["region"] != region or not math.isfinite(r.get("ratio", float("nan"))):
                continue
            for key in ((r["law"], None), (r["law"], d["en"])):
                groups.setdefault(key, []).append((r["ratio"], r["ratio_se"], sid))
    for (law, en), vals in sorted(groups.items(), key=lambda kv: (kv[0][0], -1 if kv[0][1] is None else kv[0][1])):
        x = np.array([v[0] for v in vals])
        se = np.array([max(v[1], 1e-12) for v in vals])
        wts = 1.0 / se ** 2
        mean = float(np.sum(wts * x) / np.sum(wts))
        err = math.sqrt(1.0 / np.sum(wts))
        if len(x) > 1:
            err = max(err, float(np.std(x, ddof=1)) / math.sqrt(len(x)))
        out.append({"law": law, "en": "all" if en is None else en, "region": region, "factor": mean, "factor_se": err,
                    "n_scenes": len(x), "scenes": ", ".join(v[2] for v in vals),
                    "spread": float(np.ptp(x)) if len(x) > 1 else 0.0,
                    "differs": bool(abs(mean - 1.0) > 2.0 * err)})
    return out
