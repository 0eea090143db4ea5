"""Local state of the relaxation route: ν from the pressure, transport coefficients in the mass
coordinate, heat capacity and the net local energy source (units d = ρ_p = g = 1).

The constitutive functions come from `continuum.constitutive` through `EKTModel.functions`
(Table 1, eqs. 21–24, 28); this module only re-expresses them in the mass coordinate m
(dm = ν dz), where the quasi-static normal balance fixes p and eq. 21 fixes ν(p, T).
"""

from __future__ import annotations

import math

import numpy as np

from .. import constitutive as c
from ..model import EKTModel

#: Temperature floor (in g d) that keeps ν < ν_c representable; reaching it is arrest evidence.
T_FLOOR = 1e-12
#: A shear rate below this (in (g/d)^½) is treated as this, so L = f0 u′/T^½ never vanishes.
SHEAR_FLOOR = 1e-12


def invert_pressure(model: EKTModel, p, T, guess=None, max_iter: int = 200) -> np.ndarray:
    """ν with f1(ν) T = p (eq. 21) per point: vectorised safeguarded Newton on ln f1, bracket (0, ν_c).

    f1 increases monotonically from 0 to ∞ on (0, ν_c), so the root is unique for p, T > 0;
    as T → 0 at fixed p, ν → ν_c from below (the arrest limit). ln f1 behaves like ln ν near 0
    and like −ln(ν_c − ν) near ν_c, so Newton on it converges fast at both ends; a step leaving
    the current bracket is replaced by bisection.

    >>> m = EKTModel(en=0.7, theta_deg=26.0)
    >>> round(float(invert_pressure(m, 9.4196 * 0.1, 0.1)[0]), 4)
    0.5
    """
    p = np.atleast_1d(np.asarray(p, dtype=float))
    T = np.atleast_1d(np.asarray(T, dtype=float))
    if np.any(~(p > 0)) or np.any(~(T > 0)) or np.any(~np.isfinite(p / T)):
        raise ValueError("invert_pressure needs finite p > 0 and T > 0")
    ln_target = np.log(np.broadcast_to(p / T, np.broadcast(p, T).shape))
    en, nu_c = model.en, model.nu_c
    lo = np.zeros_like(ln_target)
    hi = np.full_like(ln_target, nu_c)
    nu = np.full_like(ln_target, 0.5 * nu_c)
    if guess is not None:  # warm start (e.g. the previous sweep); any value in (0, ν_c) is safe
        nu = np.clip(np.broadcast_to(np.asarray(guess, dtype=float), nu.shape), 1e-6 * nu_c, nu_c * (1 - 1e-15))
    for _ in range(max_iter):
        f1 = model.f1(nu)
        g = np.log(f1) - ln_target
        above = g > 0
        hi = np.where(above, nu, hi)
        lo = np.where(above, lo, nu)
        step = g * f1 / model.f1_nu(nu)
        new = nu - step
        bad = ~((new > lo) & (new < hi))
        new = np.where(bad, 0.5 * (lo + hi), new)
        done = (np.abs(g) < 1e-14) | (hi - lo <= 4e-16 * nu_c)
        nu = np.where(done, nu, new)
        if np.all(done):
            break
        # keep strictly inside (0, ν_c) so the constitutive functions stay defined
        nu = np.clip(nu, np.nextafter(0.0, 1.0), np.nextafter(nu_c, 0.0))
    return nu


def transport(model: EKTModel, nu, T, f: dict | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass-coordinate transport coefficients (Du, DT, drift) at (ν, T), from eqs. 22 and 24.

    s = Du u_m with Du = f2 ν T^½; Q = −DT T_m + drift with DT = ν T^½ (f4 − f5 f1/f1,ν) and
    drift = ν f5 T^½ cos θ/f1,ν (ν_m eliminated through p = f1 T and ∂p/∂m = −cos θ).
    ``f``: the model's functions at ``nu`` if already evaluated.
    """
    nu = np.asarray(nu, dtype=float)
    f = model.functions(nu) if f is None else f
    sq = np.sqrt(T)
    Du = f["f2"] * nu * sq
    DT = nu * sq * (f["f4"] - f["f5"] * f["f1"] / f["f1_nu"])
    drift = nu * f["f5"] * sq * math.cos(model.theta) / f["f1_nu"]
    return Du, DT, drift


def heat_capacity(model: EKTModel, nu, compression: bool = True, f: dict | None = None) -> np.ndarray:
    """C = 3/2 + f1²/(ν² f1,ν): the compression work −p ∂(1/ν)/∂t at fixed p as heat capacity."""
    nu = np.asarray(nu, dtype=float)
    if not compression:
        return np.full_like(nu, 1.5)
    f = model.functions(nu) if f is None else f
    return 1.5 + f["f1"] ** 2 / (nu**2 * f["f1_nu"])


def local_source(model: EKTModel, p, T, u_m, guess=None, nu=None, f: dict | None = None) -> np.ndarray:
    """Net local energy source per unit mass, s u_m − Γ/ν, at pressure p, temperature T, shear u_m.

    ``nu`` (with ``f``, the model's functions there): ν(p, T) if the caller has it.
    """
    if nu is None:
        nu = invert_pressure(model, p, T, guess)
    f = model.functions(nu) if f is None else f
    prod = f["f2"] * nu * np.sqrt(T) * u_m**2
    L = model.correlation_length(nu, np.maximum(np.abs(nu * u_m), SHEAR_FLOOR), T)
    return prod - f["f3"] * T**1.5 / (L * nu)


def dnu_dT(nu, T, f: dict) -> np.ndarray:
    """∂ν/∂T at fixed p = f1(ν) T (eq. 21): −f1/(T f1,ν), from the model's functions ``f`` at ν."""
    return -f["f1"] / (T * f["f1_nu"])
