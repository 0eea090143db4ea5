"""Time-dependent relaxation route of EKT chute flow, discretised with FiPy (units d = ρ_p = g = 1).

Independent of the BVP route: it shares only `continuum.constitutive` (through
`EKTModel.functions`), the boundary-condition formulas of `continuum.boundary` and, for the
initial state, the algebraic profile of `continuum.algebraic`.

Formulation (unsteady, fully developed, spanwise averaged; eqs. 18–24 and 36–40 of the paper)
in the Lagrangian mass coordinate m ∈ [0, M], dm = ν dz (m = 0 at the base z_b, m = M at the
free surface h), which fixes the domain while h moves and makes the total mass exact:

- normal balance (quasi-static, eq. 18): ∂p/∂m = −cos θ, so p(m, t) = p_t(t) + (M − m) cos θ;
  ν follows per cell by inverting p = f1(ν) T (eq. 21) on (0, ν_c) — as T → 0, ν → ν_c;
- momentum (eq. 19): ∂u/∂t = sin θ + ∂s/∂m − 2(μ_w/l_y) p/ν, s = f2 T^½ u_z = f2 ν T^½ u_m (eq. 22);
- fluctuation energy (eq. 20): (3/2) ∂T/∂t = s u_m − Γ/ν − ∂Q/∂m − p ∂(1/ν)/∂t|_m, with
  Γ = f3 T^{3/2}/L (eq. 23), L from eq. 28 (`EKTModel.correlation_length`) and
  Q = −f4 T^½ T_z − f5 T^{3/2} ν_z (eq. 24). With ν = ν(p, T) and ∂p/∂m = −cos θ,
  Q = −ν T^½ (f4 − f5 f1/f1,ν) T_m + ν f5 T^½ cos θ/f1,ν (a diffusive and a drift part), and the
  compression work −p ∂(1/ν)/∂t = −f1²/(ν² f1,ν) ∂T/∂t acts as extra heat capacity
  C = 3/2 + f1²/(ν² f1,ν) (``compression=False`` drops it; it vanishes at steady state; the
  small contribution of ∂p_t/∂t is neglected).

Boundary conditions (the same formulas as the BVP route):

- top (ballistic layer, eqs. 36–38): s(M) = s_t and Q(M) = Q_t(T_t) (`boundary.top_shear`,
  `boundary.top_flux`); the pressure p_t closes eq. 36: ``top_pressure="nuT"`` (default) imposes
  ν_t T_t = 0.039 literally, so p_t = f1(ν_t) T_t with ν_t = 0.039/T_t; while T_t < 0.039/ν_top_cap
  (no dilute root) ν_t is capped and the step is flagged. ``top_pressure="dilute"`` (variant)
  takes p_t = 0.039 (the dilute-limit pressure, `boundary.top_pressure`).
- base (Richman, eqs. 39–40): Robin slip s_b = p_b u_b/(R(ν_b) T_b^½) (`boundary.slip_ratio`)
  and the flux Q_b of `boundary.base_flux`; or the measured u_b, Q_b (``base="measured"``).

FiPy discretisation on a uniform `Grid1D` in m: `TransientTerm` + `DiffusionTerm` with face
coefficients, `ImplicitSourceTerm` for the sinks (bulk dissipation, base slip friction and base
dissipation, so T stays positive), explicit sources for gravity, production, the drift flux and
the boundary fluxes. Boundary fluxes enter as sources on the boundary cells (FiPy's default
no-flux faces); boundary face values follow from half-cell relations (second order).
Backward Euler with Picard sweeps (coefficients lagged; the local energy source and the base
flux Newton-linearised, Patankar-style, where that stabilises; boundary face temperatures solved
as scalar equations each sweep) until the sweep correction is < ``sweep_frac`` of the step's
change; adaptive Δt (cut on failed sweeps, non-finite or negative T, or a relative change of T
above ``max_change``; grown when the sweeps converge fast). At steady state the lagged and current
coefficients coincide, so the steady solution does not depend on the sweep tolerance.

Verdicts (``SolveResult.status``):

- "ok": the relative rate of change of u, T, ν per unit time fell below ``tol``;
- "no_steady_state": *top_condition_unmet* (steady, but with ν_t capped: eq. 36 fails),
  *accelerating* (the exact column momentum balance
  M d⟨u⟩/dt = M sin θ + s_t − s_b − ∫2(μ_w/l_y) p/ν dm has not decayed over [t/2, t] for
  t ≥ ``t_accel`` while ⟨u⟩ grew;
  ``extra["acceleration"]``) or *arrested* (T collapses towards 0, ν → ν_c, shear → 0:
  ``extra["verdict"] = "arrested"``) — both with a short time series as evidence;
- "diverged": the numerics failed (Δt cut below ``dt_min``, or the wall-clock/time budget ran
  out before a verdict); ``extra["reason"]`` says which.

Findings (benchmarks/bench_fipy.py → benchmarks/results/fipy.json; validation/fipy_verdicts.py):

- The BVP route's verified steady state (e_n = 0.5, θ = 24°, top shear ×10) is a fixed point of
  this discretisation to second order: after a short relaxation the deviation in ν, u, T, h falls
  ×4 per grid doubling (|Δν| = 3·10⁻⁴ at 400 cells, 8·10⁻⁵ at 800).
- It is not an attractor: its top layer compacts (ν_t rises, T_t falls, p_t = f1(ν_t) T_t rises)
  with an e-folding time ≈ 0.2 (d/g)^½ (0.16–0.17 at 200 cells with Δt adaptive or ≤ 0.01,
  0.20 at 400); only the seed (the O(Δm²) mismatch) shrinks with refinement, delaying the
  departure by ≈ τ ln 4 per doubling as a linear instability must; without the compression
  work the e-folding time drops to 0.11 — and the column settles on a steady flow
  with T_t far below 0.039/ν_t, i.e. with eq. 36 violated ("top_condition_unmet").
- From the algebraic state no arrest was found at the paper's cases: the column relaxes
  (≈ 10³ (d/g)^½) to steady flows with a dense top (ν_t at the cap, or ≈ 0.5 with p_t = 0.039),
  or accelerates (e_n = 0.7, θ = 28°).

>>> r = solve(EKTModel(en=0.5, theta_deg=24.0), cells=10, t_max=0.05)
>>> r.route, r.extra["cells"], r.extra["verdict"], round(r.extra["mass"], 6)
('fipy', 10, 'undecided', 9.162979)
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from fipy import CellVariable, DiffusionTerm, FaceVariable, Grid1D, ImplicitSourceTerm, TransientTerm
from fipy.solvers import LinearLUSolver
from scipy.optimize import brentq

from . import algebraic, boundary
from . import constitutive as c
from .model import EKTModel
from .result import SolveResult

ROUTE = "fipy"
#: Temperature floor (in g d) that keeps ν < ν_c representable; reaching it is arrest evidence.
T_FLOOR = 1e-12
#: A shear rate below this (in (g/d)^½) is treated as this, so L = f0 u′/T^½ never vanishes.
SHEAR_FLOOR = 1e-12
#: Cap on ν_t when ν_t T_t = 0.039 has no dilute root (T_t < 0.039/cap): the dense-core edge.
#: A steady state reached with the cap active depends on it (measured, e_n = 0.5, θ = 24°, 50
#: cells: cap 0.45/0.5/0.55 → u_top = 7.80/7.60/7.05, h = 17.65/17.61/17.52), which is why such a
#: state is reported as "no_steady_state" (verdict "top_condition_unmet"), never as "ok".
NU_TOP_CAP = 0.5


# ---------------------------------------------------------------- pure helpers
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
        f1 = c.f1(nu, en, nu_c)
        g = np.log(f1) - ln_target
        above = g > 0
        hi = np.where(above, nu, hi)
        lo = np.where(above, lo, nu)
        step = g * f1 / c.f1_nu(nu, en, nu_c)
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


def transport(model: EKTModel, nu, T) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass-coordinate transport coefficients (Du, DT, drift) at (ν, T), from eqs. 22 and 24.

    s = Du u_m with Du = f2 ν T^½; Q = −DT T_m + drift with DT = ν T^½ (f4 − f5 f1/f1,ν) and
    drift = ν f5 T^½ cos θ/f1,ν (ν_m eliminated through p = f1 T and ∂p/∂m = −cos θ).
    """
    nu = np.asarray(nu, dtype=float)
    f = model.functions(nu)
    sq = np.sqrt(T)
    Du = f["f2"] * nu * sq
    DT = nu * sq * (f["f4"] - f["f5"] * f["f1"] / f["f1_nu"])
    drift = nu * f["f5"] * sq * math.cos(model.theta) / f["f1_nu"]
    return Du, DT, drift


def top_shear(model: EKTModel) -> float:
    """s_t of eq. 37 (`boundary.top_shear`), times the model's ``top_shear_scale`` if it has one.

    ``top_shear_scale`` is the BVP route's variant (s_t alone scaled, p_t and Q_t as printed);
    read by attribute so that both routes solve the same variant of the same model.
    """
    return boundary.top_shear(model) * float(getattr(model, "top_shear_scale", 1.0))


def heat_capacity(model: EKTModel, nu, compression: bool = True) -> np.ndarray:
    """C = 3/2 + f1²/(ν² f1,ν): the compression work −p ∂(1/ν)/∂t at fixed p as heat capacity."""
    nu = np.asarray(nu, dtype=float)
    if not compression:
        return np.full_like(nu, 1.5)
    f = model.functions(nu)
    return 1.5 + f["f1"] ** 2 / (nu**2 * f["f1_nu"])


def top_state(model: EKTModel, T_t: float, mode: str) -> tuple[float, float, bool]:
    """(p_t, ν_t, condition_met) at the free surface for top temperature ``T_t``.

    "nuT": ν_t T_t = 0.039 (eq. 36) so p_t = f1(ν_t) T_t; when 0.039/T_t ≥ `NU_TOP_CAP` the
    condition has no dilute root and ν_t is capped (flagged as not met).
    "dilute": p_t = 0.039 (dilute-limit pressure), ν_t from p_t = f1(ν_t) T_t.
    """
    c_t = boundary.top_pressure(model)
    if mode == "dilute":
        return c_t, float(invert_pressure(model, c_t, T_t)[0]), True
    nu_t = c_t / T_t
    met = nu_t < NU_TOP_CAP
    nu_t = min(nu_t, NU_TOP_CAP)
    return float(c.f1(nu_t, model.en, model.nu_c)) * T_t, nu_t, met


# ---------------------------------------------------------------- the discrete problem
@dataclass
class Column:
    """Discrete state on the mass grid: cell values of u and T and derived face quantities."""

    model: EKTModel
    cells: int
    top_mode: str
    compression: bool
    mesh: Any = field(init=False)
    guess: dict = field(init=False, default_factory=dict)
    dm: float = field(init=False)
    m_cell: np.ndarray = field(init=False)
    m_face: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        M = self.model.holdup
        self.dm = M / self.cells
        self.mesh = Grid1D(nx=self.cells, dx=self.dm)
        self.m_cell = (np.arange(self.cells) + 0.5) * self.dm
        self.m_face = np.arange(self.cells + 1) * self.dm

    # pressure is fixed by the weight above (quasi-static normal balance) once p_t is known
    def pressures(self, p_t: float) -> tuple[np.ndarray, np.ndarray]:
        M, ct = self.model.holdup, math.cos(self.model.theta)
        return p_t + (M - self.m_cell) * ct, p_t + (M - self.m_face) * ct


@dataclass
class Derived:
    """Everything the equations need at one iterate (all numpy arrays / floats)."""

    nu: np.ndarray
    nu_f: np.ndarray
    T_f: np.ndarray
    p: np.ndarray
    p_f: np.ndarray
    Du: np.ndarray
    DT: np.ndarray
    drift: np.ndarray
    C: np.ndarray
    u_m_f: np.ndarray
    s_f: np.ndarray
    u_f: np.ndarray
    Q_f: np.ndarray
    prod: np.ndarray
    k_diss: np.ndarray
    dS: np.ndarray
    dQb: float
    Kb_eff: float
    s_b: float
    u_b: float
    T_b: float
    Q_b: float
    T_t: float
    p_t: float
    top_met: bool


def base_state(col: Column, p_b: float, T_b: float, u0: float, Du_b: float | None = None,
               guess: float | None = None) -> tuple[float, float, float, float]:
    """(s_b, u_b, Q_b, K_eff) at the base for base temperature T_b and first-cell velocity u0.

    Richman (eq. 39): s_b = K u_b with K = p_b/(R(ν_b) T_b^½); through the half cell,
    s_b = Du_b (u0 − u_b)/(Δm/2), so s_b = K_eff u0 with K_eff = K/(1 + K Δm/(2 Du_b)).
    Q_b from eq. 40 (`boundary.base_flux`). Measured base: u_b and Q_b imposed.
    """
    model, dm = col.model, col.dm
    nu_b = float(invert_pressure(model, p_b, T_b, guess)[0])
    if Du_b is None:
        Du_b = float(c.f2(nu_b, model.en, model.nu_c)) * nu_b * math.sqrt(T_b)
    if model.base == "measured":
        K_eff = 2.0 * Du_b / dm
        u_b = float(model.u_b_measured)
        return K_eff * (u0 - u_b), u_b, float(model.Q_b_measured), K_eff
    K = p_b / (boundary.slip_ratio(model, nu_b) * math.sqrt(T_b))
    K_eff = K / (1.0 + K * dm / (2.0 * Du_b))
    s_b = K_eff * u0
    u_b = s_b / K
    # base_flux evaluates L_b ∝ s_b; keep it finite when s_b → 0 (arrest)
    s_eval = s_b if abs(s_b) > SHEAR_FLOOR else SHEAR_FLOOR
    return s_b, u_b, boundary.base_flux(model, nu_b, s_eval, u_b, T_b), K_eff


def local_source(model: EKTModel, p, T, u_m, guess=None) -> np.ndarray:
    """Net local energy source per unit mass, s u_m − Γ/ν, at pressure p, temperature T, shear u_m."""
    nu = invert_pressure(model, p, T, guess)
    f = model.functions(nu)
    prod = f["f2"] * nu * np.sqrt(T) * u_m**2
    L = model.correlation_length(nu, np.maximum(np.abs(nu * u_m), SHEAR_FLOOR), T)
    return prod - f["f3"] * T**1.5 / (L * nu)


#: Relative perturbation for the numerical derivatives of the source linearisation.
_DELTA = 1e-6


def derive(col: Column, u: np.ndarray, T: np.ndarray, T_b: float, T_t: float) -> Derived:
    """Coefficients, fluxes and boundary values at the iterate (u, T) with lagged T_b, T_t."""
    model = col.model
    dm = col.dm
    p_t, _, met = top_state(model, T_t, col.top_mode)
    p, p_f = col.pressures(p_t)
    nu = invert_pressure(model, p, T, col.guess.get("cell"))
    col.guess["cell"] = nu
    T_f = np.empty(col.cells + 1)
    T_f[1:-1] = 0.5 * (T[:-1] + T[1:])
    T_f[0], T_f[-1] = T_b, T_t
    nu_f = invert_pressure(model, p_f, T_f, col.guess.get("face"))
    col.guess["face"] = nu_f
    Du, DT, drift = transport(model, nu_f, T_f)
    C = heat_capacity(model, nu, col.compression)

    s_b, u_b, Q_b, Kb_eff = base_state(col, float(p_f[0]), T_b, float(u[0]), float(Du[0]), float(nu_f[0]))
    s_t = top_shear(model)
    u_m_f = np.empty(col.cells + 1)
    u_m_f[1:-1] = np.diff(u) / dm
    u_m_f[0], u_m_f[-1] = s_b / Du[0], s_t / Du[-1]
    s_f = Du * u_m_f
    u_f = np.empty(col.cells + 1)
    u_f[1:-1] = 0.5 * (u[:-1] + u[1:])
    u_f[0], u_f[-1] = u_b, u[-1] + s_t * dm / (2.0 * Du[-1])

    P_f = s_f * u_m_f  # s u_m: production per unit mass, on faces
    prod = 0.5 * (P_f[:-1] + P_f[1:])
    u_m = 0.5 * (u_m_f[:-1] + u_m_f[1:])
    u_z = np.maximum(np.abs(nu * u_m), SHEAR_FLOOR)
    L = model.correlation_length(nu, u_z, T)
    fc = model.functions(nu)
    k_diss = fc["f3"] * np.sqrt(T) / (L * nu)  # Γ/ν = k_diss T

    # Newton-type (Patankar) linearisation data: dS/dT of the local source and dQ_b/dT_0;
    # only the rate of convergence of the sweeps depends on them, not the converged solution
    dS = (local_source(model, p, T * (1 + _DELTA), u_m, nu) - local_source(model, p, T, u_m, nu)) / (_DELTA * T)
    if model.base == "richman":
        Q_b2 = base_state(col, float(p_f[0]), T_b * (1 + _DELTA), float(u[0]), guess=float(nu_f[0]))[2]
        Q_b1 = base_state(col, float(p_f[0]), T_b, float(u[0]), guess=float(nu_f[0]))[2]
        dQb = (Q_b2 - Q_b1) / (_DELTA * T[0])  # dT_b/dT_0 ≈ T_b/T_0 (fixed extrapolation ratio)
    else:
        dQb = 0.0
    Q_t = boundary.top_flux(model, T_t)
    Q_f = np.empty(col.cells + 1)
    Q_f[1:-1] = -DT[1:-1] * np.diff(T) / dm + drift[1:-1]
    Q_f[0], Q_f[-1] = Q_b, Q_t
    return Derived(nu, nu_f, T_f, p, p_f, Du, DT, drift, C, u_m_f, s_f, u_f, Q_f, prod, k_diss,
                   dS, dQb, Kb_eff, s_b, u_b, T_b, Q_b, T_t, p_t, met)


def _face_transport(model: EKTModel, p_f: float, T_f: float, guess: float | None = None) -> tuple[float, float, float]:
    """(Du, DT, drift) at one face of pressure p_f and temperature T_f (see `derive`)."""
    Du, DT, drift = transport(model, invert_pressure(model, p_f, T_f, guess), T_f)
    return float(Du[0]), float(DT[0]), float(drift[0])


def _half_cell_root(fun, T_cell: float, T_prev: float | None = None) -> float:
    """Root T_f of the scalar half-cell relation ``fun``: secant from the previous face value,
    falling back to a bracketed search near the cell value."""
    x0 = T_prev if (T_prev is not None and 0.25 * T_cell < T_prev < 4.0 * T_cell) else T_cell
    try:
        x1 = x0 * (1 + 1e-4)
        g0, g1 = fun(x0), fun(x1)
        for _ in range(12):
            if g1 == g0:
                break
            x2 = x1 - g1 * (x1 - x0) / (g1 - g0)
            if not (0.25 * T_cell < x2 < 4.0 * T_cell):
                break
            x0, g0, x1 = x1, g1, x2
            g1 = fun(x1)
            if abs(x1 - x0) < 1e-13 * T_cell:
                return float(x1)
        lo, hi = 0.25 * T_cell, 4.0 * T_cell
        g_lo, g_hi = fun(lo), fun(hi)
        if g_lo * g_hi < 0:
            return float(brentq(fun, lo, hi, xtol=1e-13 * T_cell, rtol=1e-12, maxiter=100))
    except (ValueError, ZeroDivisionError, FloatingPointError):
        pass
    # no root in the bracket: the steepest admissible face value on the flux's side
    return 0.25 * T_cell if fun(T_cell) > 0 else 4.0 * T_cell


def boundary_temperatures(col: Column, d: "Derived", u: np.ndarray, T: np.ndarray) -> tuple[float, float]:
    """T_b, T_t from the half-cell flux relations Q = −DT T_m + drift at the two boundary faces.

    Each is solved as a scalar equation in the face temperature (Q_b, Q_t and the transport
    coefficients depend on it); pressures and the first-cell velocity are taken from ``d``.
    """
    model, dm = col.model, col.dm
    T0, TN = max(float(T[0]), T_FLOOR), max(float(T[-1]), T_FLOOR)
    M, ct = model.holdup, math.cos(model.theta)

    def g_top(Tt: float) -> float:
        p_t = top_state(model, Tt, col.top_mode)[0]
        _, DT, drift = _face_transport(model, p_t, Tt, float(d.nu_f[-1]))
        return Tt - TN + (boundary.top_flux(model, Tt) - drift) * dm / (2.0 * DT)

    T_t = _half_cell_root(g_top, TN, d.T_t)
    p_b = top_state(model, T_t, col.top_mode)[0] + M * ct

    def g_base(Tb: float) -> float:
        Du, DT, drift = _face_transport(model, p_b, Tb, float(d.nu_f[0]))
        Q_b = base_state(col, p_b, Tb, float(u[0]), Du, float(d.nu_f[0]))[2]
        return Tb - T0 - (Q_b - drift) * dm / (2.0 * DT)

    T_b = _half_cell_root(g_base, T0, d.T_b)
    return max(T_b, T_FLOOR), max(T_t, T_FLOOR)


class Equations:
    """The two FiPy equations with coefficient variables updated in place per sweep."""

    def __init__(self, col: Column) -> None:
        mesh = col.mesh
        n = col.cells
        self.col = col
        self.u = CellVariable(mesh=mesh, name="u", value=0.0, hasOld=True)
        self.T = CellVariable(mesh=mesh, name="T", value=1.0, hasOld=True)
        self.Du = FaceVariable(mesh=mesh, value=1.0)
        self.DT = FaceVariable(mesh=mesh, value=1.0)
        self.C = CellVariable(mesh=mesh, value=1.5)
        self.Su = CellVariable(mesh=mesh, value=0.0)
        self.Ku = CellVariable(mesh=mesh, value=0.0)
        self.ST = CellVariable(mesh=mesh, value=0.0)
        self.KT = CellVariable(mesh=mesh, value=0.0)
        self.mask0 = np.zeros(n)
        self.mask0[0] = 1.0
        self.maskN = np.zeros(n)
        self.maskN[-1] = 1.0
        # ∂u/∂t = ∂(Du ∂u/∂m)/∂m + sources − (base slip friction, implicit)
        self.eq_u = (TransientTerm(coeff=1.0, var=self.u)
                     == DiffusionTerm(coeff=self.Du, var=self.u) + self.Su + ImplicitSourceTerm(coeff=self.Ku, var=self.u))
        # C ∂T/∂t = ∂(DT ∂T/∂m)/∂m + sources − (dissipation, linearised and implicit)
        self.eq_T = (TransientTerm(coeff=self.C, var=self.T)
                     == DiffusionTerm(coeff=self.DT, var=self.T) + self.ST + ImplicitSourceTerm(coeff=self.KT, var=self.T))
        # FiPy's default tolerance (1e-5 of |b|) would skip the solve once the residual is small,
        # stalling the Picard sweeps; the LU solve is exact, so ask for round-off
        self.solver = LinearLUSolver(tolerance=1e-13, criterion="RHS")

    def load(self, d: Derived) -> None:
        """Set coefficients and sources of both equations from a `Derived` iterate."""
        col, model = self.col, self.col.model
        dm, th = col.dm, model.theta
        self.Du.setValue(d.Du)
        self.DT.setValue(d.DT)
        self.C.setValue(d.C)
        Su = math.sin(th) - model.wall_coeff * d.p / d.nu + self.maskN * top_shear(model) / dm
        Ku = -self.mask0 * d.Kb_eff / dm
        if model.base == "measured":
            Su = Su + self.mask0 * d.Kb_eff * float(model.u_b_measured) / dm
        self.Su.setValue(Su)
        self.Ku.setValue(Ku)
        drift_int = d.drift.copy()
        drift_int[0] = drift_int[-1] = 0.0  # boundary faces carry the imposed Q_b, Q_t instead
        T0 = max(float(self.T.value[0]), T_FLOOR)
        Tc = np.maximum(self.T.value, T_FLOOR)
        # local source S = prod − k T: implicit part where dS/dT < 0 (Newton), else the sink only
        S = d.prod - d.k_diss * Tc
        newton = d.dS < 0
        KT = np.where(newton, d.dS, -d.k_diss)
        ST_loc = np.where(newton, S - d.dS * Tc, d.prod)
        # base flux Q_b(T_0), linearised the same way
        if d.dQb < 0:
            KT_b, ST_b = d.dQb / dm, (d.Q_b - d.dQb * T0) / dm
        else:
            KT_b, ST_b = 0.0, d.Q_b / dm
        ST = -np.diff(drift_int) / dm + ST_loc + self.mask0 * ST_b - self.maskN * d.Q_f[-1] / dm
        self.ST.setValue(ST)
        self.KT.setValue(KT + self.mask0 * KT_b)

    def sweep(self, dt: float) -> float:
        r1 = self.eq_u.sweep(dt=dt, solver=self.solver)
        r2 = self.eq_T.sweep(dt=dt, solver=self.solver)
        return float(max(r1, r2))


# ---------------------------------------------------------------- initial state
def _initial_state(col: Column, initial) -> tuple[np.ndarray, np.ndarray, str]:
    """Cell values (u, T) from the algebraic route (default) or a given profile (z, nu, u, T)."""
    model = col.model
    if initial is None or (isinstance(initial, str) and initial == "algebraic"):
        res = algebraic.solve(model)
        if res.ok:
            prof, src = res.profile, "algebraic"
        else:  # steeper than the algebraic existence limit: a dense uniform guess
            prof, src = algebraic.profile(model, 0.55), "algebraic_profile(nu=0.55)"
    elif isinstance(initial, SolveResult):
        prof, src = initial.profile, f"result({initial.route})"
    elif isinstance(initial, dict):
        prof, src = initial, "profile"
    else:
        raise ValueError("initial must be None/'algebraic', a SolveResult or a profile dict with z, nu, u, T")
    for k in ("z", "nu", "u", "T"):
        if k not in prof or len(prof[k]) < 2:
            raise ValueError(f"initial profile needs a column {k!r} with >= 2 points")
    z, nu = np.asarray(prof["z"], float), np.asarray(prof["nu"], float)
    # mass coordinate of the given profile, rescaled onto [0, M] (it may hold a slightly different M)
    m = np.concatenate([[0.0], np.cumsum(0.5 * (nu[1:] + nu[:-1]) * np.diff(z))])
    m *= model.holdup / m[-1]
    u = np.interp(col.m_cell, m, np.asarray(prof["u"], float))
    T = np.interp(col.m_cell, m, np.asarray(prof["T"], float))
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(T))):
        raise ValueError("initial profile must be finite")
    return u, np.maximum(T, 1e-6), src


# ---------------------------------------------------------------- time stepping
@dataclass
class Run:
    """Outcome of `relax`: final state and diagnostics (used by `solve`, tests and benchmarks)."""

    col: Column
    u: np.ndarray
    T: np.ndarray
    d: Derived
    t: float
    steps: int
    rejected: int
    status: str
    verdict: str
    reason: str
    rate: float
    residual: float
    acceleration: float
    series: dict[str, list]
    initial: str
    wall_s: float
    sweeps: int = 0


def acceleration(col: Column, d: Derived) -> float:
    """d⟨u⟩/dt from the exact column momentum balance: (M sin θ + s_t − s_b − ∫2(μ_w/l_y) p/ν dm)/M."""
    model = col.model
    M = model.holdup
    wall = model.wall_coeff * float(np.sum(d.p / d.nu)) * col.dm
    return (M * math.sin(model.theta) + top_shear(model) - d.s_b - wall) / M


def relax(
    model: EKTModel,
    cells: int = 200,
    tol: float = 1e-6,
    t_max: float = 2.0e4,
    time_limit_s: float = 120.0,
    initial=None,
    top_pressure: Literal["nuT", "dilute"] = "nuT",
    compression: bool = True,
    dt0: float = 1e-3,
    dt_max: float = 1e4,
    dt_min: float = 1e-9,
    max_sweeps: int = 30,
    sweep_tol: float = 1e-12,
    sweep_frac: float = 0.05,
    max_change: float = 0.25,
    t_accel: float = 200.0,
    accel_ratio: float = 0.98,
    T_arrest: float = 1e-6,
    arrest_frac: float = 1e-2,
) -> Run:
    """Integrate the transient EKT column from ``initial`` until a verdict (see module docstring).

    Per step: Picard sweeps (both FiPy equations solved per sweep) until the sweep correction of
    u and of T is below ``sweep_frac`` times that field's change over the step (or ``sweep_tol``);
    the step is rejected and Δt halved if the sweeps fail within ``max_sweeps``, a value is
    non-finite, or T changes by more than ``max_change`` (relative) in a cell; below ``dt_min`` the
    run is "diverged". Arrest: max T < ``T_arrest`` or ⟨u⟩ < ``arrest_frac`` × its peak while
    decelerating. Acceleration: see the module docstring (``t_accel``, ``accel_ratio``).
    """
    t_start = time.perf_counter()
    col = Column(model, cells, top_pressure, compression)
    eqs = Equations(col)
    u, T, src = _initial_state(col, initial)
    T_b, T_t = float(T[0]), float(T[-1])
    d = derive(col, u, T, T_b, T_t)
    T_b, T_t = boundary_temperatures(col, d, u, T)
    eqs.u.setValue(u)
    eqs.T.setValue(T)
    eqs.u.updateOld()
    eqs.T.updateOld()
    t, dt, steps, rejected = 0.0, dt0, 0, 0
    rate, residual = math.inf, math.inf
    total_sweeps = 0
    last_nsw = [0]
    series: dict[str, list] = {k: [] for k in ("t", "dt", "sweeps", "mean_u", "max_T", "min_T", "max_nu", "h", "nu_t", "T_t", "acceleration", "top_met")}

    def record(d: Derived, t: float) -> None:
        series["t"].append(t)
        series["dt"].append(dt)
        series["sweeps"].append(last_nsw[0])
        series["mean_u"].append(float(np.mean(eqs.u.value)))
        series["max_T"].append(float(np.max(eqs.T.value)))
        series["min_T"].append(float(np.min(eqs.T.value)))
        series["max_nu"].append(float(np.max(d.nu)))
        series["h"].append(model.z_b + float(np.sum(col.dm / d.nu)))
        series["nu_t"].append(float(d.nu_f[-1]))
        series["T_t"].append(float(d.T_t))
        series["acceleration"].append(acceleration(col, d))
        series["top_met"].append(bool(d.top_met))

    record(d, t)
    status, verdict, reason = "diverged", "", ""
    while True:
        wall = time.perf_counter() - t_start
        if wall > time_limit_s or t >= t_max:
            reason = (f"budget exhausted (t = {t:.4g} of t_max = {t_max:g}, wall {wall:.1f} s of "
                      f"{time_limit_s:g} s) before a verdict; last relative rate {rate:.3g}")
            verdict = "undecided"
            break
        u_old, T_old, nu_old = eqs.u.value.copy(), eqs.T.value.copy(), d.nu.copy()
        Tb_old, Tt_old = T_b, T_t
        ok, nsw, why = False, 0, ""
        for nsw in range(1, max_sweeps + 1):
            u_prev, T_prev = eqs.u.value.copy(), eqs.T.value.copy()
            try:
                d = derive(col, u_prev, np.maximum(T_prev, T_FLOOR), T_b, T_t)
            except (ValueError, FloatingPointError, ZeroDivisionError) as exc:
                why = f"coefficients failed: {exc}"
                break
            eqs.load(d)
            residual = eqs.sweep(dt)
            un, Tn = eqs.u.value, eqs.T.value
            if not (np.all(np.isfinite(un)) and np.all(np.isfinite(Tn))):
                why = "non-finite values"
                break
            if np.any(Tn <= 0.0):
                # T must stay positive; a tiny negative value at an arrested cell is floored
                if np.min(Tn) < -1e-3 * np.max(T_old):
                    why = "negative temperature"
                    break
                eqs.T.setValue(np.maximum(Tn, T_FLOOR))
                Tn = eqs.T.value
            T_b, T_t = boundary_temperatures(col, d, un, Tn)
            du = np.max(np.abs(un - u_prev)) / max(np.max(np.abs(un)), 1e-3)
            dT = np.max(np.abs(Tn - T_prev)) / np.max(Tn)
            # converged when the sweep correction is a small fraction of the change over the step:
            # the lagged-coefficient error then stays below the (first-order) time error, and at
            # steady state lagged = current, so the steady solution is exact whatever the sweeps
            du_step = np.max(np.abs(un - u_old)) / max(np.max(np.abs(un)), 1e-3)
            dT_step = np.max(np.abs(Tn - T_old)) / np.max(Tn)
            if du <= max(sweep_tol, sweep_frac * du_step) and dT <= max(sweep_tol, sweep_frac * dT_step):
                ok = True
                break
        if ok:
            change = np.max(np.abs(eqs.T.value - T_old) / (T_old + 1e-2 * np.max(T_old)))
            if change > max_change:
                ok, why = False, f"T change {change:.2f} > {max_change}"
        if not ok:
            rejected += 1
            eqs.u.setValue(u_old)
            eqs.T.setValue(T_old)
            T_b, T_t = Tb_old, Tt_old
            dt *= 0.5
            if dt < dt_min:
                reason = f"time step cut below dt_min = {dt_min:g} at t = {t:.4g} ({why or 'sweeps did not converge'})"
                verdict = "numerical_failure"
                break
            continue
        # accepted
        total_sweeps += nsw
        last_nsw[0] = nsw
        t += dt
        steps += 1
        d = derive(col, eqs.u.value, eqs.T.value, T_b, T_t)
        un, Tn = eqs.u.value, eqs.T.value
        rate = max(
            np.max(np.abs(un - u_old)) / max(np.max(np.abs(un)), 1e-3),
            np.max(np.abs(Tn - T_old)) / np.max(Tn),
            np.max(np.abs(d.nu - nu_old)) / np.max(d.nu),
        ) / dt
        eqs.u.updateOld()
        eqs.T.updateOld()
        record(d, t)
        if rate < tol:
            status, verdict, reason = "ok", "steady", f"relative rate {rate:.3g} < tol {tol:g} at t = {t:.4g}"
            break
        a_now = series["acceleration"][-1]
        u_peak = max(series["mean_u"])
        if np.max(Tn) < T_arrest or (a_now < 0 and np.mean(un) < arrest_frac * u_peak):
            status, verdict = "no_steady_state", "arrested"
            reason = (f"arrested: mean u = {np.mean(un):.4g} (peak {u_peak:.4g}) decelerating at d<u>/dt = "
                      f"{a_now:.4g} at t = {t:.4g} (stops by t ~ {t + np.mean(un) / max(-a_now, 1e-300):.4g}); "
                      f"max T = {np.max(Tn):.3g}, max nu = {np.max(d.nu):.6f} (nu_c = {model.nu_c})")
            break
        if t >= t_accel:
            a_now = series["acceleration"][-1]
            ts = np.asarray(series["t"])
            a_half = float(np.interp(t / 2, ts, series["acceleration"]))
            u_half = float(np.interp(t / 2, ts, series["mean_u"]))
            # a steady approach has a decaying d<u>/dt; accelerating means it has not decayed over
            # [t/2, t] (2 % slack for the step-to-step noise) while the column gained speed
            if a_now > 1e-3 * math.sin(model.theta) and a_now >= accel_ratio * a_half and np.mean(un) > u_half:
                status, verdict = "no_steady_state", "accelerating"
                reason = (f"accelerating: d<u>/dt = {a_now:.4g} at t = {t:.4g} (was {a_half:.4g} at t/2), "
                          f"mean u {u_half:.4g} -> {np.mean(un):.4g}")
                break
        # Δt control by the work of the sweeps (their contraction worsens with Δt)
        if nsw <= 5:
            dt = min(dt * 1.6, dt_max)
        elif nsw <= 10:
            dt = min(dt * 1.2, dt_max)
        elif nsw > 18:
            dt *= 0.7
    return Run(col, eqs.u.value.copy(), eqs.T.value.copy(), d, t, steps, rejected, status, verdict, reason,
               float(rate), float(residual), acceleration(col, d), series, src, time.perf_counter() - t_start, total_sweeps)


def classify(run: Run) -> tuple[str, str, str]:
    """(status, verdict, reason) of a run; a steady state that violates eq. 36 is not "ok".

    While T_t < 0.039/`NU_TOP_CAP` the top condition ν_t T_t = 0.039 has no dilute root and ν_t
    is capped; a steady state reached that way solves a different (capped) problem, so it is
    reported as "no_steady_state" with verdict "top_condition_unmet".
    """
    model = run.col.model
    if run.status == "ok" and not run.d.top_met:
        c_t = boundary.top_pressure(model)
        reason = (f"relaxed to a steady flow whose top temperature T_t = {run.d.T_t:.4g} admits no dilute root of "
                  f"nu_t T_t = {c_t:.4g} (needs T_t > {c_t / NU_TOP_CAP:.4g}; nu_t capped at {NU_TOP_CAP}): "
                  f"the printed top condition (eq. 36) cannot be met; " + run.reason)
        return "no_steady_state", "top_condition_unmet", reason
    return run.status, run.verdict, run.reason


def profile(run: Run) -> dict[str, np.ndarray]:
    """Face profiles z, ν, s, u, Q, T, p from base (z_b) to free surface (h); h = z_b + Σ Δm/ν."""
    col, d = run.col, run.d
    z = col.model.z_b + np.concatenate([[0.0], np.cumsum(col.dm / d.nu)])
    return {"z": z, "nu": d.nu_f, "s": d.s_f, "u": d.u_f, "Q": d.Q_f, "T": d.T_f, "p": d.p_f}


def _thin(series: dict[str, list], n: int = 25) -> dict[str, list]:
    """At most ``n`` roughly log-spaced samples of the time series (always the last one)."""
    k = len(series["t"])
    idx = np.unique(np.concatenate([np.geomspace(1, k, n).astype(int) - 1, [k - 1]]))
    return {key: [series[key][i] for i in idx] for key in series}


def solve(
    model: EKTModel,
    cells: int = 200,
    tol: float = 1e-6,
    t_max: float = 2.0e4,
    time_limit_s: float = 120.0,
    initial=None,
    top_pressure: Literal["nuT", "dilute"] = "nuT",
    compression: bool = True,
    guess: SolveResult | None = None,
    **options: Any,
) -> SolveResult:
    """Relaxation route: integrate the transient EKT column to a verdict; see the module docstring.

    ``extra`` holds t_final, steps, rejected, cells, residual, rate, acceleration, verdict,
    reason, mass (Σ ν Δz, exact in the mass coordinate), energy balance terms, Q_b, Q_t,
    top_condition_met, initial, and a short time series of mean u / max T / max ν / h.

    ``guess`` (a neighbour's result, e.g. from a θ-continuation) is used as the initial state
    when ``initial`` is not given and it carries a profile.
    """
    if not (isinstance(cells, (int, np.integer)) and 4 <= cells <= 20000):
        raise ValueError(f"cells must be an integer with 4 <= cells <= 20000; got {cells!r}")
    if not (0.0 < tol < 1.0):
        raise ValueError(f"tol (steady relative rate per unit time) must satisfy 0 < tol < 1; got {tol!r}")
    if not (t_max > 0 and time_limit_s > 0):
        raise ValueError("t_max and time_limit_s must be > 0")
    if top_pressure not in ("nuT", "dilute"):
        raise ValueError(f"top_pressure must be 'nuT' or 'dilute'; got {top_pressure!r}")
    if initial is None and guess is not None and len(guess.profile.get("z", ())) >= 2:
        initial = guess
    t0 = time.perf_counter()
    try:
        run = relax(model, cells=int(cells), tol=tol, t_max=t_max, time_limit_s=time_limit_s, initial=initial,
                    top_pressure=top_pressure, compression=compression, **options)
    except (ArithmeticError, np.linalg.LinAlgError, RuntimeError) as exc:  # numerics, never a traceback
        return SolveResult("diverged", f"numerical_failure: {type(exc).__name__}: {exc}", ROUTE, model.to_dict(),
                           {}, {"cells": int(cells), "t_final": None, "steps": None, "residual": None,
                                "verdict": "numerical_failure", "reason": str(exc)},
                           time.perf_counter() - t0)
    prof = profile(run)
    finite = all(np.all(np.isfinite(v)) for v in prof.values())
    status, verdict, reason = classify(run)
    if status == "ok" and not finite:
        status, reason = "diverged", "steady criterion met but the profile is not finite"
    bal = energy_balance(run)
    extra = {
        "t_final": run.t, "steps": run.steps, "rejected": run.rejected, "cells": run.col.cells,
        "residual": run.residual, "rate": run.rate, "acceleration": run.acceleration,
        "verdict": verdict, "reason": reason, "initial": run.initial,
        "top_pressure": top_pressure, "compression": compression,
        "mass": float(np.sum(run.d.nu * np.diff(prof["z"]))), "Q_b": run.d.Q_b, "Q_t": float(run.d.Q_f[-1]),
        "top_condition_met": bool(run.d.top_met), "energy_balance": bal,
        "momentum_check": momentum_check(run),
    }
    if status != "ok":
        extra["series"] = _thin(run.series)
        extra["nu_t_T_t"] = float(run.d.nu_f[-1] * run.d.T_t)
    msg = f"{verdict}: {reason}"
    return SolveResult(status, msg, ROUTE, model.to_dict(), prof if (finite or status == "ok") else {}, extra,
                       time.perf_counter() - t0)


def momentum_check(run: Run) -> float | None:
    """|Δ⟨u⟩/Δt − a|/max(|a|, 10⁻³ sin θ) over the last step: the discrete column momentum budget, closing to the
    sweep tolerance when the numerics are sound (evidence that an acceleration or an arrest is
    the physics of the equations, not an artefact). None before two accepted steps."""
    s = run.series
    if len(s["t"]) < 2 or s["t"][-1] <= s["t"][-2]:
        return None
    a_fd = (s["mean_u"][-1] - s["mean_u"][-2]) / (s["t"][-1] - s["t"][-2])
    a = s["acceleration"][-1]
    return float(abs(a_fd - a) / max(abs(a), 1e-3 * math.sin(run.col.model.theta)))


def energy_balance(run: Run) -> dict[str, float]:
    """Discrete column energy budget ∫(s u′ − Γ) dz vs Q_t − Q_b (equal at steady state, eq. 20)."""
    d, dm = run.d, run.col.dm
    prod = float(np.sum(d.prod) * dm)
    diss = float(np.sum(d.k_diss * run.T) * dm)
    return {"production": prod, "dissipation": diss, "net": prod - diss, "Q_t_minus_Q_b": float(d.Q_f[-1] - d.Q_b)}
