"""Fits of the baseline rheologies to DEM points, with standard errors, covariance and provenance.

Units d = ρ_p = g = 1. Three fits, each a weighted least-squares problem whose weights are the
effective variance σ_y² + (f′(x) σ_x)² (errors in both the DEM abscissa and ordinate):

- `fit_friction`: (μ1) μ(I) = μ_s + Δμ/(1 + I_0/I), Δμ = μ_2 − μ_s, to points (I, μ = s/p).
  In a steady chute without sidewalls s/p = tan θ at every depth, so the points of one
  inclination constrain only one combination of (μ_s, Δμ, I_0): with fewer than three distinct
  inclinations `free_friction_parameters` frees μ_s only and keeps Δμ and I_0 of Jop et al.
  (2006) fixed (recorded as ``fixed`` in the result); `fit_friction_identifiable` frees as many
  as the points determine (standard errors below half the values).
- `fit_dilatancy`: (μ2) ν = φ_max − (φ_max − φ_min) I to points (I, ν).
- `fit_amplitude`: the NGF amplitude A of `continuum.ngf` (and, for a fluidising base, the base
  fluidity g_wall) to ONE DEM velocity profile; the other scenarios are then predictions.

Covariances are those of the linearised problem scaled by max(1, χ²/dof), so systematic
scatter beyond the DEM standard errors widens them (never narrows). Coarse-graining at width w
correlates neighbouring points, so DEM points are thinned to a spacing ≥ w (1 d) before fitting.

DEM points come from coarse-grained profile CSVs: the committed data set's wide format
(``z, nu, vx, p, sxz, gamma_dot`` and ``*_se``; s = −σ_xz; `read_dem_profile` also reads a
report's long format, ``source, field, z, value, se``, for a user's own file). Where p or s is missing p is
hydrostatic, p(z) = cos θ ∫_z ν dz′, and s = p tan θ (steady, no sidewalls); γ̇ = du/dz by
central differences. Core points lie more than ``layer`` (3 d) above z_b and below the free
surface (the highest z where ν ≥ half the median of the denser half of the profile), the
regions of `validation.compare`.

``python -m validation.baseline_fit`` regenerates the committed parameter file
(`harness.layout.BASELINE_PARAMS`) from the committed DEM data set only (no-sidewall scenes on
the paper's base; the highest fidelity of each), never from a report's output; `load_sets` reads
it for the callers that pass ``param_sets`` to the baseline routes.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import re
import subprocess
import sys
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from scipy.optimize import least_squares

from continuum import mu_i, ngf
from continuum.fileio import atomic_write_text
from continuum.model import EKTModel
from harness import layout

RESULTS = layout.RESULTS_DIR


def load_sets(path: str | Path = layout.BASELINE_PARAMS) -> dict[str, Any]:
    """The committed parameter sets (``{"mu_i": {...}, "ngf": {...}}``; ``{}`` when the file does not
    exist yet): what the baseline routes take as ``param_sets``."""
    path = Path(path)
    if not path.is_file():
        return {}
    return json.loads(path.read_text())
FRICTION_NAMES = ("mu_s", "dmu", "I_0")
JOP_FRICTION = {"mu_s": mu_i.JOP2006["mu_s"], "dmu": mu_i.JOP2006["mu_2"] - mu_i.JOP2006["mu_s"],
                "I_0": mu_i.JOP2006["I_0"]}


@dataclass
class FitResult:
    """Fitted values with standard errors, covariance (order of ``free``) and provenance."""

    values: dict[str, float]
    se: dict[str, float]
    free: list[str]
    cov: list[list[float]]
    chi2: float
    dof: int
    n_points: int
    fixed: dict[str, float] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# ---------------------------------------------------------------- generic effective-variance WLS
def _wls(
    f: Callable[[np.ndarray, np.ndarray], np.ndarray],
    dfdx: Callable[[np.ndarray, np.ndarray], np.ndarray],
    x, y, sx, sy, beta0: Sequence[float], bounds: tuple[Sequence[float], Sequence[float]],
) -> tuple[np.ndarray, np.ndarray, float, int]:
    """β minimising Σ (y − f(x; β))²/(σ_y² + (f′ σ_x)²); returns β, cov (χ²/dof-scaled), χ², dof."""
    x, y, sx, sy = (np.asarray(a, dtype=float) for a in (x, y, sx, sy))
    if not (x.shape == y.shape == sx.shape == sy.shape) or x.size == 0:
        raise ValueError("x, y, sigma_x, sigma_y must be non-empty arrays of one shape")
    if np.any(sx < 0) or np.any(sy < 0) or not np.all(np.isfinite(np.concatenate([x, y, sx, sy]))):
        raise ValueError("data and standard errors must be finite, errors >= 0")

    def res(beta):
        var = sy**2 + (dfdx(x, beta) * sx) ** 2
        return (y - f(x, beta)) / np.sqrt(np.maximum(var, 1e-300))

    sol = least_squares(res, np.asarray(beta0, float), bounds=bounds, x_scale="jac", xtol=1e-14, ftol=1e-14,
                        gtol=1e-14, max_nfev=2000)
    dof = x.size - len(beta0)
    chi2 = float(np.sum(sol.fun**2))
    J = sol.jac
    cov = np.linalg.pinv(J.T @ J) * (max(1.0, chi2 / dof) if dof > 0 else np.inf)
    return sol.x, cov, chi2, dof


def _result(names, beta, cov, chi2, dof, n, fixed, prov) -> FitResult:
    values = dict(zip(names, map(float, beta)))
    se = {k: float(math.sqrt(max(cov[i, i], 0.0))) for i, k in enumerate(names)}
    return FitResult(values, se, list(names), cov.tolist(), chi2, dof, n, dict(fixed), prov)


# ---------------------------------------------------------------- (μ1) and (μ2)
def free_friction_parameters(mu: np.ndarray, resolution: float = 1e-3) -> tuple[str, ...]:
    """Identifiable (μ1) parameters: all three with ≥ 3 distinct μ levels (to ``resolution``), else μ_s."""
    levels = np.unique(np.round(np.asarray(mu, float) / resolution))
    return FRICTION_NAMES if levels.size >= 3 else ("mu_s",)


def fit_friction(I, mu, sigma_I, sigma_mu, free: Sequence[str] | None = None,
                 fixed: dict[str, float] | None = None, provenance: dict | None = None) -> FitResult:
    """(μ1) fit; ``free`` ⊂ (mu_s, dmu, I_0), the others from ``fixed`` (default Jop et al. 2006)."""
    free = tuple(free or free_friction_parameters(mu))
    bad = [k for k in free if k not in FRICTION_NAMES]
    if bad or not free:
        raise ValueError(f"free must be a non-empty subset of {FRICTION_NAMES}; got {list(free)}")
    fixed = {k: v for k, v in {**JOP_FRICTION, **(fixed or {})}.items() if k not in free}

    def full(beta):
        d = dict(fixed)
        d.update(zip(free, beta))
        return d["mu_s"], d["dmu"], d["I_0"]

    def f(x, beta):
        ms, dm, i0 = full(beta)
        return ms + dm * x / (x + i0)

    def dfdx(x, beta):
        _, dm, i0 = full(beta)
        return dm * i0 / (x + i0) ** 2

    lo = {"mu_s": 1e-3, "dmu": 1e-4, "I_0": 1e-4}
    hi = {"mu_s": 2.0, "dmu": 2.0, "I_0": 10.0}
    beta0 = [float(np.median(mu)) * 0.8 if k == "mu_s" else JOP_FRICTION[k] for k in free]
    beta, cov, chi2, dof = _wls(f, dfdx, I, mu, sigma_I, sigma_mu, beta0,
                                ([lo[k] for k in free], [hi[k] for k in free]))
    return _result(free, beta, cov, chi2, dof, len(np.atleast_1d(I)), fixed, provenance or {})


#: Nested subsets of (μ1)'s parameters, most to fewest free (the others from Jop et al. 2006).
FRICTION_SUBSETS = (("mu_s", "dmu", "I_0"), ("mu_s", "dmu"), ("mu_s",))
#: A fitted parameter counts as determined when its standard error is below this fraction of its value.
MAX_RELATIVE_SE = 0.5


def fit_friction_identifiable(I, mu, sigma_I, sigma_mu, provenance: dict | None = None) -> FitResult:
    """(μ1) fit with the most free parameters the data determine: the first subset of
    `FRICTION_SUBSETS` (allowed by `free_friction_parameters`) whose every standard error is below
    `MAX_RELATIVE_SE` of its value. Points that lie on a nearly straight stretch of μ(I) (a few
    inclinations, I within a factor ~3) fit the saturating law as well with I_0 fixed as with it
    free, and the three-parameter fit then trades μ_2 against I_0 along a valley of the χ²
    (errors of several times the values); the subset that is determined is kept, and
    ``provenance["identifiability"]`` records every subset tried with its relative errors and χ²/dof."""
    allowed = set(free_friction_parameters(mu))
    tried = []
    fit = None
    for free in FRICTION_SUBSETS:
        if not set(free) <= allowed:
            continue
        fit = fit_friction(I, mu, sigma_I, sigma_mu, free=free, provenance=provenance)
        rel = {k: (fit.se[k] / abs(fit.values[k]) if fit.values[k] else math.inf) for k in free}
        ok = all(r < MAX_RELATIVE_SE for r in rel.values())
        tried.append({"free": list(free), "relative_se": rel, "chi2_per_dof": fit.chi2 / fit.dof if fit.dof else None,
                      "determined": ok})
        if ok:
            break
    assert fit is not None  # ("mu_s",) is always allowed
    fit.provenance = {**(provenance or {}), "identifiability": {
        "rule": f"most free parameters whose standard errors are all < {MAX_RELATIVE_SE:g} x their values",
        "tried": tried}}
    return fit


def fit_dilatancy(I, nu, sigma_I, sigma_nu, provenance: dict | None = None) -> FitResult:
    """(μ2) fit of (φ_max, φ_max − φ_min) to points (I, ν); values also list φ_min."""
    f = lambda x, b: b[0] - b[1] * x  # noqa: E731
    dfdx = lambda x, b: -b[1] * np.ones_like(x)  # noqa: E731
    beta, cov, chi2, dof = _wls(f, dfdx, I, nu, sigma_I, sigma_nu, [0.6, 0.2], ([0.0, -2.0], [1.0, 2.0]))
    r = _result(("phi_max", "dphi"), beta, cov, chi2, dof, len(np.atleast_1d(I)), {}, provenance or {})
    r.values["phi_min"] = r.values["phi_max"] - r.values["dphi"]
    r.se["phi_min"] = math.sqrt(max(cov[0, 0] + cov[1, 1] - 2 * cov[0, 1], 0.0))
    return r


def _se_sum(r: FitResult, names: Sequence[str]) -> float:
    """Standard error of the sum of the named parameters (fixed ones count 0), from the covariance."""
    idx = [r.free.index(k) for k in names if k in r.free]
    C = np.asarray(r.cov)[np.ix_(idx, idx)]
    return float(math.sqrt(max(float(C.sum()), 0.0)))


def mu_i_values(fric: FitResult, dil: FitResult) -> dict[str, float]:
    """The five (μ1)–(μ2) parameters of a fit pair (fixed ones included)."""
    d = {**fric.fixed, **fric.values}
    return {"mu_s": d["mu_s"], "mu_2": d["mu_s"] + d["dmu"], "I_0": d["I_0"],
            "phi_max": dil.values["phi_max"], "phi_min": dil.values["phi_min"]}


# ---------------------------------------------------------------- NGF amplitude
def fit_amplitude(model: EKTModel, z, u, se_u, params, base_slip: float, A0: float = 0.5,
                  g_wall0: float | None = None, provenance: dict | None = None, **ngf_options) -> FitResult:
    """A (and, with ``g_wall0`` set, the base fluidity g_wall of base_bc "wall") minimising the
    weighted misfit of the NGF velocity to DEM (z, u ± se_u) on z_b ≤ z ≤ h_NGF."""
    z, u, se_u = (np.asarray(a, float) for a in (z, u, se_u))
    keep = (z >= model.z_b) & np.isfinite(u) & (se_u > 0)
    z, u, se_u = z[keep], u[keep], se_u[keep]
    wall = g_wall0 is not None
    names = ("A", "g_wall") if wall else ("A",)
    opts = dict(ngf_options, base_bc="wall") if wall else dict(ngf_options)

    def res(beta):
        extra = {"g_wall": float(beta[1])} if wall else {}
        r = ngf.solve(model, params=params, A=float(beta[0]), base_slip=base_slip, **opts, **extra)
        if not r.ok:
            return np.full(z.size, 1e6)
        pr = r.profile
        out = (np.interp(z, pr["z"], pr["u"], right=np.nan) - u) / se_u
        return np.where(np.isfinite(out), out, 0.0)  # DEM points above the NGF surface do not count

    x0 = [A0, g_wall0] if wall else [A0]
    bounds = ([0.0, 0.0], [5.0, 100.0]) if wall else ([0.0], [5.0])
    sol = least_squares(res, x0, bounds=bounds, diff_step=1e-4, xtol=1e-10, max_nfev=400)
    dof = z.size - len(names)
    chi2 = float(np.sum(sol.fun**2))
    cov = np.linalg.pinv(sol.jac.T @ sol.jac) * max(1.0, chi2 / dof)
    out = _result(names, sol.x, cov, chi2, dof, z.size, {}, dict(provenance or {}))
    if not wall and sol.x[0] < 1e-6:  # optimum on the bound A = 0: the curvature says nothing; a limit
        target = chi2 + max(1.0, chi2 / dof)
        lo, hi = 0.0, 5.0
        for _ in range(30):  # bisection: χ²(A) rises monotonically away from the bound
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if float(np.sum(res([mid]) ** 2)) < target else (lo, mid)
        out.values["A"] = 0.0
        out.se["A"] = None  # undefined at the bound (strict JSON: null)
        out.provenance["at_bound"] = "A = 0 (local limit); A_upper_1sigma is the one-sided limit"
        out.values["A_upper_1sigma"] = hi
    out.provenance["rms_u"] = float(np.sqrt(np.mean((sol.fun * se_u) ** 2)))
    return out


# ---------------------------------------------------------------- DEM profiles → points
def read_dem_profile(path: str | Path) -> dict[str, np.ndarray]:
    """DEM columns of a profile CSV (long or wide layout, see module) as arrays; ``u`` = vx."""
    path = Path(path)
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{path}: no rows")
    if "source" in rows[0]:  # long layout of the report's figure CSVs
        out: dict[str, list] = {}
        for r in rows:
            if r["source"].startswith("DEM"):
                out.setdefault(r["field"], []).append((float(r["z"]), float(r["value"]), float(r["se"] or "nan")))
        if "nu" not in out:
            raise ValueError(f"{path}: no DEM rows")
        z = np.array([v[0] for v in out["nu"]])
        prof = {"z": z}
        for k, vals in out.items():
            if not np.allclose([v[0] for v in vals], z):
                raise ValueError(f"{path}: DEM field {k} is not on the nu grid")
            prof[k] = np.array([v[1] for v in vals])
            prof[k + "_se"] = np.array([v[2] for v in vals])
    else:
        prof = {k: np.array([float(r[k]) if r[k] not in ("", None) else np.nan for r in rows]) for k in rows[0]}
    if "vx" in prof and "u" not in prof:
        prof["u"], prof["u_se"] = prof["vx"], prof.get("vx_se", np.full_like(prof["vx"], np.nan))
    if "sxz" in prof and "s" not in prof:
        prof["s"], prof["s_se"] = -prof["sxz"], prof.get("sxz_se", np.full_like(prof["sxz"], np.nan))
    return prof


def free_surface(z: np.ndarray, nu: np.ndarray) -> float:
    """Highest z with ν ≥ half the median of the denser half of the profile (see module)."""
    ok = np.isfinite(nu)
    half = 0.5 * float(np.median(np.sort(nu[ok])[ok.sum() // 2:]))
    return float(z[np.nonzero(ok & (nu >= half))[0][-1]])


def dem_points(prof: dict[str, np.ndarray], theta_deg: float, z_b: float = 1.5, layer: float = 3.0,
               spacing: float = 1.0) -> dict[str, Any]:
    """Core points (I, μ, ν) ± se, ``spacing`` d apart (the CG width), and the base slip u(z_b)."""
    z, nu, u = prof["z"], prof["nu"], prof["u"]
    se = lambda k: np.nan_to_num(prof.get(k + "_se", np.zeros_like(z)), nan=0.0)  # noqa: E731
    th = math.radians(theta_deg)
    if "p" in prof and np.all(np.isfinite(prof["p"])) and "s" in prof:
        p, s, sp, ss = prof["p"], prof["s"], se("p"), se("s")
        hydro = False
    else:
        dz = np.diff(z)
        above = np.concatenate([np.cumsum((0.5 * (nu[1:] + nu[:-1]) * dz)[::-1])[::-1], [0.0]])
        p, s = above * math.cos(th), above * math.sin(th)
        sp = ss = np.zeros_like(z)
        hydro = True
    gd = np.gradient(u, z)
    su = se("u")
    sgd = np.sqrt(np.roll(su, 1) ** 2 + np.roll(su, -1) ** 2) / np.maximum(np.roll(z, -1) - np.roll(z, 1), 1e-12)
    h = free_surface(z, nu)
    core = (z >= z_b + layer) & (z <= h - layer) & (p > 0)
    step = max(1, int(round(spacing / float(np.median(np.diff(z))))))
    thin = np.zeros_like(core)
    thin[np.nonzero(core)[0][::step]] = True
    core = thin
    sqp = np.sqrt(np.where(p > 0, p, np.nan))
    I = gd / sqp
    sI = np.sqrt((sgd / sqp) ** 2 + (0.5 * I * sp / np.where(p > 0, p, np.nan)) ** 2)
    mu = s / np.where(p > 0, p, np.nan)
    smu = np.abs(mu) * np.sqrt((ss / np.where(s != 0, s, np.nan)) ** 2 + (sp / np.where(p > 0, p, np.nan)) ** 2)
    smu = np.nan_to_num(smu, nan=0.0)
    return {"I": I[core], "sI": sI[core], "mu": mu[core], "smu": smu[core], "nu": nu[core], "snu": se("nu")[core],
            "z": z[core], "u_b": float(np.interp(z_b, z, u)), "h_dem": h, "hydrostatic": hydro, "n": int(core.sum())}


# ---------------------------------------------------------------- data discovery and the committed file
SCEN = re.compile(r"en(?P<en>[0-9.]+)-th(?P<th>[0-9.]+)(?P<rest>[-\w]*)")


def discover(results: Path = RESULTS) -> dict[str, dict[str, Any]]:
    """No-sidewall DEM profiles per scenario of the committed data set (paper > standard > quick)."""
    found: dict[str, dict[str, Any]] = {}
    rank = {"paper": 4, "standard": 3, "quick": 2, "smoke": 1}
    for f in sorted(results.glob("dem_*/*/*/profiles_w1.csv")):
        level, engine, scen = f.parts[-4][4:], f.parts[-3], f.parts[-2]
        m = SCEN.fullmatch(scen)
        if not m or m["rest"]:
            continue
        cand = {"path": f, "level": level, "engine": engine, "en": float(m["en"]), "theta": float(m["th"].rstrip("."))}
        if scen not in found or rank.get(level, 0) > rank.get(found[scen]["level"], 0):
            found[scen] = cand
    return found


def data_sha256(prof: dict[str, np.ndarray]) -> str:
    """sha256 of the DEM columns a fit reads (z, ν, u and their errors, p and s when present):
    stable when a report CSV is rewritten with other routes' rows but the same DEM data."""
    h = hashlib.sha256()
    for k in ("z", "nu", "nu_se", "u", "u_se", "p", "p_se", "s", "s_se"):
        if k in prof:
            h.update(k.encode())
            h.update(np.ascontiguousarray(prof[k], dtype="<f8").tobytes())
    return h.hexdigest()


def _git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=RESULTS, capture_output=True, text=True, timeout=10)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def build(results: Path = RESULTS, ngf_scenario: str | None = None) -> dict[str, Any]:
    """The content of the committed parameter file: fit and literature sets with provenance."""
    data = discover(results)
    if not data:
        raise ValueError(f"no DEM profiles with DEM rows found under {results}")
    pts, inputs = [], []
    for scen, d in sorted(data.items()):
        prof = read_dem_profile(d["path"])
        pt = dem_points(prof, d["theta"])
        pt.update(scenario=scen, prof=prof, **{k: d[k] for k in ("en", "theta", "level", "engine")})
        pts.append(pt)
        inputs.append({"scenario": scen, "file": str(d["path"].relative_to(results.parent.parent)),
                       "data_sha256": data_sha256(prof), "level": d["level"], "engine": d["engine"],
                       "core_points": pt["n"], "u_b_dem": pt["u_b"], "h_dem": pt["h_dem"],
                       "p_hydrostatic": pt["hydrostatic"]})
    cat = {k: np.concatenate([p[k] for p in pts]) for k in ("I", "sI", "mu", "smu", "nu", "snu")}
    prov = {"inputs": inputs, "core": "z_b + 3 d <= z <= h_DEM - 3 d (z_b = 1.5 d)",
            "method": "effective-variance weighted least squares, covariance scaled by chi2/dof",
            "generated_by": "python -m validation.baseline_fit", "git_commit": _git_commit(),
            "generated_at": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    prov["point_spacing_d"] = 1.0
    fric = fit_friction_identifiable(cat["I"], cat["mu"], cat["sI"], cat["smu"], provenance=prov)
    dil = fit_dilatancy(cat["I"], cat["nu"], cat["sI"], cat["snu"], provenance=prov)
    fit_vals = mu_i_values(fric, dil)
    fit_se = {"mu_s": fric.se.get("mu_s", 0.0), "mu_2": _se_sum(fric, ("mu_s", "dmu")), "I_0": fric.se.get("I_0", 0.0),
              "phi_max": dil.se["phi_max"], "phi_min": dil.se["phi_min"]}
    jop = {**mu_i.JOP2006, "phi_max": fit_vals["phi_max"], "phi_min": fit_vals["phi_min"]}
    out: dict[str, Any] = {
        "units": "d = rho_p = g = 1",
        "mu_i": {
            "fit": {"values": fit_vals, "se": fit_se, "friction_fit": fric.to_dict(), "dilatancy_fit": dil.to_dict(),
                    "label": "fit to the DEM core points of this project", "provenance": prov},
            "jop2006": {"values": jop, "label": "glass beads, Jop, Forterre & Pouliquen, Nature 441 (2006): "
                        "mu_s = tan 20.9 deg, mu_2 = tan 32.76 deg, I_0 = 0.279 (phi(I) from the DEM fit: "
                        "their flow is incompressible)"},
        },
        "ngf": {"jop2006": {"values": {"A": ngf.A_HK2013},
                            "label": "A = 0.48, Henann & Kamrin, PNAS 110 (2013), glass beads with Jop's mu(I)"}},
    }
    # the nonlocal amplitude: fitted on ONE scenario, predicted on the others
    # the paper's own comparison scene where present: highest level, highest e_n, θ nearest 26°
    target = ngf_scenario or max(pts, key=lambda p: (p["level"] == "paper", p["en"], -abs(p["theta"] - 26.0)))["scenario"]
    tp = next(p for p in pts if p["scenario"] == target)
    model = EKTModel(en=tp["en"], theta_deg=tp["theta"])
    prof = tp["prof"]
    common = {**prov, "scenario": target, "field": "u", "base_slip": tp["u_b"], "mu_i_set": "fit", "form": "kh2015"}
    afit = fit_amplitude(model, prof["z"], prof["u"], prof["u_se"], fit_vals, tp["u_b"],
                         provenance={**common, "base_bc": "zero"})
    out["ngf"]["fit"] = {"values": dict(afit.values), "se": afit.se, "fit": afit.to_dict(), "mu_i_set": "fit",
                         "base_bc": "zero",
                         "label": f"A fitted to the DEM velocity of {target} (mu(I) set 'fit', g = 0 at the base)"}
    wfit = fit_amplitude(model, prof["z"], prof["u"], prof["u_se"], fit_vals, tp["u_b"], A0=0.3, g_wall0=3.0,
                         provenance={**common, "base_bc": "wall"})
    out["ngf"]["fit_wall"] = {"values": dict(wfit.values), "se": wfit.se, "fit": wfit.to_dict(), "mu_i_set": "fit",
                              "base_bc": "wall",
                              "label": f"A and base fluidity g_wall fitted to the DEM velocity of {target} "
                                       "(mu(I) set 'fit', fluidising base)"}
    out["mu_i"]["fit_wall"] = {"values": fit_vals, "label": "alias of 'fit' (the mu(I) set of NGF 'fit_wall')"}
    return out


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    out = build()
    atomic_write_text(layout.BASELINE_PARAMS, json.dumps(out, indent=2) + "\n")
    v, se = out["mu_i"]["fit"]["values"], out["mu_i"]["fit"]["se"]
    print(", ".join(f"{k} = {v[k]:.4f} ± {se[k]:.4f}" for k in v), "; NGF", out["ngf"]["fit"]["values"],
          "se", out["ngf"]["fit"]["se"], f"-> {layout.BASELINE_PARAMS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
