"""Two-point boundary-value route: the ODE system of eqs. 30–35 with the BCs of eqs. 36–42.

Units d = ρ_p = g = 1 (z in d, u in (gd)^½, T in gd, s and p in ρ_p g d, Q in ρ_p (gd)^{3/2}).

The system in solver variables, its boundary conditions (from `continuum.boundary`, for the
model's top closure and base) and one raw ``solve_bvp`` call live in `continuum.bvp_system`;
the starts (initial profiles, homotopy, continuation along a path of models) in
`continuum.bvp_start`. This module is the route: it tries the documented starts in order —

    given, neighbour, dense, homotopy, top_shear_continuation, algebraic, dilute

— stops at the first converged solution, and records every start's outcome in ``starts_tried``.
Every "ok" is re-verified by `continuum.checks.verify` on a 2·10⁴-point evaluation of the
collocation solution (collocation and BC residuals, 0 < ν < ν_c, T > 0, s > 0, balances,
∫ν dz = M to 1e-6 relative).

Verdicts: "ok"; "no_steady_state" when every start was tried within the budget and none
converged, with the evidence of the top-shear continuation (``branch_end``: the smallest factor
σ on s_t with a converged solution, and its ``reason``: ``top_layer_dilutes`` ν_t → 0 while h
grows, ``nu_to_nu_c``, ``T_to_0``, ``fold``); "diverged" with reason ``budget_exhausted`` when
the work budget (or the wide wall-clock hang guard) ran out first, ``checks_failed`` when a
converged solution failed the checks, ``no_relaxed_start`` when not even the relaxed problems
converged (so no evidence either way), ``final_solve_failed`` when a start converged at the
step tolerance but could not be refined to ``tol`` within ``max_nodes``, ``no_start_converged`` when only some starts were asked for
(``starts=``) and none converged, ``direct_solve_failed`` with ``continuation=False``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from . import boundary, checks
from .bvp_start import (PathTrace, algebraic_guess, as_state, continue_path, dense_guess, dilute_guess,
                        homotopy_solve, path_between, start_model_dict, top_shear_path)
from .bvp_system import (BVPState, Budget, RawSolve, a_from_nu, boundary_residuals, derivatives, nu_from_a,
                         solve_raw, state_summary)
from .model import EKTModel
from .result import PROFILE_COLUMNS, SolveResult

__all__ = ["solve", "BVPState", "Budget", "RawSolve", "derivatives", "boundary_residuals", "nu_from_a",
           "a_from_nu", "solve_raw", "state_summary", "with_top_shear_scale", "STARTS"]

ROUTE = "bvp"

#: The documented starts, in the order they are tried (see the module docstring).
STARTS = ("given", "neighbour", "dense", "homotopy", "top_shear_continuation", "algebraic", "dilute")

#: Factors on the printed top shear stress 0.039 tan θ (eq. 37) of the relaxed problems from which
#: the top-shear continuation starts (tried in order until one converges).
RELAXED_SHEAR_SCALES = (10.0, 40.0)

#: Work knobs of intermediate solves: tolerance max(tol, STEP_TOL) and fewer nodes than the final
#: solve, which uses the caller's ``tol`` and ``max_nodes``. Starts (direct and homotopy solves) get
#: ``STEP_MAX_NODES``; the top-shear continuation, whose end is reported as evidence and needs
#: the thin top layer resolved, gets ``BRANCH_MAX_NODES``.
STEP_TOL, STEP_MAX_NODES, BRANCH_MAX_NODES = 1e-4, 1000, 2000

#: Homotopy solves allowed for each relaxed start of the top-shear continuation (the start of the
#: evidence; other starts use `bvp_start.homotopy_solve`'s default).
RELAXED_HOMOTOPY_STEPS = 24

#: Resolution of the branch end in ln σ (5e-3 ⇒ the branch end is located to 0.5 %).
BRANCH_MIN_DLOG = 5e-3


def with_top_shear_scale(model: EKTModel, sigma: float) -> EKTModel:
    """``model`` with the top shear stress s_t of eq. 37 multiplied by ``sigma`` (diagnostic variant)."""
    if not (0.0 < sigma <= 1000.0):
        raise ValueError(f"top_shear_scale must satisfy 0 < top_shear_scale <= 1000; got {sigma!r}")
    return model.with_(top_shear_scale=float(sigma))


# ---------------------------------------------------------------- verdicts
def result_from_state(model: EKTModel, raw: RawSolve, tol: float, t0: float,
                      extra: dict[str, Any] | None = None) -> SolveResult:
    """Verdict on a converged raw solve: "ok" only when `continuum.checks.verify` passes."""
    extra = dict(extra or {})
    state = raw.state
    prof = state.profile(model, raw.sol, n_min=201)
    fine = state.profile(model, raw.sol, n_min=20001)
    bc_res = boundary_residuals(model, {k: float(v[0]) for k, v in prof.items()},
                                {k: float(v[-1]) for k, v in prof.items()})
    extra.update(Q_b=float(prof["Q"][0]), nu_t=float(prof["nu"][-1]), T_t=float(prof["T"][-1]),
                 nodes=int(len(state.zeta)), residual=raw.residual,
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


def _end_reason(model: EKTModel, steps: list[dict[str, float]]) -> str:
    """Nature of a branch end from the last converged states: ν → ν_c, T → 0, dilute top, fold."""
    last = steps[-1]
    if last["nu_max"] > model.nu_c - 2e-3:
        return "nu_to_nu_c"
    if last["T_min"] < 1e-5:
        return "T_to_0"
    if len(steps) >= 2:
        a, b = steps[-2], steps[-1]
        dl = math.log(b["sigma"]) - math.log(a["sigma"])
        if dl != 0 and b["nu_t"] < 0.05 and (b["h"] - a["h"]) / abs(dl) > 5.0:
            # h grows by > 5 d per e-fold of σ while ν_t → 0: the top layer becomes an expanding gas
            return "top_layer_dilutes"
    return "fold"


# ---------------------------------------------------------------- the route
class _Attempts:
    """Runs the starts, records each outcome, and keeps the evidence of the top-shear continuation."""

    def __init__(self, model: EKTModel, tol: float, max_nodes: int, budget: Budget, t0: float,
                 max_steps: int, relaxed_shear_scales: tuple[float, ...]):
        self.model, self.tol, self.max_nodes, self.budget, self.t0 = model, tol, max_nodes, budget, t0
        self.max_steps, self.scales = max_steps, relaxed_shear_scales
        self.tried: list[dict[str, Any]] = []
        self.evidence: dict[str, Any] = {}
        self.failed_check: SolveResult | None = None
        self.final_failed = ""
        self.step_tol = max(tol, STEP_TOL)

    def record(self, name: str, outcome: str, detail: str = "", rhs0: int = 0) -> None:
        self.tried.append({"start": name, "outcome": outcome, "detail": detail[:300],
                           "rhs_evals": self.budget.rhs_evals - rhs0})

    def final(self, name: str, raw: RawSolve, rhs0: int, path: str) -> SolveResult | None:
        """Polish a converged state at the caller's tolerance and give the verdict (None if not ok)."""
        if raw.exhausted:
            self.record(name, "budget_exhausted", raw.message, rhs0)
            return None
        fin = solve_raw(self.model, raw.state, self.tol, self.max_nodes, self.budget)
        if fin.exhausted:
            self.record(name, "budget_exhausted", fin.message, rhs0)
            return None
        if not fin.converged:
            # a state exists at the step tolerance: the caller's tol or max_nodes cannot be met,
            # which no other start changes (and is not a question of existence)
            self.final_failed = f"final solve at tol={self.tol:g}, max_nodes={self.max_nodes}: {fin.message}"
            self.record(name, "final_solve_failed", self.final_failed, rhs0)
            return None
        r = result_from_state(self.model, fin, self.tol, self.t0, {"path": path})
        if r.ok:
            self.record(name, "ok", r.message, rhs0)
            return r
        self.failed_check = self.failed_check or r
        self.record(name, "checks_failed", r.message, rhs0)
        return None

    def direct(self, name: str, state: BVPState | None, path: str, homotopy: bool = False,
               start_model: dict[str, Any] | None = None) -> SolveResult | None:
        rhs0 = self.budget.rhs_evals
        if state is None:
            self.record(name, "not_applicable", "no profile for this start", rhs0)
            return None
        # a converged start (given, neighbour) may carry more nodes than a rough guess needs
        # (intermediate solves use the route's own node limits; the caller's max_nodes binds the final solve)
        nodes = max(STEP_MAX_NODES, min(2 * len(state.zeta), 10 * STEP_MAX_NODES))
        raw = solve_raw(self.model, state, self.step_tol, nodes, self.budget)
        if raw.converged or raw.exhausted:
            return self.final(name, raw, rhs0, path)
        why = f"direct solve: {raw.message}"
        if start_model is not None:
            model_at = path_between(start_model, self.model)
            if model_at is not None:
                first = solve_raw(model_at(0.0), state, self.step_tol, nodes, self.budget)
                if first.converged:
                    tr = continue_path(model_at, first.state, self.step_tol, nodes, self.budget, self.max_steps)
                    if tr.reached:
                        return self.final(name, tr.raw, rhs0, path + "+continuation")
                    if tr.exhausted:
                        self.record(name, "budget_exhausted", tr.message, rhs0)
                        return None
                    why += f"; continuation from the start's parameters: {tr.message}"
                else:
                    why += f"; the start does not converge for its own parameters: {first.message}"
        if homotopy:
            raw, msg = homotopy_solve(self.model, state, self.step_tol, nodes, self.budget)
            if raw is not None and (raw.converged or raw.exhausted):
                return self.final(name, raw, rhs0, path + "+homotopy")
            why += f"; homotopy: {msg}"
        self.record(name, "failed", why, rhs0)
        return None

    def homotopy(self) -> SolveResult | None:
        rhs0 = self.budget.rhs_evals
        raw, msg = homotopy_solve(self.model, dense_guess(self.model), self.step_tol, STEP_MAX_NODES, self.budget)
        if raw is not None:
            return self.final("homotopy", raw, rhs0, "homotopy")
        self.record("homotopy", "failed", msg, rhs0)
        return None

    def top_shear(self) -> SolveResult | None:
        rhs0 = self.budget.rhs_evals
        target = self.model.top_shear_scale
        msgs = []
        # the relaxed top shear stress is σ₀ × the *printed* s_t whatever the closure's constant c
        # (σ₀ relative to c is k · 0.039/c), so every closure starts from the same relaxed stress
        rel = self.model.top_nuT / boundary.top_pressure_target(self.model)
        for k in self.scales:
            s0 = max(k * rel, target)
            m0 = self.model.with_(top_shear_scale=s0)
            raw, msg = homotopy_solve(m0, dense_guess(m0), self.step_tol, BRANCH_MAX_NODES, self.budget,
                                      max_steps=RELAXED_HOMOTOPY_STEPS)
            msgs.append(f"{s0:.4g}: {msg}")
            if raw is not None and raw.exhausted:
                self.record("top_shear_continuation", "budget_exhausted", "; ".join(msgs), rhs0)
                return None
            if raw is None:
                continue
            self.evidence["start_scale"] = s0
            if s0 == target:  # the relaxed problem is the model itself
                return self.final("top_shear_continuation", raw, rhs0, "top_shear_continuation")
            x0, x1 = math.log(s0), math.log(target)
            label = lambda lam: {"sigma": math.exp((1 - lam) * x0 + lam * x1)}  # noqa: E731
            min_dlam = BRANCH_MIN_DLOG / abs(x1 - x0) if x1 != x0 else 1.0
            tr: PathTrace = continue_path(top_shear_path(self.model, s0), raw.state, self.step_tol, BRANCH_MAX_NODES,
                                          self.budget, self.max_steps, min_dlam=min_dlam, label=label)
            end = tr.steps[-1]["sigma"]
            self.evidence.update(branch_end=end, continuation_steps=len(tr.steps),
                                 branch_end_state=tr.steps[-1], continuation_tail=tr.steps[-6:],
                                 last_failure=tr.last_failure or None)
            if tr.reached:
                return self.final("top_shear_continuation", tr.raw, rhs0, "top_shear_continuation")
            if tr.exhausted:
                self.record("top_shear_continuation", "budget_exhausted", tr.message, rhs0)
                return None
            self.evidence["reason"] = _end_reason(self.model, tr.steps)
            self.record("top_shear_continuation", "failed",
                        f"branch ends at {end:.4g} x s_t ({self.evidence['reason']}), continued from {s0:g} x s_t", rhs0)
            return None
        self.record("top_shear_continuation", "no_relaxed_start", "; ".join(msgs), rhs0)
        return None


def solve(model: EKTModel, tol: float = 1e-6, max_nodes: int = 5000, time_limit_s: float = 600.0,
          start: Any = None, guess: Any = None, continuation: bool = True,
          relaxed_shear_scales: tuple[float, ...] = RELAXED_SHEAR_SCALES,
          max_rhs_evals: int = 400_000, max_steps: int = 60, starts: tuple[str, ...] | None = None) -> SolveResult:
    """Solve steady EKT chute flow as a BVP (see the module docstring).

    ``tol``: collocation and BC tolerance of ``solve_bvp`` (relative); ``max_nodes`` bounds the
    mesh. Work budget: ``max_rhs_evals`` right-hand-side evaluations in all, ``max_steps`` solves
    per continuation; ``time_limit_s`` is only a wide wall-clock hang guard. ``start``: a profile
    to start from (a `SolveResult`, a profile dict, or a result directory with ``profile.csv``, e.g.
    a FiPy result); ``guess``: the nearest ok neighbour (same forms); both are tried directly and,
    when they carry their model, by continuation from its parameters. ``continuation=False``
    tries only the given start and neighbour. ``starts`` restricts the documented starts tried.
    The result's ``extra`` holds ``starts_tried`` (each start's outcome), ``Q_b``, ``nodes``,
    ``residual`` and, when not "ok", ``reason`` and the top-shear evidence (``branch_end``).
    """
    t0 = time.perf_counter()
    if not (1e-12 <= tol <= 1e-1):
        raise ValueError(f"tol must satisfy 1e-12 <= tol <= 0.1; got {tol!r}")
    if not (50 <= max_nodes <= 10**6):
        raise ValueError(f"max_nodes must satisfy 50 <= max_nodes <= 1e6; got {max_nodes!r}")
    if not (0.0 < time_limit_s <= 86400.0):
        raise ValueError(f"time_limit_s (hang guard) must satisfy 0 < time_limit_s <= 86400; got {time_limit_s!r}")
    if not (100 <= max_rhs_evals <= 10**8):
        raise ValueError(f"max_rhs_evals must satisfy 100 <= max_rhs_evals <= 1e8; got {max_rhs_evals!r}")
    if not (1 <= max_steps <= 10**4):
        raise ValueError(f"max_steps must satisfy 1 <= max_steps <= 1e4; got {max_steps!r}")
    order = tuple(STARTS if starts is None else starts)
    bad = [s for s in order if s not in STARTS]
    if bad:
        raise ValueError(f"starts must be a subset of {list(STARTS)}; got {bad}")
    given, neighbour = as_state(model, start), as_state(model, guess)
    budget = Budget(max_rhs_evals=max_rhs_evals, hang_guard_s=time_limit_s)
    att = _Attempts(model, tol, max_nodes, budget, t0, max_steps, tuple(relaxed_shear_scales))
    try:
        res = _run(att, order, given, neighbour, start, guess, continuation)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        # inputs were validated above: a ValueError here comes from a runaway iterate reaching
        # the constitutive functions' domain checks, i.e. a numerical failure, not bad input
        att.record("numerical_error", "failed", f"{type(exc).__name__}: {exc}")
        res = _failure(att, "diverged", f"numerical failure: {type(exc).__name__}: {exc}", "numerical_error")
    res.extra.setdefault("top", model.top)
    res.extra["starts_tried"] = att.tried
    res.extra["rhs_evals"] = budget.rhs_evals
    res.extra["tol"] = tol
    res.wall_time_s = time.perf_counter() - t0
    return res


def _run(att: _Attempts, order, given, neighbour, start, guess, continuation) -> SolveResult:
    for name in order:
        if att.final_failed:
            att.record(name, "not_tried", "a converged state could not be refined to tol / max_nodes")
            continue
        if att.budget.spent:
            att.record(name, "not_tried", "budget exhausted before this start")
            continue
        if name == "given":
            if start is None:
                continue
            r = att.direct("given", given, "given", homotopy=continuation, start_model=start_model_dict(start))
        elif name == "neighbour":
            if guess is None:
                continue
            r = att.direct("neighbour", neighbour, "neighbour", start_model=start_model_dict(guess))
        elif not continuation:
            continue
        elif name == "dense":
            r = att.direct("dense", dense_guess(att.model), "dense")
        elif name == "homotopy":
            r = att.homotopy()
        elif name == "top_shear_continuation":
            r = att.top_shear()
        elif name == "algebraic":
            r = att.direct("algebraic", algebraic_guess(att.model), "algebraic")
        else:  # dilute
            r = att.direct("dilute", dilute_guess(att.model), "dilute", homotopy=True)
        if r is not None:
            r.extra.update({k: v for k, v in att.evidence.items() if k != "reason"})
            return r
    if att.budget.spent:
        return _failure(att, "diverged", f"{att.budget.exhausted} before a verdict", "budget_exhausted")
    if att.final_failed:
        return _failure(att, "diverged", f"a steady state converged at tol {att.step_tol:g} but the "
                        + att.final_failed, "final_solve_failed")
    if att.failed_check is not None:
        r = att.failed_check
        r.extra.update(att.evidence)
        return r
    tried = [t["start"] for t in att.tried if t["outcome"] != "not_applicable"]
    if not tried:
        return _failure(att, "diverged", "no start was tried (continuation=False and no start or guess given)",
                        "direct_solve_failed")
    ev = att.evidence
    if not continuation:
        return _failure(att, "diverged", "the given start and neighbour did not converge: "
                        + "; ".join(t["detail"] for t in att.tried), "direct_solve_failed")
    if "top_shear_continuation" not in tried:
        return _failure(att, "diverged", f"no converged solution from the starts tried ({', '.join(tried)}); "
                        "without the top-shear continuation there is no evidence of a branch end", "no_start_converged")
    if ev.get("branch_end") is None:
        return _failure(att, "diverged", f"no converged solution from any start ({', '.join(tried)}) and "
                        f"none even for the relaxed top shear stresses {list(att.scales)} x s_t", "no_relaxed_start")
    msg = (f"no steady solution from any start ({', '.join(tried)}); the branch of steady solutions ends at "
           f"a top shear stress of {ev['branch_end']:.4g} x s_t > target {att.model.top_shear_scale:g} x s_t "
           f"({ev.get('reason')}); continued from {ev.get('start_scale'):g} x s_t")
    return _failure(att, "no_steady_state", msg, ev.get("reason") or "branch_end")


def _failure(att: _Attempts, status: str, msg: str, reason: str | None) -> SolveResult:
    extra: dict[str, Any] = {"Q_b": None, "nodes": None, "residual": None, **att.evidence, "reason": reason}
    return SolveResult(status, msg, ROUTE, att.model.to_dict(), {}, extra, time.perf_counter() - att.t0)
