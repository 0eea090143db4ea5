"""Time stepping of the relaxation route: backward Euler with Picard sweeps, adaptive Δt, and the
physical verdicts reached along the way (units d = ρ_p = g = 1).

Budgets are work, never the clock: simulated time ``t_max``, time steps ``max_steps`` (accepted
and rejected) and sweeps per step ``max_sweeps``. Running out of a budget ends the run with
verdict "budget_exhausted" (status "diverged"), never with a physics verdict. ``time_limit_s`` is
only a wide hang guard, reported the same way; with it far above the work budgets the same input
gives the same verdict on a fast and on a slow machine.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..model import EKTModel
from .discrete import Column, Derived, boundary_temperatures, derive, initial_state
from .state import T_FLOOR
from .terms import Equations

#: Default hang guard (wall-clock seconds): far above any budgeted run on a busy machine.
HANG_GUARD_S = 3600.0

#: Verdict when a work budget (or the hang guard) runs out before a physics verdict.
BUDGET_EXHAUSTED = "budget_exhausted"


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


class Anderson:
    """Anderson acceleration (type II, depth ``depth``) of the fixed-point map x → G(x) of one sweep.

    With residuals f_k = G(x_k) − x_k (weighted per component), the next iterate is
    G(x_k) − Σ γ_i ΔG_i with γ minimising |f_k − Σ γ_i Δf_i|; the fixed point is that of the plain
    sweeps, only reached in fewer of them. An extrapolation with a non-positive temperature
    (the second half of x) is refused and the history restarted.
    """

    def __init__(self, depth: int, n: int) -> None:
        self.depth, self.n = int(depth), n
        self.G: list[np.ndarray] = []
        self.F: list[np.ndarray] = []

    def next(self, x: np.ndarray, g: np.ndarray, w: np.ndarray) -> np.ndarray | None:
        """The accelerated iterate after x → g = G(x), or None to keep the plain sweep g."""
        if self.depth <= 0:
            return None
        f = (g - x) * w
        self.G.append(g)
        self.F.append(f)
        if len(self.F) > self.depth + 1:
            self.G.pop(0)
            self.F.pop(0)
        if len(self.F) < 2:
            return None
        dF = np.column_stack([self.F[i + 1] - self.F[i] for i in range(len(self.F) - 1)])
        dG = np.column_stack([self.G[i + 1] - self.G[i] for i in range(len(self.G) - 1)])
        gamma, *_ = np.linalg.lstsq(dF, f, rcond=1e-10)
        x_new = g - dG @ gamma
        if not (np.all(np.isfinite(x_new)) and np.all(x_new[self.n:] > 0.0)):
            self.G, self.F = [g], [f]
            return None
        return x_new


def acceleration(col: Column, d: Derived) -> float:
    """d⟨u⟩/dt from the exact column momentum balance: (M sin θ + s_t − s_b − ∫2(μ_w/l_y) p/ν dm)/M."""
    model = col.model
    M = model.holdup
    wall = model.wall_coeff * float(np.sum(d.p / d.nu)) * col.dm
    return (M * math.sin(model.theta) + d.s_t - d.s_b - wall) / M


def relax(
    model: EKTModel,
    cells: int = 200,
    tol: float = 1e-6,
    t_max: float = 2.0e4,
    max_steps: int = 5000,
    time_limit_s: float = HANG_GUARD_S,
    initial=None,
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
    anderson: int = 4,
    gauss_seidel: bool = True,
) -> Run:
    """Integrate the transient EKT column from ``initial`` until a verdict (see the package docstring).

    Per step: Picard sweeps (both FiPy equations solved per sweep) until the sweep correction of
    u and of T is below ``sweep_frac`` times that field's change over the step (or ``sweep_tol``);
    the step is rejected and Δt halved if the sweeps fail within ``max_sweeps``, a value is
    non-finite, or T changes by more than ``max_change`` (relative) in a cell; below ``dt_min`` the
    run is "diverged". Arrest: max T < ``T_arrest`` or ⟨u⟩ < ``arrest_frac`` × its peak while
    decelerating. Acceleration: d⟨u⟩/dt has not decayed over [t/2, t] for t ≥ ``t_accel``
    (``accel_ratio``) while ⟨u⟩ grew. Budgets: ``t_max``, ``max_steps`` (see the module docstring).
    ``anderson``: depth of the Anderson acceleration of the sweeps (0: plain Picard);
    ``gauss_seidel``: the energy equation of a sweep uses that sweep's velocity.
    """
    t_start = time.perf_counter()
    n = int(cells)
    col = Column(model, cells, compression)
    eqs = Equations(col)
    u, T, src = initial_state(col, initial)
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
    series: dict[str, list] = {k: [] for k in ("t", "dt", "sweeps", "mean_u", "max_T", "min_T", "max_nu", "h", "nu_t",
                                                "T_t", "acceleration", "top_met")}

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
        if t >= t_max or steps + rejected >= max_steps or wall > time_limit_s:
            which = (f"simulated time t = {t:.4g} reached t_max = {t_max:g}" if t >= t_max else
                     f"{steps + rejected} time steps reached max_steps = {max_steps}" if steps + rejected >= max_steps else
                     f"hang guard: wall {wall:.1f} s > time_limit_s = {time_limit_s:g} s")
            verdict = BUDGET_EXHAUSTED
            reason = f"{which} before a verdict (t = {t:.4g}); last relative rate {rate:.3g}"
            break
        u_old, T_old, nu_old = eqs.u.value.copy(), eqs.T.value.copy(), d.nu.copy()
        Tb_old, Tt_old, d_old = T_b, T_t, d
        ok, nsw, why = False, 0, ""
        accel = Anderson(anderson, n)
        for nsw in range(1, max_sweeps + 1):
            u_prev, T_prev = eqs.u.value.copy(), eqs.T.value.copy()
            try:
                d = derive(col, u_prev, np.maximum(T_prev, T_FLOOR), T_b, T_t, d)
            except (ValueError, FloatingPointError, ZeroDivisionError) as exc:
                why = f"coefficients failed: {exc}"
                break
            eqs.load(d)
            residual = eqs.sweep_u(dt)
            if gauss_seidel:  # the energy equation sees this sweep's velocity (production, base flux)
                un = eqs.u.value
                if not np.all(np.isfinite(un)):
                    why = "non-finite values"
                    break
                try:
                    T_b, T_t = boundary_temperatures(col, d, un, np.maximum(T_prev, T_FLOOR))
                    d = derive(col, un, np.maximum(T_prev, T_FLOOR), T_b, T_t, d)
                except (ValueError, FloatingPointError, ZeroDivisionError) as exc:
                    why = f"coefficients failed: {exc}"
                    break
                eqs.load(d)
            residual = max(residual, eqs.sweep_T(dt))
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
            du = np.max(np.abs(un - u_prev)) / max(np.max(np.abs(un)), 1e-3)
            dT = np.max(np.abs(Tn - T_prev)) / np.max(Tn)
            # the plain sweep's correction (above) measures convergence; the next iterate may be
            # an Anderson extrapolation of the sweep map (same fixed point, fewer sweeps)
            x_next = accel.next(np.concatenate([u_prev, T_prev]), np.concatenate([un, Tn]),
                                np.concatenate([np.full(n, 1.0 / max(np.max(np.abs(un)), 1e-3)), np.full(n, 1.0 / np.max(Tn))]))
            if x_next is not None:
                eqs.u.setValue(x_next[:n])
                eqs.T.setValue(x_next[n:])
                un, Tn = eqs.u.value, eqs.T.value
            T_b, T_t = boundary_temperatures(col, d, un, Tn)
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
            T_b, T_t, d = Tb_old, Tt_old, d_old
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
        d = derive(col, eqs.u.value, eqs.T.value, T_b, T_t, d)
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
        if nsw <= 3:
            dt = min(dt * 2.0, dt_max)
        elif nsw <= 5:
            dt = min(dt * 1.6, dt_max)
        elif nsw <= 10:
            dt = min(dt * 1.2, dt_max)
        elif nsw > 18:
            dt *= 0.7
    return Run(col, eqs.u.value.copy(), eqs.T.value.copy(), d, t, steps, rejected, status, verdict, reason,
               float(rate), float(residual), acceleration(col, d), series, src, time.perf_counter() - t_start, total_sweeps)
