"""Continuation drivers: the top-shear diagnostic of the BVP route and a route-generic θ_max.

Units d = ρ_p = g = 1; angles in degrees.

- `continue_top_shear`: from a relaxed problem whose top shear stress is σ₀ s_t (s_t of eq. 37;
  p_t and Q_t of eqs. 36, 38 unchanged), continue σ down to the target in ln σ with an adaptive
  step (×1.5 on success, ½ on failure). Where the step falls below ``min_dlog`` the branch is
  declared ended: the smallest σ reached is the *branch end* — the evidence that tells a user
  why a case has no steady solution (the top stress it would need). Why σ and not the uniform
  ``top_scale``: the production/dissipation ratio of the top layer, s u′/Γ = f0 s³/(f2² f3 T³),
  is invariant under scaling ν_t T_t, s_t and Q_t/T_t^½ together (T_t scales with them at fixed
  ν_t), so ``top_scale`` does not relax the obstacle of the open problem; s_t alone does.
- `theta_max`: the largest inclination with a steady solution for any route with the signature
  ``solve(model, **opts) -> SolveResult``, found by stepping θ up from a converged solution, each
  solve started from its converged neighbour, then bisecting the last bracket to ``resolution``.
"""

from __future__ import annotations

import inspect
import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .model import EKTModel
from .result import SolveResult


# ---------------------------------------------------------------- top-shear continuation (BVP)
@dataclass
class ShearTrace:
    """Path of a continuation in the top shear factor σ (s_t → σ s_t)."""

    target: float
    start_scale: float | None = None
    branch_end: float | None = None
    reached: bool = False
    timed_out: bool = False
    reason: str = ""
    message: str = ""
    last_failure: str = ""  # solve_bvp's message for the last rejected step
    raw: Any = None  # bvp.RawSolve at the target (when reached)
    last_state: Any = None  # bvp.BVPState at branch_end
    steps: list[dict[str, float]] = field(default_factory=list)

    def evidence(self) -> dict[str, Any]:
        """JSON-able evidence: start, branch end, reason and the last few continuation steps."""
        end_state = self.steps[-1] if self.steps else None
        return {"start_scale": self.start_scale, "branch_end": self.branch_end, "reason": self.reason or None,
                "branch_end_state": end_state, "continuation_steps": len(self.steps),
                "last_failure": self.last_failure or None,
                "continuation_tail": self.steps[-6:]}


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


def continue_top_shear(model: EKTModel, target: float = 1.0, tol: float = 1e-6, max_nodes: int = 5000,
                       deadline: float | None = None, start_scales: tuple[float, ...] = (10.0, 20.0, 40.0, 5.0),
                       min_dlog: float = 5e-3, step_tol: float | None = None,
                       step_max_nodes: int | None = None) -> ShearTrace:
    """Continue the BVP of ``model`` in the top-shear factor σ from a relaxed start to ``target``.

    ``min_dlog`` (in ln σ; 5e-3 ⇒ the branch end is located to 0.5 %) ends the search. Steps use
    ``step_tol`` = max(tol, 1e-4) and at most ``step_max_nodes`` = min(max_nodes, 3000) nodes
    (measured: near a branch end the rejected steps dominate the cost, each one refining the
    mesh to its limit); the final solve at the target uses ``tol`` and ``max_nodes``.
    """
    from . import bvp

    deadline = time.perf_counter() + 120.0 if deadline is None else deadline
    step_tol = max(tol, 1e-4) if step_tol is None else step_tol
    step_nodes = min(max_nodes, 3000) if step_max_nodes is None else step_max_nodes
    tr = ShearTrace(target=target)
    start = None
    msgs = []
    for s0 in start_scales:
        s0 = max(s0, target)
        raw, msg = bvp.homotopy_solve(model, s0, tol=step_tol, max_nodes=step_nodes, deadline=deadline)
        msgs.append(f"{s0:g}: {msg}")
        if raw is not None:
            start = (s0, raw)
            break
        if time.perf_counter() > deadline:
            tr.timed_out = True
            break
    if start is None:
        tr.message = "; ".join(msgs)
        return tr
    s0, raw = start
    tr.start_scale = s0
    x, x_t = math.log(s0), math.log(target)
    state = raw.state
    tr.steps.append({"sigma": s0, **bvp.state_summary(model, state)})
    dx = (x_t - x) / 4.0 if x_t != x else 0.0
    while x != x_t:
        if time.perf_counter() > deadline:
            tr.timed_out = True
            break
        x1 = x + dx
        if (dx < 0 and x1 < x_t) or (dx > 0 and x1 > x_t):
            x1 = x_t
        r = bvp.solve_raw(model, state, tol=step_tol, max_nodes=step_nodes, deadline=deadline,
                          shear_scale=math.exp(x1))
        if r.converged:
            x, state, raw = x1, r.state, r
            tr.steps.append({"sigma": math.exp(x), **bvp.state_summary(model, state)})
            dx *= 1.5
        else:
            if time.perf_counter() > deadline:  # the step failed because the time ran out
                tr.timed_out = True
                break
            tr.last_failure = f"sigma = {math.exp(x1):.5g}: {r.message}"
            dx /= 2.0
            if abs(dx) < min_dlog:
                break
    tr.branch_end = math.exp(x)
    tr.last_state = state
    if x == x_t:
        final = bvp.solve_raw(model, state, tol=tol, max_nodes=max_nodes, deadline=deadline, shear_scale=target)
        if final.converged:
            tr.reached, tr.raw = True, final
            tr.message = "target reached"
            return tr
        tr.message = f"continuation reached the target but the final solve at tol={tol:g} failed: {final.message}"
        tr.reason = "final_solve_failed"
        return tr
    if not tr.timed_out:
        tr.reason = _end_reason(model, tr.steps)
        tr.message = f"branch ends at sigma = {tr.branch_end:.4g} ({tr.reason})"
    return tr


def top_shear_diagnostic(model: EKTModel, **kw: Any) -> dict[str, Any]:
    """Where the branch of steady solutions ends in the top shear stress, as a JSON-able dict.

    ``branch_end`` is the smallest σ (s_t → σ s_t) with a converged solution; σ ≤ 1 means the
    printed top condition has a solution. Keyword arguments go to `continue_top_shear`
    (``target`` defaults to 0.25 so that the search also runs below the printed value).
    """
    from .checks import top_shear_target

    kw.setdefault("target", 0.25)
    tr = continue_top_shear(model, **kw)
    out = tr.evidence()
    out.update(reached_target=tr.reached, target=tr.target, message=tr.message,
               s_t_printed=top_shear_target(model, 1.0))
    if tr.branch_end is not None:
        out["s_t_min"] = out["s_t_printed"] * tr.branch_end
    return out


# ---------------------------------------------------------------- θ_max (route-generic)
def _route_solver(route: str | Callable[..., SolveResult]) -> Callable[..., SolveResult]:
    if callable(route):
        return route
    from . import routes

    if route not in routes.ROUTES:
        raise ValueError(f"route must be one of {sorted(routes.ROUTES)} or a callable; got {route!r}")
    import importlib

    try:
        return importlib.import_module(routes.ROUTES[route]).solve
    except ImportError as exc:
        raise ValueError(f"route {route!r} is not available here: {exc}") from exc


def _accepts(fn: Callable, name: str) -> bool:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return False
    return name in sig.parameters or any(p.kind == p.VAR_KEYWORD for p in sig.parameters.values())


def limit_nature(model: EKTModel, res: SolveResult) -> str:
    """Nature of the limit from the last steady solution: ν_b → ν_c, T → 0, a dilute top or base
    layer (ν_t < 0.05; ν_b < ν_max/2), or else a fold of the branch."""
    pr = res.profile
    if float(np.max(pr["nu"])) > model.nu_c - 2e-3:
        return "nu_b_to_nu_c" if float(pr["nu"][0]) >= float(np.max(pr["nu"])) - 1e-6 else "nu_to_nu_c"
    # T at the free surface itself is excluded: the algebraic route's T vanishes there by construction
    if float(np.min(pr["T"][:-1])) < 1e-5:
        return "T_to_0"
    if float(pr["nu"][-1]) < 0.05:
        return "top_layer_dilutes"
    if float(pr["nu"][0]) < 0.5 * float(np.max(pr["nu"])):
        return "base_layer_dilutes"
    return "fold"


def theta_max(model_template: EKTModel, route: str | Callable[..., SolveResult] = "bvp",
              theta_start: float | None = None, theta_lo: float = 10.0, theta_hi: float = 45.0,
              step: float = 1.0, resolution: float = 0.1, solve_opts: dict[str, Any] | None = None,
              guided_opts: dict[str, Any] | None = None, time_limit_s: float = 600.0) -> dict[str, Any]:
    """Largest θ (degrees) with a steady solution of ``model_template`` (its θ is the start).

    The first solve is unguided (``solve_opts``); the following ones get ``guess=`` the converged
    neighbour (if the route accepts it) plus ``guided_opts`` (for the BVP route, default
    ``continuation=False``); a guided step that fails is retried unguided before θ counts as
    having no solution, and the last bracket is bisected. If θ_start
    has no solution, θ steps down by 2° to ``theta_lo``. The final bracket is narrower than
    ``resolution``, so θ_max is known to ±resolution. Returns ``theta_max`` (None if nothing
    converged), ``limit`` (fold | nu_b_to_nu_c | nu_to_nu_c | T_to_0 | top_layer_dilutes |
    base_layer_dilutes | theta_hi_reached | no_solution | time_limit), ``bracket`` and a per-θ
    ``trace``.
    """
    if not (0 < resolution <= 5):
        raise ValueError(f"resolution (degrees) must satisfy 0 < resolution <= 5; got {resolution!r}")
    if not (0 < step <= 10):
        raise ValueError(f"step (degrees) must satisfy 0 < step <= 10; got {step!r}")
    solver = _route_solver(route)
    route_name = route if isinstance(route, str) else getattr(route, "__name__", "callable")
    solve_opts = dict(solve_opts or {})
    if guided_opts is None:
        guided_opts = {"continuation": False} if route_name == "bvp" else {}
    takes_guess = _accepts(solver, "guess")
    t_end = time.perf_counter() + time_limit_s
    trace: list[dict[str, Any]] = []

    def attempt(m: EKTModel, guess: SolveResult | None) -> SolveResult:
        opts = dict(solve_opts)
        if guess is not None:
            opts.update(guided_opts)
            opts["guess"] = guess
        try:
            r = solver(m, **opts)
        except ValueError as exc:
            r = SolveResult("invalid_input", str(exc), route_name, m.to_dict())
        s = r.summary()
        trace.append({"theta": m.theta_deg, "status": r.status, "h": s.get("h"), "nu_b": s.get("nu_b"),
                      "nu_max": s.get("nu_max"), "guided": guess is not None})
        return r

    def run(theta: float, guess: SolveResult | None) -> SolveResult:
        # A guided step that fails is retried unguided: measured on the BVP route, a step from
        # the neighbour can lose a branch that a fresh (relaxed-start) solve still finds, and
        # θ_max must not be the artefact of one failed Newton iteration.
        m = model_template.with_(theta_deg=float(theta))
        r = attempt(m, guess if takes_guess else None)
        if not r.ok and guess is not None and takes_guess:
            r = attempt(m, None)
        return r

    theta = model_template.theta_deg if theta_start is None else theta_start
    r = run(theta, None)
    while not r.ok and theta - 2.0 >= theta_lo and time.perf_counter() < t_end:
        theta -= 2.0
        r = run(theta, None)
    if not r.ok:
        return {"theta_max": None, "limit": "no_solution", "bracket": [None, theta], "trace": trace,
                "message": f"no steady solution for theta in [{theta:g}, {trace[0]['theta']:g}] deg: {r.message}"}
    ok_theta, ok_res = theta, r
    fail_theta = None
    while fail_theta is None:
        if time.perf_counter() > t_end:
            return {"theta_max": ok_theta, "limit": "time_limit", "bracket": [ok_theta, None], "trace": trace,
                    "message": "time limit before the end of the branch was bracketed"}
        nxt = min(ok_theta + step, theta_hi)
        if nxt <= ok_theta:
            return {"theta_max": ok_theta, "limit": "theta_hi_reached", "bracket": [ok_theta, None],
                    "trace": trace, "message": f"steady solutions up to theta_hi = {theta_hi:g} deg"}
        r = run(nxt, ok_res)
        if r.ok:
            ok_theta, ok_res = nxt, r
        else:
            fail_theta = nxt
    while fail_theta - ok_theta > resolution and time.perf_counter() < t_end:
        mid = 0.5 * (ok_theta + fail_theta)
        r = run(mid, ok_res)
        if r.ok:
            ok_theta, ok_res = mid, r
        else:
            fail_theta = mid
    limit = limit_nature(model_template.with_(theta_deg=ok_theta), ok_res)
    if fail_theta - ok_theta > resolution:
        limit = "time_limit"
    s = ok_res.summary()
    return {"theta_max": ok_theta, "limit": limit, "bracket": [ok_theta, fail_theta], "trace": trace,
            "at_theta_max": {k: s.get(k) for k in ("h", "nu_b", "nu_max", "T_b", "u_b", "u_top", "Q_b")},
            "message": f"steady solutions up to {ok_theta:.3f} deg, none at {fail_theta:.3f} deg ({limit})"}
