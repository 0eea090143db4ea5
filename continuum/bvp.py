"""Two-point boundary-value route: the ODE system of eqs. 30–35 with the BCs of eqs. 36–42.

Units d = ρ_p = g = 1 (z in d, u in (gd)^½, T in gd, s and p in ρ_p g d, Q in ρ_p (gd)^{3/2}).

Formulation
-----------
The unknown free-surface height h is a parameter of a fixed domain ζ = (z − z_b)/(h − z_b) ∈ [0, 1]
(``solve_bvp``'s ``p = [ln(h − z_b)]``, so the thickness stays positive). The state vector is

    y = [a, s, u, Q, ln T, m],   ν = ν_c / (1 + e^{−a})

so that 0 < ν < ν_c and T > 0 hold by construction during the Newton iterations (the constitutive
functions are singular at ν_c and undefined at T ≤ 0). The right-hand side is eqs. 30–35:

- ν′ = (Q f1/(f4 T^½) − ν cos θ) / [T (f1,ν − f1 f5/f4)]                          (eq. 30)
- s′ = −ν sin θ + 2(μ_w/l_y) f1 T                                           (eq. 31, eq. 19)
- u′ = s/(f2 T^½)                                                             (eq. 32, eq. 22)
- Q′ = s u′ − Γ,  Γ = f3 T^{3/2}/L,  L = f0 u′/T^½ (EKT) or 1 (classic), L ≥ L_floor (eq. 33)
- T′ = (−Q/(f4 T^½) + f5 ν cos θ/(f1,ν f4)) / (1 − f1 f5/(f1,ν f4))           (eq. 34)
- m′ = ν                                                                              (eq. 35)

Boundary conditions (7 = 6 states + h): at the top ν_t T_t = 0.039·k, s_t = ν_t T_t tan θ,
Q_t = −ν_t T_t^{3/2} tan²θ, m_t = M (eqs. 36–38, 42; k = ``top_scale``, `continuum.boundary`); at
the base Richman's slip and energy flux (eqs. 39–40) or the measured u_b, Q_b, and m_b = 0 (eq. 41).

Solution strategy
-----------------
A direct solve from the supplied ``guess`` (a converged neighbour) is tried first. Without one (or
if it fails), the solve starts from a *relaxed* problem — the same equations with the top shear
stress s_t of eq. 37 multiplied by σ₀ = 10 (then 20, 40, 5), p_t and Q_t as printed — solved by a
Newton homotopy from a spline of `relaxed_guess` (`homotopy_solve`), and continues σ down to the
model's value in ln σ with an adaptive step (`continuum.continuation.continue_top_shear`).

Why σ (measured, see the existence map in ``validation/``): with the BCs as printed no case of
the paper converges (the open problem of the reference notes); with σ ≈ 4–5 the branch of
steady dense-core solutions begins. Scaling p_t, s_t and Q_t together (``top_scale``) leaves the
top layer's production/dissipation ratio f0 s³/(f2² f3 T³) unchanged and never converged.

If the branch ends before the target the result is "no_steady_state" with the branch end (the
smallest σ with a converged solution), the reason (``top_layer_dilutes``: ν_t → 0 while h grows;
``nu_to_nu_c``; ``T_to_0``; ``fold``) and the last states in ``extra``; if not even the relaxed
problem converges, or the time limit is hit, "diverged". Every "ok" is re-verified by
`continuum.checks.verify` on a 2·10⁴-point evaluation of the collocation solution (collocation
and BC residuals, 0 < ν < ν_c, T > 0, s > 0, balances, ∫ν dz = M to 1e-6 relative).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import solve_bvp

from . import algebraic, boundary
from .model import EKTModel
from .result import PROFILE_COLUMNS, SolveResult

ROUTE = "bvp"

#: Clip of ν inside the right-hand side (the logistic variable cannot reach the ends, but it can
#: round to ν_c in floating point for large a).
_NU_LO, _NU_HI_REL = 1e-8, 1e-10
#: Clip of ln T in the right-hand side (keeps exp finite; physical solutions are far inside).
_LNT_LO, _LNT_HI = -40.0, 20.0
#: Floor on the shear stress in Γ = f2 f3 T^{5/2}/(f0 s); an "ok" solution must have s > 0 anyway.
_S_FLOOR = 1e-12

#: Factors on the top shear stress s_t of the relaxed problems from which the continuation starts.
#: Measured: with s_t ×10 (p_t, Q_t as printed) the homotopy converges in < 1 s for e_n = 0.5, θ = 24°,
#: whereas scaling p_t, s_t, Q_t together (``top_scale``) leaves the production/dissipation ratio of
#: the top layer, ∝ s³/T³, unchanged and did not converge for any factor up to 100.
RELAXED_SHEAR_SCALES = (10.0, 20.0, 40.0, 5.0)


class _Timeout(Exception):
    """Raised inside the right-hand side when the wall-clock budget is spent."""


# ---------------------------------------------------------------- variable transforms
def nu_from_a(a: np.ndarray, nu_c: float) -> np.ndarray:
    """ν = ν_c/(1 + e^{−a}), clipped to [1e-8, ν_c(1 − 1e-10)]."""
    nu = nu_c / (1.0 + np.exp(-np.clip(a, -700.0, 700.0)))
    return np.clip(nu, _NU_LO, nu_c * (1.0 - _NU_HI_REL))


def a_from_nu(nu: np.ndarray, nu_c: float) -> np.ndarray:
    """Inverse of `nu_from_a`: a = ln(ν/(ν_c − ν))."""
    nu = np.asarray(nu, dtype=float)
    return np.log(nu / (nu_c - nu))


# ---------------------------------------------------------------- physics: eqs. 30–35
def derivatives(model: EKTModel, nu, s, Q, T) -> dict[str, np.ndarray]:
    """d/dz of ν, s, u, Q, T, m from eqs. 30–35 at given (ν, s, Q, T), vectorised.

    Inputs must be inside the domain (0 < ν < ν_c, T > 0); the route clips before calling.
    """
    f = model.functions(nu)
    f1, f1n, f2, f4, f5 = f["f1"], f["f1_nu"], f["f2"], f["f4"], f["f5"]
    cos_t, sin_t = math.cos(model.theta), math.sin(model.theta)
    sqT = np.sqrt(T)
    du = s / (f2 * sqT)
    L = model.correlation_length(nu, np.maximum(du, _S_FLOOR), T)
    gamma = f["f3"] * T * sqT / L
    dnu = (Q * f1 / (f4 * sqT) - nu * cos_t) / (T * (f1n - f1 * f5 / f4))
    dT = (-Q / (f4 * sqT) + f5 * nu * cos_t / (f1n * f4)) / (1.0 - f1 * f5 / (f1n * f4))
    return {
        "nu": dnu,
        "s": -nu * sin_t + model.wall_coeff * f1 * T,
        "u": du,
        "Q": s * du - gamma,
        "T": dT,
        "m": nu,
    }


def _unpack(model: EKTModel, y: np.ndarray):
    nu = nu_from_a(y[0], model.nu_c)
    T = np.exp(np.clip(y[4], _LNT_LO, _LNT_HI))
    return nu, y[1], y[2], y[3], T, y[5]


def _make_fun(model: EKTModel, deadline: float, forcing=None):
    """Right-hand side in ζ; ``forcing(ζ)`` (6 × n) is subtracted (homotopy of `relaxed_solve`)."""
    nu_c = model.nu_c

    def fun(zeta, y, p):
        if time.perf_counter() > deadline:
            raise _Timeout
        H = math.exp(float(np.clip(p[0], -20.0, 20.0)))
        nu, s, _u, Q, T, _m = _unpack(model, y)
        d = derivatives(model, nu, np.maximum(s, _S_FLOOR) if model.correlation else s, Q, T)
        da = d["nu"] * nu_c / (nu * (nu_c - nu))
        out = H * np.vstack([da, d["s"], d["u"], d["Q"], d["T"] / T, d["m"]])
        if forcing is not None:
            out = out - forcing(zeta)
        return np.nan_to_num(out, nan=1e30, posinf=1e30, neginf=-1e30)

    return fun


def top_values(model: EKTModel, shear_scale: float = 1.0) -> tuple[float, float, float]:
    """(ν_t T_t, s_t, −Q_t/T_t^½) of eqs. 36–38 (with the model's top_scale), s_t times ``shear_scale``."""
    from .checks import top_shear_target

    return boundary.top_pressure(model), top_shear_target(model, shear_scale), -boundary.top_flux(model, 1.0)


def boundary_residuals(model: EKTModel, bottom: dict[str, float], top: dict[str, float],
                       shear_scale: float = 1.0) -> np.ndarray:
    """The 7 BC residuals (eqs. 36–42), each scaled to be O(1) relative, from physical values.

    ``bottom`` and ``top`` hold ν, s, u, Q, T, m at z_b and h. Order: top pressure, top shear,
    top flux, top mass, base slip, base flux, base mass. Used by the solver and by the checks.
    """
    P_t, S_t, q_t = top_values(model, shear_scale)
    Q_t = -q_t * math.sqrt(top["T"])
    M = model.holdup
    nb, sb, ub, Qb, Tb = bottom["nu"], bottom["s"], bottom["u"], bottom["Q"], bottom["T"]
    if model.base == "richman":
        u_bc = boundary.base_slip(model, nb, max(sb, _S_FLOOR), Tb)
        Q_bc = boundary.base_flux(model, nb, max(sb, _S_FLOOR), ub, Tb)
    else:
        u_bc, Q_bc = float(model.u_b_measured), float(model.Q_b_measured)
    # Scales: the natural magnitude of each quantity, so that a residual of 1e-8 means 1e-8 relative.
    q_scale = abs(sb * ub) + abs(Q_bc) + 1e-3
    return np.array(
        [
            math.log(top["nu"] * top["T"] / P_t),
            top["s"] / S_t - 1.0,
            (top["Q"] - Q_t) / (abs(Q_t) + P_t * math.sqrt(top["T"])),
            (top["m"] - M) / M,
            (ub - u_bc) / (abs(u_bc) + math.sqrt(Tb)),
            (Qb - Q_bc) / q_scale,
            bottom["m"] / M,
        ]
    )


def _make_bc(model: EKTModel, offset=None, shear_scale: float = 1.0):
    """BC residuals in solver variables; ``offset`` (7,) is subtracted (homotopy)."""

    def bc(ya, yb, p):
        vals = []
        for y in (ya, yb):
            nu, s, u, Q, T, m = _unpack(model, y[:, None])
            vals.append({"nu": float(nu[0]), "s": float(s[0]), "u": float(u[0]), "Q": float(Q[0]),
                         "T": float(T[0]), "m": float(m[0])})
        r = boundary_residuals(model, vals[0], vals[1], shear_scale)
        if offset is not None:
            r = r - offset
        return np.nan_to_num(r, nan=1e30, posinf=1e30, neginf=-1e30)

    return bc


# ---------------------------------------------------------------- guesses
@dataclass
class BVPState:
    """A BVP iterate/solution in solver variables: mesh ζ, state y (6 × n), thickness H = h − z_b."""

    zeta: np.ndarray
    y: np.ndarray
    H: float

    @classmethod
    def from_profile(cls, model: EKTModel, prof: dict[str, np.ndarray]) -> "BVPState":
        """Solver variables from a physical profile (z, ν, s, u, Q, T; m is ∫ν dz from z_b)."""
        z = np.asarray(prof["z"], dtype=float)
        nu = np.clip(np.asarray(prof["nu"], dtype=float), 1e-6, model.nu_c * (1 - 1e-9))
        T = np.maximum(np.asarray(prof["T"], dtype=float), 1e-12)
        m = np.concatenate([[0.0], np.cumsum(0.5 * (nu[1:] + nu[:-1]) * np.diff(z))])
        H = float(z[-1] - z[0])
        y = np.vstack([a_from_nu(nu, model.nu_c), prof["s"], prof["u"], prof["Q"], np.log(T), m])
        return cls((z - z[0]) / H, y, H)

    def profile(self, model: EKTModel, sol=None, n_min: int = 0) -> dict[str, np.ndarray]:
        zeta = self.zeta
        y = self.y
        if sol is not None and n_min > len(zeta):
            zeta = np.union1d(zeta, np.linspace(0.0, 1.0, n_min))
            zeta = zeta[np.concatenate([[True], np.diff(zeta) > 1e-9])]  # drop near-duplicates
            zeta[-1] = 1.0
            y = sol.sol(zeta)
        nu, s, u, Q, T, m = _unpack(model, y)
        z = model.z_b + zeta * self.H
        p = model.functions(nu)["f1"] * T
        return {"z": z, "nu": nu, "s": np.asarray(s), "u": np.asarray(u), "Q": np.asarray(Q), "T": T,
                "p": p, "m": np.asarray(m)}


def relaxed_guess(model: EKTModel, n: int = 161) -> BVPState:
    """A rough profile for the relaxed problem: algebraic dense core plus a dilute top ramp.

    Core ν from the full algebraic relation (eq. 43, `algebraic.nu_full`), 0.55 if it has no root;
    p = p_t + ν cos θ (h − z) (eq. 18), T = p/f1(ν) (eq. 21), ν ramping to 0.25 over the top 1 d,
    s from eq. 19, u from eq. 22 and the base slip, Q from the constitutive law (eq. 24).
    """
    nu_core = algebraic.nu_full(model) or 0.55
    nu_core = min(nu_core, model.nu_c - 0.01)
    th = model.theta
    H = model.holdup / nu_core + 0.5
    z = model.z_b + H * np.linspace(0.0, 1.0, n)
    depth = model.z_b + H - z
    nu_t = 0.25
    ramp = np.clip(depth / 1.0, 0.0, 1.0)
    nu = nu_t + (nu_core - nu_t) * ramp * (2 - ramp)
    P_t = boundary.top_pressure(model)
    f = model.functions(nu)
    # m from the top: depth-integrated ν, then p (eq. 18) and T (eq. 21)
    mass_above = np.concatenate([np.cumsum((0.5 * (nu[1:] + nu[:-1]) * np.diff(z))[::-1])[::-1], [0.0]])
    p = P_t * f["f1"][-1] / nu_t + mass_above * math.cos(th)
    T = p / f["f1"]
    s = boundary.top_shear(model) + mass_above * math.sin(th) - model.wall_coeff * np.concatenate(
        [np.cumsum((0.5 * (p[1:] + p[:-1]) * np.diff(z))[::-1])[::-1], [0.0]])
    s = np.maximum(s, boundary.top_shear(model))
    du = s / (f["f2"] * np.sqrt(T))
    u_b = (boundary.base_slip(model, float(nu[0]), float(s[0]), float(T[0])) if model.base == "richman"
           else float(model.u_b_measured))
    u = u_b + np.concatenate([[0.0], np.cumsum(0.5 * (du[1:] + du[:-1]) * np.diff(z))])
    Q = -f["f4"] * np.sqrt(T) * np.gradient(T, z) - f["f5"] * T**1.5 * np.gradient(nu, z)
    return BVPState.from_profile(model, {"z": z, "nu": nu, "s": s, "u": u, "Q": Q, "T": T})


# ---------------------------------------------------------------- one raw solve
@dataclass
class RawSolve:
    """Outcome of one call of ``solve_bvp`` (no verdict yet)."""

    converged: bool
    state: BVPState | None
    sol: Any
    message: str
    residual: float
    niter: int


def solve_raw(model: EKTModel, guess: BVPState, tol: float = 1e-6, max_nodes: int = 5000,
              deadline: float | None = None, forcing=None, bc_offset=None,
              shear_scale: float = 1.0) -> RawSolve:
    """One ``solve_bvp`` call from ``guess``; never raises (timeouts and numeric errors reported)."""
    deadline = time.perf_counter() + 60.0 if deadline is None else deadline
    fun, bc = _make_fun(model, deadline, forcing), _make_bc(model, bc_offset, shear_scale)
    try:
        with np.errstate(all="ignore"):
            sol = solve_bvp(fun, bc, guess.zeta, guess.y, p=np.array([math.log(guess.H)]), tol=tol,
                            max_nodes=max_nodes, bc_tol=tol)
    except _Timeout:
        return RawSolve(False, None, None, "wall-clock limit reached inside solve_bvp", math.inf, 0)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        return RawSolve(False, None, None, f"solve_bvp raised {type(exc).__name__}: {exc}", math.inf, 0)
    res = float(np.max(sol.rms_residuals)) if sol.rms_residuals is not None and len(sol.rms_residuals) else math.inf
    if not np.all(np.isfinite(sol.y)) or not np.isfinite(sol.p[0]):
        return RawSolve(False, None, sol, "non-finite iterate", math.inf, sol.niter)
    if not -20.0 < float(sol.p[0]) < 20.0:  # thickness outside (2e-9, 5e8) d: a runaway iterate
        return RawSolve(False, None, sol, f"runaway thickness ln(h - z_b) = {float(sol.p[0]):.3g}", math.inf, sol.niter)
    state = BVPState(sol.x, sol.y, math.exp(float(sol.p[0])))
    return RawSolve(sol.status == 0, state, sol, sol.message, res, sol.niter)


# ---------------------------------------------------------------- relaxed start (homotopy)
def model_shear_scale(model: EKTModel) -> float:
    """The model's own factor on the top shear stress s_t (1 unless the model defines the variant)."""
    return float(getattr(model, "top_shear_scale", 1.0))


def homotopy_solve(model: EKTModel, shear_scale: float, tol: float = 1e-4, max_nodes: int = 3000,
                   deadline: float | None = None, n_guess: int = 201) -> tuple[RawSolve | None, str]:
    """Solve the BVP from `relaxed_guess` by a Newton homotopy in λ ∈ [0, 1].

    The guess g is smoothed by a cubic spline; the problem y′ = f(y) − (1−λ)[f(g) − g′] with BCs
    bc(y) − (1−λ) bc(g) has the exact solution g at λ = 0 and is the true problem at λ = 1. λ is
    stepped adaptively (halved on failure, ×1.5 on success). Returns (raw solve at λ = 1, message)
    or (None, why it stopped).
    """
    from scipy.interpolate import CubicSpline

    deadline = time.perf_counter() + 60.0 if deadline is None else deadline
    g = relaxed_guess(model, n=n_guess)
    p0 = [math.log(g.H)]
    spline = CubicSpline(g.zeta, g.y, axis=1)
    f_nominal = _make_fun(model, deadline)

    def R(z):
        return f_nominal(z, spline(z), p0) - spline(z, 1)

    try:
        bc0 = _make_bc(model, shear_scale=shear_scale)(g.y[:, 0], g.y[:, -1], p0)
    except _Timeout:
        return None, "time limit"
    state = BVPState(g.zeta, spline(g.zeta), g.H)
    lam, dl = 0.0, 0.25
    while dl > 2e-3:
        if time.perf_counter() > deadline:
            return None, f"time limit during the homotopy (lambda = {lam:.3f})"
        l1 = min(1.0, lam + dl)
        raw = solve_raw(model, state, tol=tol, max_nodes=max_nodes, deadline=deadline,
                        forcing=lambda z, c=1.0 - l1: c * R(z), bc_offset=(1.0 - l1) * bc0,
                        shear_scale=shear_scale)
        if raw.converged:
            lam, state = l1, raw.state
            if lam >= 1.0:
                return raw, "homotopy converged"
            dl *= 1.5
        else:
            dl /= 2.0
    return None, f"homotopy stalled at lambda = {lam:.3f}"


# ---------------------------------------------------------------- the route
def state_summary(model: EKTModel, state: BVPState) -> dict[str, float]:
    """Scalars of a BVP state (for traces and evidence)."""
    prof = state.profile(model)
    return {"h": float(prof["z"][-1]), "nu_b": float(prof["nu"][0]), "nu_max": float(np.max(prof["nu"])),
            "nu_t": float(prof["nu"][-1]), "T_min": float(np.min(prof["T"])), "T_b": float(prof["T"][0]),
            "u_b": float(prof["u"][0]), "u_top": float(prof["u"][-1]), "Q_b": float(prof["Q"][0]),
            "nodes": int(len(state.zeta))}


def result_from_state(model: EKTModel, raw: RawSolve, tol: float, t0: float,
                      extra: dict[str, Any] | None = None) -> SolveResult:
    """Verdict on a converged raw solve: "ok" only when `continuum.checks.verify` passes."""
    from . import checks

    extra = dict(extra or {})
    state = raw.state
    prof = state.profile(model, raw.sol, n_min=201)
    fine = state.profile(model, raw.sol, n_min=20001)
    bc_res = boundary_residuals(model, {k: float(v[0]) for k, v in prof.items()},
                                {k: float(v[-1]) for k, v in prof.items()}, model_shear_scale(model))
    extra.update(Q_b=float(prof["Q"][0]), nodes=int(len(state.zeta)), residual=raw.residual,
                 bc_residual=float(np.max(np.abs(bc_res))), niter=raw.niter)
    report = checks.verify(model, fine, tol=tol, collocation_residual=raw.residual)
    extra["checks"] = report.to_dict()
    out = {k: prof[k] for k in PROFILE_COLUMNS}
    if report.ok:
        msg = f"converged: {len(state.zeta)} nodes, collocation residual {raw.residual:.2e}; checks passed"
        return SolveResult("ok", msg, ROUTE, model.to_dict(), out, extra, time.perf_counter() - t0)
    extra["reason"] = "checks_failed"
    msg = "solve_bvp converged but the independent checks failed: " + "; ".join(report.failures)
    return SolveResult("diverged", msg, ROUTE, model.to_dict(), out, extra, time.perf_counter() - t0)


def solve(model: EKTModel, tol: float = 1e-6, max_nodes: int = 5000, time_limit_s: float = 60.0,
          guess: SolveResult | BVPState | dict | None = None, continuation: bool = True,
          relaxed_shear_scales: tuple[float, ...] = RELAXED_SHEAR_SCALES) -> SolveResult:
    """Solve steady EKT chute flow as a BVP (see the module docstring).

    ``tol``: collocation and BC tolerance of ``solve_bvp`` (relative); ``max_nodes`` and
    ``time_limit_s`` bound the work (never a hang). ``guess``: a converged neighbour (a
    `SolveResult` with a profile, a `BVPState`, or a profile dict); tried first. ``continuation``:
    without a guess, or if the direct solve fails, start from a relaxed top shear stress
    (``relaxed_shear_scales`` × s_t) and continue it down to the model's value.
    Returns a `SolveResult` whose ``extra`` holds ``Q_b``, ``nodes``, ``residual`` and, when not
    "ok", ``reason`` and ``branch_end`` (the smallest top-shear factor with a converged solution).
    """
    t0 = time.perf_counter()
    if not (1e-12 <= tol <= 1e-1):
        raise ValueError(f"tol must satisfy 1e-12 <= tol <= 0.1; got {tol!r}")
    if not (50 <= max_nodes <= 10**6):
        raise ValueError(f"max_nodes must satisfy 50 <= max_nodes <= 1e6; got {max_nodes!r}")
    if not (0.0 < time_limit_s <= 3600.0):
        raise ValueError(f"time_limit_s must satisfy 0 < time_limit_s <= 3600; got {time_limit_s!r}")
    g = _as_state(model, guess)
    try:
        return _solve(model, tol, max_nodes, t0 + time_limit_s, time_limit_s, g, continuation,
                      relaxed_shear_scales, t0)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        # inputs were validated above: a ValueError here comes from a runaway iterate reaching
        # the constitutive functions' domain checks, i.e. a numerical failure, not bad input
        return _failure(model, "diverged", f"numerical failure: {type(exc).__name__}: {exc}", t0,
                        {"Q_b": None, "nodes": None, "residual": None, "tol": tol, "reason": "numerical_error"})


def _solve(model: EKTModel, tol: float, max_nodes: int, deadline: float, time_limit_s: float,
           g: BVPState | None, continuation: bool, relaxed_shear_scales: tuple[float, ...],
           t0: float) -> SolveResult:
    base_extra: dict[str, Any] = {"Q_b": None, "nodes": None, "residual": None, "tol": tol}
    target = model_shear_scale(model)

    if g is not None:
        raw = solve_raw(model, g, tol, max_nodes, deadline, shear_scale=target)
        if raw.converged:
            r = result_from_state(model, raw, tol, t0, {**base_extra, "path": "direct"})
            if r.ok or not continuation:
                return r
        elif not continuation:
            return _failure(model, "diverged", f"direct solve from the guess failed: {raw.message}", t0,
                            {**base_extra, "reason": "direct_solve_failed"})

    from .continuation import continue_top_shear

    trace = continue_top_shear(model, target=target, tol=tol, max_nodes=max_nodes, deadline=deadline,
                               start_scales=relaxed_shear_scales)
    extra = {**base_extra, "path": "top_shear_continuation", **trace.evidence()}
    if trace.reached and trace.raw is not None:
        return result_from_state(model, trace.raw, tol, t0, extra)
    if trace.start_scale is None:
        status = "diverged"
        msg = (f"no converged solution even for the relaxed top shear stresses "
               f"{list(relaxed_shear_scales)} x s_t: {trace.message}")
        extra["reason"] = "no_relaxed_start" if not trace.timed_out else "time_limit"
    elif trace.reason == "final_solve_failed":
        status = "diverged"
        msg = f"continuation reached the target, but {trace.message}"
    elif trace.timed_out:
        status = "diverged"
        msg = (f"time limit {time_limit_s:g}s reached during continuation in the top shear stress "
               f"(reached {trace.branch_end:.4g} x s_t, target {target:g})")
        extra["reason"] = "time_limit"
    else:
        status = "no_steady_state"
        msg = (f"the branch of steady solutions ends at a top shear stress of {trace.branch_end:.4g} x s_t "
               f"> target {target:g} x s_t ({trace.reason}); continued from {trace.start_scale:g} x s_t")
    return _failure(model, status, msg, t0, extra)


def _failure(model: EKTModel, status: str, msg: str, t0: float, extra: dict[str, Any]) -> SolveResult:
    return SolveResult(status, msg, ROUTE, model.to_dict(), {}, extra, time.perf_counter() - t0)


def _as_state(model: EKTModel, guess) -> BVPState | None:
    if guess is None:
        return None
    if isinstance(guess, BVPState):
        return guess
    if isinstance(guess, SolveResult):
        if not guess.profile or len(guess.profile.get("z", ())) < 3:
            return None
        return BVPState.from_profile(model, guess.profile)
    if isinstance(guess, dict):
        return BVPState.from_profile(model, guess)
    raise ValueError(f"guess must be a SolveResult, BVPState or profile dict; got {type(guess).__name__}")


# ---------------------------------------------------------------- top-shear variant
def with_top_shear_scale(model: EKTModel, sigma: float) -> EKTModel:
    """``model`` with the top shear stress s_t of eq. 37 multiplied by ``sigma`` (variant).

    Uses the model field ``top_shear_scale`` when `EKTModel` defines it; otherwise an
    `EKTModel` subclass carrying the field (same physics, same ``to_dict`` plus the field).
    """
    if not (0.0 < sigma <= 1000.0):
        raise ValueError(f"top_shear_scale must satisfy 0 < top_shear_scale <= 1000; got {sigma!r}")
    if "top_shear_scale" in {f.name for f in dataclasses.fields(model)}:
        return model.with_(top_shear_scale=float(sigma))
    kw = {f.name: getattr(model, f.name) for f in dataclasses.fields(model)}
    return _TopShearModel(**kw, top_shear_scale=float(sigma))


@dataclass(frozen=True)
class _TopShearModel(EKTModel):
    """EKTModel plus the variant factor on s_t (until `EKTModel` carries the field itself)."""

    top_shear_scale: float = 1.0

    def effects(self) -> list[str]:
        out = super().effects()
        if self.top_shear_scale != 1.0:
            out.insert(-1, f"top_shear_scale={self.top_shear_scale}")
        return out
