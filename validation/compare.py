"""Comparison of continuum profiles with coarse-grained DEM profiles (units d = ρ_p = g = 1).

The regions (base, core, top) and the free surface h_DEM of a DEM profile have one definition,
`harness.dem.regions` (``free_surface``, ``region_masks``, ``core_mean`` are re-exported here).

Errors are root-mean-square differences over each region, after linear interpolation of the
model onto the DEM points; a model that does not cover a DEM point (its h is lower) is
counted in ``coverage`` rather than extrapolated.

>>> import numpy as np
>>> z = np.linspace(1.5, 20, 100)
>>> dem = {"z": z, "nu": np.where(z < 18, 0.55, 0.0), "T": np.ones_like(z), "vx": z}
>>> m = {"z": z, "nu": np.full_like(z, 0.55), "T": np.ones_like(z), "u": z}
>>> e = region_errors(dem, m, z_b=1.5)
>>> e["core"]["nu"]["rms"], e["core"]["u"]["rms"]
(0.0, 0.0)
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from harness.dem.regions import LAYER, Z_B, core_mean, free_surface, region_masks

__all__ = ["free_surface", "region_masks", "core_mean", "region_errors", "profile_difference", "fit_wall_friction"]

#: DEM column name for each continuum profile column.
DEM_NAME = {"nu": "nu", "T": "T", "u": "vx", "p": "p", "s": "s", "Q": "Qz"}  # s = −σ_xz of the CG (eq. 14)


def region_errors(
    dem: Mapping[str, Any], model: Mapping[str, Any], z_b: float = Z_B, layer: float = LAYER,
    fields: tuple[str, ...] = ("nu", "T", "u"),
) -> dict[str, dict[str, dict[str, float]]]:
    """RMS and mean differences model − DEM per region and field, with coverage fractions."""
    zd = np.asarray(dem["z"], float)
    h = free_surface(zd, np.asarray(dem["nu"], float))
    masks = region_masks(zd, z_b, h, layer)
    zm = np.asarray(model["z"], float)
    out: dict[str, dict[str, dict[str, float]]] = {}
    for reg, mask in masks.items():
        out[reg] = {}
        for f in fields:
            dname = DEM_NAME.get(f, f)
            if dname not in dem or f not in model or zm.size < 2:
                continue
            yd = np.asarray(dem[dname], float)
            covered = mask & (zd >= zm[0]) & (zd <= zm[-1]) & np.isfinite(yd)
            n_total = int(mask.sum())
            if covered.sum() == 0:
                out[reg][f] = {"rms": float("nan"), "mean": float("nan"), "rel_rms": float("nan"),
                               "coverage": 0.0, "n": n_total}
                continue
            ym = np.interp(zd[covered], zm, np.asarray(model[f], float))
            diff = ym - yd[covered]
            scale = float(np.mean(np.abs(yd[covered]))) or 1.0
            rms = float(np.sqrt(np.mean(diff**2)))
            out[reg][f] = {"rms": rms, "mean": float(np.mean(diff)), "rel_rms": rms / scale,
                           "coverage": float(covered.sum()) / max(n_total, 1), "n": n_total}
    return out


def profile_difference(a: Mapping[str, Any], b: Mapping[str, Any], fields=("nu", "T", "u")) -> dict[str, float]:
    """Max relative difference between two continuum profiles on their common z-range."""
    za, zb = np.asarray(a["z"], float), np.asarray(b["z"], float)
    lo, hi = max(za[0], zb[0]), min(za[-1], zb[-1])
    zz = np.linspace(lo, hi, 200)
    out = {}
    for f in fields:
        ya = np.interp(zz, za, np.asarray(a[f], float))
        yb = np.interp(zz, zb, np.asarray(b[f], float))
        scale = max(float(np.max(np.abs(yb))), 1e-12)
        out[f] = float(np.max(np.abs(ya - yb)) / scale)
    out["dh"] = float(za[-1] - zb[-1])
    return out


def fit_wall_friction(z: np.ndarray, s_over_p: np.ndarray, theta_deg: float, h: float, l_y: float,
                      weights: np.ndarray | None = None) -> tuple[float, float]:
    """Fit μ_w of eq. 51, s/p = tan θ − (μ_w/l_y)(h − z), by weighted least squares on the core.

    Returns (μ_w, standard error). The intercept is fixed at tan θ, as in the paper's Fig. 9. The
    points of a coarse-grained profile are not independent (a w = 1 d kernel on a grid of ~0.07 d
    correlates ~30 neighbours), so the residual-based s.e. is multiplied by the square root of the
    residuals' correlation length in points (`harness.time_mean.blocking` along z; 1 for
    independent points).
    """
    from harness.time_mean import MIN_BLOCKS, blocking

    x = (h - np.asarray(z, float)) / l_y
    y = np.tan(np.radians(theta_deg)) - np.asarray(s_over_p, float)
    w = np.ones_like(x) if weights is None else np.asarray(weights, float)
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(w) & (w > 0)
    x, y, w = x[ok], y[ok], w[ok]
    if x.size < 3:
        return float("nan"), float("nan")
    mu = float(np.sum(w * x * y) / np.sum(w * x * x))
    resid = y - mu * x
    dof = max(x.size - 1, 1)
    se = float(np.sqrt(np.sum(w * resid**2) / dof / np.sum(w * x * x)))
    order = np.argsort(x)
    tau = float(blocking(np.sqrt(w[order]) * resid[order], trend_dof=1).tau) if x.size >= 2 * MIN_BLOCKS else 1.0
    return mu, se * float(np.sqrt(max(tau, 1.0)))
