"""Local μ(I) rheology for steady chute flow: the baseline route ``mu_i``.

Units d = ρ_p = g = 1 (stresses in ρ_p g d, velocities in (g d)^½). The rheology (GDR MiDi 2004;
Jop, Forterre & Pouliquen 2006) is stated here once, and `continuum.ngf` uses these functions:

- (μ1) friction  μ(I) = μ_s + (μ_2 − μ_s)/(1 + I_0/I), inertial number I = γ̇ d/(p/ρ_p)^½;
  inverse I(μ) = I_0 (μ − μ_s)/(μ_2 − μ) for μ_s < μ < μ_2, I = 0 (no shear) for μ ≤ μ_s;
- (μ2) dilatancy φ(I) = φ_max − (φ_max − φ_min) I (the solid fraction ν of EKT).

Steady, fully developed flow between the base z_b and the free surface h, in the mass
coordinate m(z) = ∫_z^h ν dz' (mass per basal area above z; m = M, the hold-up, at the base):

- normal momentum p = m cos θ;
- downslope momentum ds/dm = sin θ − 2(μ_w/l_y) p/ν, i.e. ds/dz = −ν sin θ + 2(μ_w/l_y) p with
  EKT's spanwise-averaged sidewall term of eq. 19 (`EKTModel.wall_coeff`, 0 without sidewalls);
- μ = s/p gives I(μ) and ν = φ(I); depth dζ/dm = 1/ν, so h − z_b = ζ(M) (∫ν dz = M);
- velocity du/dz = γ̇ = I p^½, u(z_b) = u_b, the base slip: DEM's value or 0 (the law has none).

The ODE in m is integrated by classical RK4 on a uniform m grid, and u by product integration
(I/ν linear on each interval times the exact √m weight), so a uniform-ν flow is exact to
rounding: without sidewalls μ = tan θ everywhere, ν is uniform and u − u_b =
I √(ν cos θ) (2/3)[H^{3/2} − (h − z)^{3/2}] (Bagnold), H = h − z_b = M/ν.

Limits of the law are verdicts, not crashes (status "no_steady_state", ``extra["reason"]``):
tan θ ≤ μ_s: the layer is static (``arrest``); tan θ ≥ μ_2: no I balances gravity
(``accelerating``); φ(I) ≤ 0 at the largest I (``dilute``: outside the law's range).

Parameter sets (``params``): a dict of the five parameters, or the name of a stored set ("fit",
fitted to this project's DEM by `validation.baseline_fit`; "jop2006", literature, labelled) looked
up in ``param_sets``, the content of the committed parameter file, which the caller reads and
passes in (this layer never reads the data set).

Profiles: z, ν, s, u, p as above; Q and T have no meaning in μ(I) and are filled with zeros
(``extra["no_meaning"]`` lists them), never NaN.

>>> from continuum.model import EKTModel
>>> jop = {**JOP2006, "phi_max": 0.5925, "phi_min": 0.4270}
>>> r = solve(EKTModel(en=0.7, theta_deg=26.0), params=jop)
>>> r.status, round(r.extra["I_b"], 4)
('ok', 0.1897)
>>> solve(EKTModel(en=0.7, theta_deg=18.0), params=jop).extra["reason"]
'arrest'
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any, Mapping

import numpy as np

from .model import EKTModel
from .result import SolveResult

ROUTE = "mu_i"

#: Literature set: glass beads, Jop, Forterre & Pouliquen (Nature 441, 2006). Their flow is
#: incompressible, so φ(I) is not theirs: ``phi_max``/``phi_min`` come from the committed fit.
JOP2006 = {"mu_s": math.tan(math.radians(20.9)), "mu_2": math.tan(math.radians(32.76)), "I_0": 0.279}


@dataclass(frozen=True)
class MuIParams:
    """Parameters of (μ1) and (μ2); ``label`` names the set (e.g. "fit", "jop2006")."""

    mu_s: float
    mu_2: float
    I_0: float
    phi_max: float
    phi_min: float
    label: str = "custom"

    def __post_init__(self) -> None:
        if not (0.0 < self.mu_s < 2.0):
            raise ValueError(f"mu_s (static friction) must satisfy 0 < mu_s < 2; got {self.mu_s!r}")
        if not (self.mu_s < self.mu_2 <= 3.0):
            raise ValueError(f"mu_2 (limiting friction) must satisfy mu_s < mu_2 <= 3; got {self.mu_2!r}")
        if not (0.0 < self.I_0 <= 10.0):
            raise ValueError(f"I_0 must satisfy 0 < I_0 <= 10; got {self.I_0!r}")
        if not (0.0 < self.phi_max < 1.0):
            raise ValueError(f"phi_max must satisfy 0 < phi_max < 1; got {self.phi_max!r}")
        if not (-1.0 <= self.phi_min <= self.phi_max):
            raise ValueError(f"phi_min must satisfy -1 <= phi_min <= phi_max; got {self.phi_min!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# ---------------------------------------------------------------- the constitutive law (μ1), (μ2)
def friction(I, p: MuIParams) -> np.ndarray:
    """(μ1) μ(I) = μ_s + (μ_2 − μ_s)/(1 + I_0/I); μ(0) = μ_s."""
    I = np.asarray(I, dtype=float)
    with np.errstate(divide="ignore"):
        return p.mu_s + (p.mu_2 - p.mu_s) * I / (I + p.I_0)


def inertial_number(mu, p: MuIParams):
    """Inverse of (μ1): I = I_0 (μ − μ_s)/(μ_2 − μ) on (μ_s, μ_2), 0 for μ ≤ μ_s, inf for μ ≥ μ_2."""
    if isinstance(mu, float):  # scalar fast path for the ODE right-hand side (same formula)
        return 0.0 if mu <= p.mu_s else (math.inf if mu >= p.mu_2 else p.I_0 * (mu - p.mu_s) / (p.mu_2 - mu))
    mu = np.asarray(mu, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        I = p.I_0 * (mu - p.mu_s) / (p.mu_2 - mu)
    return np.where(mu <= p.mu_s, 0.0, np.where(mu >= p.mu_2, np.inf, I))


def volume_fraction(I, p: MuIParams):
    """(μ2) φ(I) = φ_max − (φ_max − φ_min) I."""
    if isinstance(I, float):
        return p.phi_max - (p.phi_max - p.phi_min) * I
    return p.phi_max - (p.phi_max - p.phi_min) * np.asarray(I, dtype=float)


# ---------------------------------------------------------------- parameter sets
def resolve_params(spec: str | Mapping[str, Any] | MuIParams = "fit",
                   sets: Mapping[str, Any] | None = None) -> MuIParams:
    """A `MuIParams` from a set name (a key of ``sets["mu_i"]``, ``sets`` being the content of the
    committed parameter file, which the caller reads), a dict of the five parameters, or itself."""
    if isinstance(spec, MuIParams):
        return spec
    if isinstance(spec, Mapping):
        keys = ("mu_s", "mu_2", "I_0", "phi_max", "phi_min")
        missing = [k for k in keys if k not in spec]
        if missing:
            raise ValueError(f"params dict needs keys {list(keys)}; missing {missing}")
        return MuIParams(*(float(spec[k]) for k in keys), label=str(spec.get("label", "custom")))
    if not isinstance(spec, str):
        raise ValueError(f"params must be a set name, a dict or MuIParams; got {type(spec).__name__}")
    if sets is None:
        raise ValueError(f"params {spec!r} names a stored set: pass param_sets (the parameter file's content, "
                         "validation.baseline_fit.load_sets()) or a dict of mu_s, mu_2, I_0, phi_max, phi_min")
    known = sets.get("mu_i", {})
    if spec in known:
        v = known[spec]["values"]
        return MuIParams(v["mu_s"], v["mu_2"], v["I_0"], v["phi_max"], v["phi_min"], label=spec)
    raise ValueError(f"params must be one of {sorted(known)} (the stored sets) or a dict; got {spec!r}")


def base_velocity(model: EKTModel, base_slip: float | None) -> tuple[float, str]:
    """u_b and where it came from: ``base_slip`` if given, DEM's measured u_b, else 0 (no slip)."""
    if base_slip is not None:
        if not math.isfinite(base_slip) or base_slip < 0:
            raise ValueError(f"base_slip (u_b, (g d)^1/2) must be finite and >= 0; got {base_slip!r}")
        return float(base_slip), "given"
    if model.base == "measured" and model.u_b_measured is not None:
        return float(model.u_b_measured), "measured"
    return 0.0, "zero"


def limit_verdict(model: EKTModel, p: MuIParams) -> tuple[str, str] | None:
    """(reason, message) when tan θ lies outside the law's steady range, else None."""
    t = math.tan(model.theta)
    if t <= p.mu_s:
        return "arrest", (f"tan(theta) = {t:.4f} <= mu_s = {p.mu_s:.4f}: friction holds the layer, "
                          f"no flow below theta_s = {math.degrees(math.atan(p.mu_s)):.2f} deg (arrest)")
    if t >= p.mu_2:
        return "accelerating", (f"tan(theta) = {t:.4f} >= mu_2 = {p.mu_2:.4f}: no inertial number balances "
                                f"gravity above {math.degrees(math.atan(p.mu_2)):.2f} deg, the flow accelerates")
    return None


# ---------------------------------------------------------------- mechanics in the mass coordinate
def _rhs(m: float, s: float, model: EKTModel, p: MuIParams) -> tuple[float, float, float, float]:
    """(dζ/dm, ds/dm, I, ν) at mass m above and shear stress s (μ = s/p, tan θ at the surface)."""
    cos = math.cos(model.theta)
    mu = s / (m * cos) if m > 0 else math.tan(model.theta)
    I = inertial_number(float(mu), p)
    nu = volume_fraction(I, p)
    return 1.0 / nu, math.sin(model.theta) - model.wall_coeff * m * cos / nu, I, nu


def column(model: EKTModel, p: MuIParams, n: int) -> dict[str, np.ndarray]:
    """m, ζ, s, μ, I, ν on n uniform m nodes from the surface (m = 0) to the base (m = M), by RK4."""
    M = model.holdup
    m = np.linspace(0.0, M, n)
    dm = m[1] - m[0]
    zeta, s = np.zeros(n), np.zeros(n)
    for k in range(n - 1):
        a = _rhs(m[k], s[k], model, p)
        b = _rhs(m[k] + dm / 2, s[k] + dm / 2 * a[1], model, p)
        c = _rhs(m[k] + dm / 2, s[k] + dm / 2 * b[1], model, p)
        d = _rhs(m[k + 1], s[k] + dm * c[1], model, p)
        zeta[k + 1] = zeta[k] + dm / 6 * (a[0] + 2 * b[0] + 2 * c[0] + d[0])
        s[k + 1] = s[k] + dm / 6 * (a[1] + 2 * b[1] + 2 * c[1] + d[1])
    cos = math.cos(model.theta)
    with np.errstate(invalid="ignore", divide="ignore"):
        mu = np.where(m > 0, s / (m * cos), math.tan(model.theta))
    I = inertial_number(mu, p)
    return {"m": m, "zeta": zeta, "s": s, "mu": mu, "I": I, "nu": volume_fraction(I, p)}


def velocity_from_mass(m: np.ndarray, f: np.ndarray, cos_theta: float, u_b: float) -> np.ndarray:
    """u(m) = u_b + ∫_m^M f(m') (m' cos θ)^½ dm' (f = γ̇/(ν p^½), linear per interval, exact √m weight)."""
    ma, mb, fa, fb = m[:-1], m[1:], f[:-1], f[1:]
    w0 = (2 / 3) * (mb**1.5 - ma**1.5)
    w1 = (2 / 5) * (mb**2.5 - ma**2.5)
    seg = math.sqrt(cos_theta) * (fa * w0 + (fb - fa) / (mb - ma) * (w1 - ma * w0))
    tail = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
    return u_b + tail


def to_profile(model: EKTModel, col: dict[str, np.ndarray], gamma_over_sqrtp_nu: np.ndarray,
               u_b: float) -> dict[str, np.ndarray]:
    """Profile dict (base → surface, `PROFILE_COLUMNS`) from mass-coordinate columns; Q = T = 0."""
    cos = math.cos(model.theta)
    u = velocity_from_mass(col["m"], gamma_over_sqrtp_nu, cos, u_b)
    H = col["zeta"][-1]
    z = model.z_b + H - col["zeta"]
    rev = slice(None, None, -1)
    zeros = np.zeros_like(z)
    return {"z": z[rev], "nu": col["nu"][rev], "s": col["s"][rev], "u": u[rev], "Q": zeros, "T": zeros,
            "p": (col["m"] * cos)[rev]}


def solve(
    model: EKTModel,
    *,
    params: str | Mapping[str, Any] | MuIParams = "fit",
    param_sets: Mapping[str, Any] | None = None,
    base_slip: float | None = None,
    n: int = 401,
    **_ignored: Any,
) -> SolveResult:
    """Steady μ(I) chute flow for ``model`` (θ, hold-up, z_b, sidewalls); see the module docstring."""
    t0 = time.perf_counter()
    if not (3 <= int(n) <= 10**6):
        raise ValueError(f"n (mass nodes) must satisfy 3 <= n <= 1e6; got {n!r}")
    p = resolve_params(params, param_sets)
    u_b, u_b_source = base_velocity(model, base_slip)
    extra: dict[str, Any] = {"params": p.to_dict(), "u_b_source": u_b_source, "no_meaning": ["Q", "T"],
                             "theta_range_deg": steady_theta_range(p)}
    lim = limit_verdict(model, p)
    if lim is not None:
        extra["reason"] = lim[0]
        return SolveResult("no_steady_state", lim[1], ROUTE, model.to_dict(), {}, extra, time.perf_counter() - t0)
    I_top = float(inertial_number(math.tan(model.theta), p))
    if volume_fraction(I_top, p) <= 0:
        extra["reason"] = "dilute"
        msg = f"phi(I) <= 0 at I = {I_top:.3f} (tan theta = {math.tan(model.theta):.4f}): outside the dilatancy law"
        return SolveResult("no_steady_state", msg, ROUTE, model.to_dict(), {}, extra, time.perf_counter() - t0)
    col = column(model, p, int(n))
    prof = to_profile(model, col, col["I"] / col["nu"], u_b)
    plug = col["I"] <= 0
    extra.update(I_b=float(col["I"][-1]), I_top=I_top, thickness=float(col["zeta"][-1]),
                 plug_thickness=float(np.sum(np.diff(col["zeta"])[plug[1:]])), reason="")
    msg = f"mu(I) ({p.label}): I from {extra['I_b']:.4f} (base) to {I_top:.4f} (surface)"
    return SolveResult("ok", msg, ROUTE, model.to_dict(), prof, extra, time.perf_counter() - t0)


def steady_theta_range(p: MuIParams) -> list[float]:
    """[θ_s, θ_2] in degrees: steady flow exists for atan μ_s < θ < atan μ_2 (no sidewalls)."""
    return [math.degrees(math.atan(p.mu_s)), math.degrees(math.atan(p.mu_2))]
