"""The top of the collisional layer measured in a steady DEM profile, against eqs. 36–38.

Units d = rho_p = g = 1. EKT's top boundary z = h is where the collisional flow meets the
ballistic layer; the paper's conditions there (Pasini & Jenkins; Jenkins & Hanes) are

    (36) nu_t T_t = 0.039,   (37) s_t = nu_t T_t tan(theta),   (38) Q_t = -nu_t T_t^3/2 tan^2(theta).

DEM does not say where h is, so this module evaluates the profile at candidate placements, each
the highest crossing above the densest point of the profile (scanning down from the free
surface; linear interpolation between grid points):

* ``pressure``: p = 0.039 (eq. 36 read with the full pressure);
* ``mean_free_path``: the mean free path d / (6 sqrt2 nu) equals the ballistic height T / g, i.e.
  6 sqrt2 nu T = 1 (nu T = 0.118): above it particles fly further than they rise between collisions;
* ``nu_fraction``: nu = ``fraction`` x nu_core (default 0.5; nu_core from the caller's one core
  definition, so that this module does not define another).

At each: z_t, nu_t, T_t and its components (the layer is anisotropic), p_t, s_t, Q_t with standard
errors (from the profile's ``*_se``, interpolated), and the ratios eqs. 36–38 predict to be 1:
nuT_over_0039 = nu_t T_t / 0.039, p_over_0039 = p_t / 0.039, s_over_ptan = s_t / (p_t tan theta),
s_over_nuTtan = s_t / (nu_t T_t tan theta), Q_over_eq38 = Q_t / (-nu_t T_t^3/2 tan^2 theta); their
errors by first-order propagation with independent inputs. Sign: Q > 0 upward (eq. 24), so eq. 38
says energy flows *down* out of the ballistic layer.

**In balance** (`balance_at`): the top is not a boundary with its own interaction (nothing
touches the flow there), so the coarse-grained fields obey the steady balances at every width
w; the layer above z_t must be carried and fed through the plane z_t:

    s_t = sin θ m_t,   σ_zz,t = cos θ m_t,   m_t = ∫_{z_t} ν dz        (eqs. 18–19, no sidewalls)
    Q_t = −∫_{z_t} (s u′ − Γ) dz                                            (eq. 20, no flux above)

with s u′ − Γ the profile's ``prod − Gamma``. `width_ladder` evaluates the ``pressure``
placement and these balances at each CG width, so a reader sees how far the values handed to
the ``measured`` top closure move with w and whether they hold the balances.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

P_TOP = 0.039  # eq. 36
NU_T_MFP = 1.0 / (6.0 * math.sqrt(2.0))  # nu T where d / (6 sqrt2 nu) = T / g
PLACEMENTS = ("pressure", "mean_free_path", "nu_fraction")
VALUES = ("nu", "T", "Txx", "Tyy", "Tzz", "p", "s", "Qz")


def _arr(prof, name):
    if name not in prof:
        raise ValueError(f"profile: missing column '{name}'")
    return np.asarray(prof[name], float)


def _crossing(z: np.ndarray, f: np.ndarray, lo: int) -> float:
    """Highest z (above index ``lo``) where f changes from < 0 (above) to >= 0 (below); NaN if none."""
    for i in range(len(z) - 1, lo, -1):
        a, b = f[i - 1], f[i]
        if np.isfinite(a) and np.isfinite(b) and a >= 0 > b:
            return float(z[i - 1] + (z[i] - z[i - 1]) * a / (a - b))
    return float("nan")


def top_heights(profile: Mapping[str, Any], nu_core: float, fraction: float = 0.5) -> dict[str, float]:
    """z_t of each placement of :data:`PLACEMENTS` (NaN where the profile has no such crossing)."""
    if not (math.isfinite(nu_core) and nu_core > 0):
        raise ValueError(f"nu_core must be a finite number > 0, got {nu_core!r}")
    if not (0 < fraction < 1):
        raise ValueError(f"fraction must be in (0, 1), got {fraction!r}")
    z, nu, T, p = (_arr(profile, k) for k in ("z", "nu", "T", "p"))
    lo = int(np.nanargmax(nu))
    return {
        "pressure": _crossing(z, p - P_TOP, lo),
        "mean_free_path": _crossing(z, nu * T - NU_T_MFP, lo),
        "nu_fraction": _crossing(z, nu - fraction * nu_core, lo),
    }


def _ratio(num, num_se, den, den_se):
    """r = num/den and its first-order standard error ((se_num/den)^2 + (num se_den/den^2)^2)^1/2,
    finite at num = 0; a zero denominator gives r = +-inf (NaN for 0/0) with an infinite error."""
    num, num_se, den, den_se = float(num), float(num_se), float(den), float(den_se)
    if den == 0:
        return (math.copysign(math.inf, num) if num else math.nan), math.inf
    return num / den, math.hypot(num_se / den, num * den_se / den**2)


def values_at(profile: Mapping[str, Any], z_t: float, theta_deg: float) -> dict[str, float]:
    """The fields and eq. 36–38 ratios at height ``z_t`` (see the module docstring)."""
    if not (0 < theta_deg < 90):
        raise ValueError(f"theta_deg must be in (0, 90), got {theta_deg!r}")
    z = _arr(profile, "z")
    out: dict[str, float] = {"z_t": float(z_t)}
    for k in VALUES:
        name = "Q" if k == "Qz" else k
        if not math.isfinite(z_t):
            out[f"{name}_t"] = out[f"{name}_t_se"] = float("nan")
            continue
        out[f"{name}_t"] = float(np.interp(z_t, z, _arr(profile, k)))
        se = profile[f"{k}_se"] if f"{k}_se" in profile else np.zeros_like(z)
        out[f"{name}_t_se"] = float(np.interp(z_t, z, np.asarray(se, float)))
    tt = math.tan(math.radians(theta_deg))
    nu, T, p, s, Q = (out[f"{k}_t"] for k in ("nu", "T", "p", "s", "Q"))
    nu_e, T_e, p_e, s_e, Q_e = (out[f"{k}_t_se"] for k in ("nu", "T", "p", "s", "Q"))
    nuT, nuT_e = nu * T, math.hypot(nu_e * T, T_e * nu)
    out["nuT_over_0039"], out["nuT_over_0039_se"] = nuT / P_TOP, nuT_e / P_TOP
    out["p_over_0039"], out["p_over_0039_se"] = p / P_TOP, p_e / P_TOP
    out["s_over_ptan"], out["s_over_ptan_se"] = _ratio(s, s_e, p * tt, p_e * tt)
    out["s_over_nuTtan"], out["s_over_nuTtan_se"] = _ratio(s, s_e, nuT * tt, nuT_e * tt)
    d38 = -nu * T**1.5 * tt**2
    d38_e = math.hypot(nu_e * T**1.5, 1.5 * nu * math.sqrt(max(T, 0.0)) * T_e) * tt**2
    out["Q_over_eq38"], out["Q_over_eq38_se"] = _ratio(Q, Q_e, d38, d38_e)
    out["T_anisotropy"] = out["Tzz_t"] / out["Txx_t"] if out["Txx_t"] else float("nan")
    return out


def _above(z: np.ndarray, f: np.ndarray, z_t: float) -> float:
    """∫_{z_t}^{z_max} f dz by the trapezoid rule, with f interpolated at z_t."""
    keep = z > z_t
    zz = np.concatenate([[z_t], z[keep]])
    ff = np.concatenate([[np.interp(z_t, z, f)], f[keep]])
    ok = np.isfinite(ff)
    return float(np.trapezoid(np.where(ok, ff, 0.0), zz))


def balance_at(profile: Mapping[str, Any], z_t: float, theta_deg: float, sidewalls: bool = False) -> dict[str, float]:
    """The balances of the layer above ``z_t`` (module docstring): ``m_t``, ``s_t_balance``,
    ``szz_t_balance``, ``Q_t_balance`` and the kernel values' ratios to them (``s_t_over_balance``,
    ``szz_t_over_balance``, ``Q_t_minus_balance``). With ``sidewalls`` the wall friction also carries
    the layer: the shear balance is not evaluated (NaN). Errors: ``Q_t_balance_se`` = ∫ se dz of
    the source (fully correlated points, an upper bound).

    >>> import numpy as np
    >>> z = np.linspace(0.0, 20.0, 2001)
    >>> nu = np.full_like(z, 0.5)                              # a uniform layer up to z = 20
    >>> th = np.radians(26.0)
    >>> prof = {"z": z, "nu": nu, "s": np.sin(th) * 0.5 * (20.0 - z), "szz": np.cos(th) * 0.5 * (20.0 - z),
    ...         "Qz": np.zeros_like(z), "prod": np.zeros_like(z), "Gamma": np.zeros_like(z)}
    >>> b = balance_at(prof, 10.0, 26.0)
    >>> round(b["m_t"], 6), round(b["s_t_over_balance"], 6), round(b["szz_t_over_balance"], 6)
    (5.0, 1.0, 1.0)
    """
    z = _arr(profile, "z")
    nu = _arr(profile, "nu")
    th = math.radians(theta_deg)
    nan = float("nan")
    out = {"m_t": nan, "s_t_balance": nan, "szz_t_balance": nan, "Q_t_balance": nan, "Q_t_balance_se": nan,
           "s_t_over_balance": nan, "szz_t_over_balance": nan, "Q_t_minus_balance": nan}
    if not math.isfinite(z_t):
        return out
    m = _above(z, nu, z_t)
    out["m_t"] = m
    out["szz_t_balance"] = m * math.cos(th)
    if "szz" in profile:
        out["szz_t_over_balance"] = float(np.interp(z_t, z, _arr(profile, "szz"))) / out["szz_t_balance"]
    if not sidewalls:
        out["s_t_balance"] = m * math.sin(th)
        out["s_t_over_balance"] = float(np.interp(z_t, z, _arr(profile, "s"))) / out["s_t_balance"]
    if "prod" in profile and "Gamma" in profile:
        src = _arr(profile, "prod") - _arr(profile, "Gamma")
        out["Q_t_balance"] = -_above(z, src, z_t)
        if "prod_se" in profile and "Gamma_se" in profile:
            se = np.hypot(_arr(profile, "prod_se"), _arr(profile, "Gamma_se"))
            out["Q_t_balance_se"] = _above(z, se, z_t)
        out["Q_t_minus_balance"] = float(np.interp(z_t, z, _arr(profile, "Qz"))) - out["Q_t_balance"]
    return out


#: Widths of the committed profiles (name → w in d), widest first.
LADDER = (("w1", 1.0), ("w05", 0.5), ("w025", 0.25), ("w01", 0.1))


def width_ladder(profiles: Mapping[str, Mapping[str, Any]], theta_deg: float, nu_core: float,
                 sidewalls: bool = False) -> list[dict[str, Any]]:
    """One row per CG width present in ``profiles`` (names of `LADDER`): the ``pressure``
    placement z_t, the values there (`values_at`) and the balances (`balance_at`)."""
    rows = []
    for name, w in LADDER:
        p = profiles.get(name)
        if p is None or "p" not in p:
            continue
        z_t = top_heights(p, nu_core)["pressure"]
        v = values_at(p, z_t, theta_deg)
        rows.append({"w": w, **{k: v[k] for k in ("z_t", "nu_t", "T_t", "p_t", "s_t", "s_t_se", "Q_t", "Q_t_se")},
                     **balance_at(p, z_t, theta_deg, sidewalls)})
    return rows


def sharp_top(profiles: Mapping[str, Mapping[str, Any]], theta_deg: float, nu_core: float) -> dict[str, Any]:
    """The top handed to the ``measured`` closure in the sharp-interface sense, as at the base
    (`harness.boundary_values`): the ``pressure`` placement and the values there on the profile
    of the smallest width (0.1 d), whose kernel no longer spreads the free surface's density over
    the plane z_t (at w = 1 d the layer above is smeared upwards: z_t sits ~1 d higher and ν_t is
    0.08 where the narrow widths converge on ~0.2). Systematic error of each value: its change
    from w = 0.25 to 0.1 d. Without w = 0.25 and 0.1 d profiles, the w = 1 d placement, with
    ``basis`` saying so.

    Returns ``measured`` (the keys of ``EKTModel.top_measured``), ``w``, ``basis``, and the
    statistical (``se``) and systematic (``sys``) errors of z_t, s_t and Q_t."""
    sharp = "w01" in profiles and "w025" in profiles
    name = "w01" if sharp else "w1"
    top = measured_top(profiles[name], theta_deg, nu_core)
    v = values_at(profiles[name], top["z_t"], theta_deg)
    prev = measured_top(profiles["w025"], theta_deg, nu_core) if sharp else None
    return {"measured": top, "w": dict(LADDER)[name],
            "basis": "sharp interface: the p = 0.039 placement at w = 0.1 d (systematic: the change from w = 0.25 d)"
            if sharp else "CG at w = 1 d (the entry has no w = 0.25 and 0.1 d profiles)",
            "se": {k: v[f"{k}_se"] for k in ("s_t", "Q_t")},
            "sys": {k: abs(top[k] - prev[k]) if prev else float("nan") for k in top}}


def top_table(profile: Mapping[str, Any], theta_deg: float, nu_core: float,
              fraction: float = 0.5) -> list[dict[str, Any]]:
    """Rows of the report table "eqs. 36–38 against DEM": one per placement (``placement``,
    ``definition``, then :func:`values_at`)."""
    defs = {"pressure": f"p = {P_TOP}", "mean_free_path": "d/(6 sqrt2 nu) = T/g",
            "nu_fraction": f"nu = {fraction:g} nu_core"}
    heights = top_heights(profile, nu_core, fraction)
    return [dict(placement=k, definition=defs[k], **values_at(profile, heights[k], theta_deg)) for k in PLACEMENTS]


def measured_top(profile: Mapping[str, Any], theta_deg: float, nu_core: float, placement: str = "pressure",
                 fraction: float = 0.5) -> dict[str, float]:
    """The DEM-measured top for the continuum routes' ``measured`` top closure: dict z_t, p_t,
    nu_t, T_t, s_t, Q_t at the chosen placement (:data:`PLACEMENTS`)."""
    if placement not in PLACEMENTS:
        raise ValueError(f"placement must be one of {PLACEMENTS}, got {placement!r}")
    z_t = top_heights(profile, nu_core, fraction)[placement]
    if not math.isfinite(z_t):
        raise ValueError(f"profile: no '{placement}' crossing above the densest point")
    v = values_at(profile, z_t, theta_deg)
    return {k: v[k] for k in ("z_t", "p_t", "nu_t", "T_t", "s_t", "Q_t")}
