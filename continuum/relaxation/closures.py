"""Top and base conditions as the relaxation route uses them, taken from `continuum.boundary`
through the model (``model.top`` closure, ``model.base`` choice); units d = ρ_p = g = 1.

Nothing physical is defined here: the closure constant, s_t, Q_t, Richman's slip and base flux
are `boundary.top_pressure_target`, `boundary.top_shear`, `boundary.top_flux`,
`boundary.base_slip` and `boundary.base_flux`. This module only turns them into the state the
mass-coordinate column needs at the free surface: the normal stress p_t that loads the column
(p(m) = p_t + (M − m) cos θ) and ν_t, given the top temperature T_t.

- closures of kind "f1T" (``full_pressure``, ``measured``) fix the full pressure, p_t = c, and
  ν_t follows from f1(ν_t) T_t = c;
- closures of kind "nuT" (``printed``, ``printed_cos``, ``mfp_ballistic``) fix ν_t T_t = c, so
  ν_t = c/T_t and p_t = f1(ν_t) T_t. While c/T_t ≥ `NU_TOP_CAP` the condition has no dilute root:
  ν_t is capped at the dense-core edge and the state is flagged (a steady state reached that way
  solves a different problem and is never reported as "ok").

The FiPy route's former option ``top_pressure`` is accepted as an alias of the closure
(`TOP_PRESSURE_ALIASES`).

>>> from continuum.model import EKTModel
>>> m = EKTModel(en=0.5, theta_deg=24.0, top="full_pressure")
>>> ts = top_state(m, 0.1)
>>> round(ts.p_t, 6), ts.met, round(ts.s_t / ts.p_t, 6) == round(math.tan(m.theta), 6)
(0.039, True, True)
>>> with_top_alias(EKTModel(en=0.5, theta_deg=24.0), "dilute").top
'full_pressure'
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import boundary
from .. import constitutive as c
from ..model import EKTModel
from .state import invert_pressure

#: Cap on ν_t when ν_t T_t = c has no dilute root (T_t < c/cap): the dense-core edge.
NU_TOP_CAP = 0.5

#: Former FiPy-only option ``top_pressure`` → closure name of `boundary.TOP_CLOSURES`.
TOP_PRESSURE_ALIASES = {"nuT": "printed", "dilute": "full_pressure"}


def with_top_alias(model: EKTModel, top_pressure: str | None) -> EKTModel:
    """The model with its closure set from the old ``top_pressure`` option (None: unchanged).

    Raises ValueError for an unknown alias, or one that contradicts a non-default ``model.top``.
    """
    if top_pressure is None:
        return model
    if top_pressure not in TOP_PRESSURE_ALIASES:
        raise ValueError(f"top_pressure must be one of {sorted(TOP_PRESSURE_ALIASES)} (aliases of --top "
                         f"printed/full_pressure); got {top_pressure!r}")
    top = TOP_PRESSURE_ALIASES[top_pressure]
    if model.top not in ("printed", top):
        raise ValueError(f"top_pressure={top_pressure!r} (closure {top!r}) contradicts the model's top={model.top!r}")
    return model if model.top == top else model.with_(top=top)


@dataclass(frozen=True)
class TopState:
    """Free-surface values for one T_t: normal stress p_t on the column, ν_t, the closure's
    constant c, s_t, Q_t and whether the closure is met (False only for a capped "nuT" root)."""

    p_t: float
    nu_t: float
    c: float
    s_t: float
    Q_t: float
    met: bool


def top_state(model: EKTModel, T_t: float, guess: float | None = None) -> TopState:
    """`TopState` of the model's closure at top temperature ``T_t`` (see the module docstring)."""
    cl = boundary.closure(model)
    c_t = boundary.top_pressure_target(model)
    s_t = boundary.top_shear(model, c_t)
    Q_t = boundary.top_flux(model, c_t, T_t)
    if cl.kind == "f1T":
        return TopState(c_t, float(invert_pressure(model, c_t, T_t, guess)[0]), c_t, s_t, Q_t, True)
    nu_t = c_t / T_t
    cap = min(NU_TOP_CAP, 0.9 * model.nu_c)  # a dense cap, but below the model's singular nu_c
    met = nu_t < cap
    nu_t = min(nu_t, cap)
    return TopState(float(model.f1(nu_t)) * T_t, nu_t, c_t, s_t, Q_t, met)


def top_shear(model: EKTModel) -> float:
    """s_t of the model's closure (it does not depend on the top state)."""
    return boundary.top_shear(model, boundary.top_pressure_target(model))


def base_state(model: EKTModel, dm: float, p_b: float, T_b: float, u0: float, Du_b: float | None = None,
               guess: float | None = None, nu_b: float | None = None) -> tuple[float, float, float, float, float]:
    """(s_b, u_b, Q_b, K_eff, u_ref) at the base for base temperature T_b and first-cell velocity u0,
    with s_b = K_eff (u0 − u_ref): the base friction on the first cell, linear in u0.

    The base shear is carried through the half cell, s_b = Du_b (u0 − u_b)/(Δm/2). Richman's
    slip (`boundary.base_slip`) is linear in s_b, u_b = s_b/K with K = 1/base_slip(s_b = 1), so
    s_b = K_eff u0 with K_eff = K/(1 + K Δm/(2 Du_b)). A measured base imposes u_b (K = ∞):
    s_b = K_eff (u0 − u_b), K_eff = 2 Du_b/Δm, u_ref = u_b. Q_b is `boundary.base_flux`.
    """
    if nu_b is None:  # ν_b of f1(ν_b) T_b = p_b, unless the caller has it
        nu_b = float(invert_pressure(model, p_b, T_b, guess)[0])
    if Du_b is None:
        Du_b = float(model.f2(nu_b)) * nu_b * math.sqrt(T_b)
    if model.base == "measured":
        K_eff = 2.0 * Du_b / dm
        u_b = u_ref = boundary.base_slip(model, nu_b, 1.0, T_b)
        s_b = K_eff * (u0 - u_b)
    else:
        K = 1.0 / boundary.base_slip(model, nu_b, 1.0, T_b)
        K_eff = K / (1.0 + K * dm / (2.0 * Du_b))
        s_b = K_eff * u0
        u_b, u_ref = s_b / K, 0.0
    return s_b, u_b, boundary.base_flux(model, nu_b, s_b, u_b, T_b), K_eff, u_ref
