"""Every steady state the BVP can verify for one model: a top-down scan beside the route's answer.

Units d = ρ_p = g = 1 (z in d, u in (gd)^½, T in gd, s and p in ρ_p g d, Q in ρ_p (gd)^{3/2}).

Steady EKT chute flow can have more than one solution for one set of parameters, and
`continuum.bvp.solve` stops at the first start that converges. This module looks for the
others, by a route that does not depend on a guess of the interior:

1. **Top-down shots.** The top conditions (eqs. 36–38, `continuum.boundary`) leave one free
   parameter, ν_t: T_t, s_t and Q_t follow from it. For each ν_t, eqs. 30–35 are integrated
   downward from the free surface (u_t = 0) until the hold-up M is spent (m = 0), which fixes
   the thickness h − z_b. The slip condition (eq. 39) then fixes u's additive constant, and one
   condition remains: the base energy flux (eq. 40). Its scaled residual r(ν_t)
   (`boundary.base_residuals`) vanishes exactly at the steady states.
2. **Brackets.** The downward integration is exponentially sensitive: near a state, r changes
   sign over a range of ν_t as small as 1e-7 relative. The scan evaluates r on a grid in ln ν_t
   and bisects every sign change; a shot that has not spent the hold-up when T exceeds
   `T_RUNAWAY` or the depth `DEPTH_MAX` (the flow dilutes into a gas, ν → 0, T → ∞) counts as
   r = +∞, since r grows without bound as the base becomes dilute; one that packs (ν → ν_c) or
   freezes (T → 0) before spending it counts as r = −∞, the side of the denser, colder states
   (at e_n = 0.7, 30° the state with ν_t = 0.334 lies between packing and runaway shots).
3. **Polish and verify.** The shot at each bracket's end is handed to collocation
   (`bvp_system.solve_raw`) and judged by `bvp.result_from_state`, which runs the independent
   checks; only verified states are reported. States whose h agree to `SAME_H_REL` are one.

A state is found when its bracket is at least one grid step wide in ln ν_t; narrower
features can be missed (``n_scan`` refines the grid). The scan is a search, not a proof of
uniqueness: ``unique`` says "one state found", and the result says how it searched.

>>> from continuum.model import EKTModel
>>> m = EKTModel(en=0.7, theta_deg=29.0)              # the printed top of eq. 36
>>> shot = top_down_shot(m, 0.0068801)                # ν_t just below the dilute state's
>>> shot.depth > 60.0, shot.residual > 0            # deep, with a very dilute base: r > 0
(True, True)
>>> top_down_shot(m, 0.0068802).residual < 0          # 1e-7 further: a dense base, r < 0
True
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from . import boundary
from .bvp import result_from_state, solve as bvp_solve, STEP_MAX_NODES, STEP_TOL
from .bvp_system import BVPState, Budget, derivatives, solve_raw
from .model import EKTModel
from .result import SolveResult

__all__ = ["Shot", "StatesResult", "top_down_shot", "scan", "polish", "scan_states", "find_states", "DEPTH_MAX", "SAME_H_REL"]

#: Depth (d) below the free surface at which a shot that has not spent the hold-up is called a
#: dilute runaway (r = +∞): 10× the thickest verified state of the paper's parameter range.
DEPTH_MAX = 600.0
#: Temperature (g d) at which a shot still holding mass is called a dilute runaway (r = +∞):
#: 250× the hottest verified base of the committed existence maps (T_b = 396 g d, θ = 34°).
T_RUNAWAY = 1e5
#: Relative tolerances of the downward integration: the shots only bracket, collocation polishes.
SHOT_RTOL, SHOT_ATOL = 1e-8, 1e-10
#: Two verified states are one when their h agree to this relative precision (10³ × the
#: collocation tolerance's effect on h, measured: repeat polishes agree to 1e-8).
SAME_H_REL = 1e-5
#: Bisection steps per bracket: the widest bracket (one grid step, ~5 % in ν_t) shrinks to
#: 5e-2 · 2^-40 ≈ 5e-14 relative, below the 1e-7 widths observed.
BISECT_STEPS = 40
#: Default grid of the scan: points in ln ν_t between `NU_T_MIN` and ν_c − `NU_T_GAP`.
N_SCAN, NU_T_MIN, NU_T_GAP = 240, 1e-4, 1e-3


@dataclass
class Shot:
    """One downward integration from the free surface at ``nu_t``.

    ``depth`` is h − z_b when the hold-up was spent (None for a dilute runaway or a stopped
    integration); ``residual`` is the scaled base flux residual (+∞ for a runaway, NaN when the
    integration stopped for another reason, named in ``stopped``; −∞ when it packed or froze).
    """

    nu_t: float
    depth: float | None
    residual: float
    stopped: str
    sol: Any = field(default=None, repr=False)

    @property
    def reached(self) -> bool:
        return self.depth is not None

    @property
    def sign(self) -> int:
        """+1, −1, or 0 for a shot without a residual."""
        if math.isnan(self.residual):
            return 0
        return 1 if self.residual > 0 else -1

    def state(self, model: EKTModel, n: int = 400) -> BVPState:
        """The shot as a BVP state on [z_b, h] (u shifted so the slip condition holds)."""
        nu_c = model.nu_c
        x = np.linspace(0.0, self.depth, n)[::-1]  # depth, from the base up
        Y = self.sol.sol(x)
        nu = nu_c / (1.0 + np.exp(-Y[0]))
        T = np.exp(Y[4])
        u_b = boundary.base_slip(model, float(nu[0]), float(Y[1][0]), float(T[0]))
        prof = {"z": model.z_b + self.depth - x, "nu": nu, "s": Y[1], "u": Y[2] - Y[2][0] + u_b,
                "Q": Y[3], "T": T}
        return BVPState.from_profile(model, prof)


def top_down_shot(model: EKTModel, nu_t: float, depth_max: float = DEPTH_MAX) -> Shot:
    """Integrate eqs. 30–35 down from a free surface at ν_t that meets the model's top conditions."""
    if not (0.0 < nu_t < model.nu_c):
        raise ValueError(f"nu_t must satisfy 0 < nu_t < nu_c = {model.nu_c:g}; got {nu_t!r}")
    nu_c, M = model.nu_c, model.holdup
    P_t = boundary.top_pressure_target(model)
    T_t = boundary.top_temperature(model, nu_t)
    s_t, Q_t = boundary.top_shear(model, P_t), boundary.top_flux(model, P_t, T_t)

    def rhs(_x, y):
        nu = nu_c / (1.0 + math.exp(-min(max(y[0], -700.0), 700.0)))
        T = math.exp(min(max(y[4], -40.0), 20.0))
        d = derivatives(model, np.array([nu]), np.array([max(y[1], boundary.S_FLOOR)]), np.array([y[3]]),
                        np.array([T]))
        da = d["nu"][0] * nu_c / (nu * (nu_c - nu))
        return [-da, -d["s"][0], -d["u"][0], -d["Q"][0], -d["T"][0] / T, -d["m"][0]]

    def spent(_x, y):
        return y[5]

    def cold(_x, y):  # T below e^-25 ≈ 1e-11 g d: the flow arrests
        return y[4] + 25.0

    def packed(_x, y):  # ν within ν_c e^-18 of ν_c
        return y[0] - 18.0

    def gas(_x, y):  # a runaway into a hot gas, long before DEPTH_MAX
        return y[4] - math.log(T_RUNAWAY)

    for ev in (spent, cold, packed, gas):
        ev.terminal = True
    spent.direction = -1
    gas.direction = 1
    y0 = [math.log(nu_t / (nu_c - nu_t)), s_t, 0.0, Q_t, math.log(T_t), M]
    with np.errstate(all="ignore"):
        try:
            sol = solve_ivp(rhs, (0.0, depth_max), y0, method="LSODA", events=(spent, cold, packed, gas),
                            rtol=SHOT_RTOL, atol=SHOT_ATOL, dense_output=True)
        except (ValueError, ArithmeticError) as exc:
            return Shot(nu_t, None, math.nan, f"integration failed: {type(exc).__name__}: {exc}")
    if sol.t_events[0].size:
        yb = sol.y_events[0][0]
        nu_b = nu_c / (1.0 + math.exp(-yb[0]))
        T_b, s_b, Q_b = math.exp(yb[4]), float(yb[1]), float(yb[3])
        u_b = boundary.base_slip(model, nu_b, s_b, T_b)
        r = boundary.base_residuals(model, nu_b, s_b, u_b, Q_b, T_b)[1]
        return Shot(nu_t, float(sol.t_events[0][0]), float(r), "hold-up spent", sol)
    if sol.t_events[1].size:
        return Shot(nu_t, None, -math.inf, "T -> 0 before the hold-up was spent", sol)
    if sol.t_events[2].size:
        return Shot(nu_t, None, -math.inf, "nu -> nu_c before the hold-up was spent", sol)
    if sol.t_events[3].size:
        return Shot(nu_t, None, math.inf, f"dilute runaway: T > {T_RUNAWAY:g} g d with hold-up left")
    if sol.status != 0:
        return Shot(nu_t, None, math.nan, f"integration stopped: {sol.message}")
    return Shot(nu_t, None, math.inf, f"dilute runaway: hold-up not spent within {depth_max:g} d", sol)


def scan(model: EKTModel, n_scan: int = N_SCAN, nu_t_range: tuple[float, float] | None = None) -> tuple[list[Shot], list[tuple[Shot, Shot]]]:
    """Shots on a grid in ln ν_t and the bisected brackets of every sign change of r.

    Returns (grid shots, brackets); each bracket is the pair of shots after `BISECT_STEPS`
    bisections, the one of them that reached the base first.
    """
    lo, hi = nu_t_range or (NU_T_MIN, model.nu_c - NU_T_GAP)
    if not (0.0 < lo < hi < model.nu_c):
        raise ValueError(f"nu_t_range must satisfy 0 < lo < hi < nu_c; got {(lo, hi)!r}")
    if not (3 <= n_scan <= 100_000):
        raise ValueError(f"n_scan must satisfy 3 <= n_scan <= 100000; got {n_scan!r}")
    grid = [top_down_shot(model, float(v)) for v in np.geomspace(lo, hi, n_scan)]
    brackets = []
    for a, b in zip(grid[:-1], grid[1:]):
        if a.sign == 0 or b.sign == 0 or a.sign == b.sign:
            continue
        best = [s for s in (a, b) if s.reached]
        for _ in range(BISECT_STEPS):
            mid = top_down_shot(model, math.sqrt(a.nu_t * b.nu_t))
            if mid.sign == 0:
                break
            if mid.reached:
                best.append(mid)
            if mid.sign == a.sign:
                a = mid
            else:
                b = mid
        if not best:  # the transition never reached the base: no state to polish
            continue
        near = min(best, key=lambda s: abs(math.log(s.nu_t) - math.log(a.nu_t)) + abs(math.log(s.nu_t) - math.log(b.nu_t)))
        brackets.append((near, b if near is a else a))
    return grid, brackets


@dataclass
class StatesResult:
    """All distinct verified states found for one model, the route's own answer first if ok."""

    states: list[SolveResult]
    found_by: list[str]
    primary: SolveResult
    n_scan: int
    brackets: int
    polished: int
    wall_s: float

    @property
    def unique(self) -> bool:
        return len(self.states) == 1

    def summary(self) -> dict[str, Any]:
        """The JSON of ``harness solve --route bvp --all-states``: ``solutions`` and how they were found."""
        sols = []
        for r, how in zip(self.states, self.found_by):
            s = r.summary()
            sols.append({k: s.get(k) for k in ("h", "nu_b", "nu_max", "nu_t", "T_b", "T_t", "u_b", "u_top",
                                              "s_b", "Q_b", "nodes", "residual")} | {"found_by": how})
        return {"solutions": sols, "n_solutions": len(sols), "unique": self.unique if sols else None,
                "states_search": {"n_scan": self.n_scan, "brackets": self.brackets, "polished": self.polished,
                                  "wall_s": self.wall_s}}


def _same(a: SolveResult, b: SolveResult) -> bool:
    ha, hb = float(a.profile["z"][-1]), float(b.profile["z"][-1])
    return abs(ha - hb) <= SAME_H_REL * max(abs(ha), abs(hb))


def polish(model: EKTModel, brackets: list[tuple[Shot, Shot]], tol: float = 1e-6,
           max_nodes: int = 5000) -> tuple[list[tuple[SolveResult, str]], int]:
    """Collocation from each bracket's reached shot; the distinct verified states, by increasing
    h, each with how it was found; and the number of converged polishes."""
    polished = 0
    found: list[tuple[SolveResult, str]] = []
    for near, far in brackets:
        budget = Budget()
        raw = solve_raw(model, near.state(model), max(tol, STEP_TOL), max(STEP_MAX_NODES, 2000), budget)
        if not raw.converged:
            continue
        fin = solve_raw(model, raw.state, tol, max_nodes, budget)
        if not fin.converged:
            continue
        polished += 1
        r = result_from_state(model, fin, tol, time.perf_counter(), {"path": "top_down_scan"})
        if r.ok and not any(_same(r, s) for s, _ in found):
            width = abs(near.nu_t - far.nu_t) / near.nu_t
            found.append((r, f"top-down scan (shots bracket nu_t = {near.nu_t:.10g} to {width:.1e} relative)"))
    found.sort(key=lambda t: float(t[0].profile["z"][-1]))
    return found, polished


def scan_states(model: EKTModel, tol: float = 1e-6, max_nodes: int = 5000, n_scan: int = N_SCAN,
                nu_t_range: tuple[float, float] | None = None) -> tuple[list[tuple[SolveResult, str]], int, int]:
    """`scan` then `polish`: the verified states of the top-down scan alone (by increasing h,
    each with how it was found), the number of brackets and of converged polishes."""
    _grid, brackets = scan(model, n_scan=n_scan, nu_t_range=nu_t_range)
    found, polished = polish(model, brackets, tol, max_nodes)
    return found, len(brackets), polished


def find_states(model: EKTModel, tol: float = 1e-6, max_nodes: int = 5000, n_scan: int = N_SCAN,
                primary: SolveResult | None = None, **solve_options: Any) -> StatesResult:
    """Every distinct verified steady state: the route's answer (``primary``, solved if not given)
    and each state the top-down scan brackets and collocation verifies (module docstring).

    States are ordered: the route's answer first (when ok), then by increasing h.
    """
    t0 = time.perf_counter()
    if primary is None:
        primary = bvp_solve(model, tol=tol, max_nodes=max_nodes, **solve_options)
    states: list[SolveResult] = []
    found_by: list[str] = []
    if primary.ok:
        states.append(primary)
        found_by.append(f"route ({primary.extra.get('path', 'bvp')})")
    scanned, n_brackets, polished = scan_states(model, tol, max_nodes, n_scan)
    for r, how in scanned:
        if not any(_same(r, s) for s in states):
            states.append(r)
            found_by.append(how)
    return StatesResult(states, found_by, primary, n_scan, n_brackets, polished, time.perf_counter() - t0)
