"""The values the DEM hands to EKT at the base, in the sharp-interface sense.

Units d = ρ_p = g = 1 (stress in ρ_p g d, velocity in (g d)^½, energy flux in ρ_p (g d)^{3/2}).

EKT's base conditions (Richman, eqs. 39–40) relate quantities *at* a sharp interface z_b: the
basal traction s_b, p_b, the slip velocity u_b and the fluctuation-energy flux Q_b that the base
gives the flow. A kernel field evaluated at z_b is not that: at w = 1 d a quarter of the base's
force density lies above z_b = 1.5 d, so s(z_b) falls short of the momentum balance by ~30 %,
and u(z_b), Q(z_b) change two- to threefold between w = 1 and 0.1 d. Following Weinhart,
Thornton, Luding & Bokhove (2012, Granular Matter 14, "From discrete particles to continuum
fields near a boundary"), the base is a boundary whose interaction with the flow is its own
field: the force density f_b(z) and power density of the base contacts. Integrated over z they
are kernel-free sums over the base contacts (`harness.cg.fields.boundary_work`), and those are
the sharp-interface values:

- s_b = -Σ F_x / A (the basal drag), σ_zz,b = Σ F_z / A (the basal load). In a steady flow the
  momentum balance fixes them: s_b = sin θ ∫ ν dz, σ_zz,b = cos θ ∫ ν dz over the whole flow.
- slip work W_s = -Σ F_x v_x / A and ``u_b_work`` = W_s / s_b: the slip velocity weighted by the
  base's drag, the one velocity for which s_b u_b is the work the basal traction takes from the
  mean flow.
- D_b = -Σ F·v / A, the power lost in base contacts (their dissipation in a steady state).
- ``Q_b_base`` = Σ (F_y v_y + F_z v_z) / A = W_s - D_b: the fluctuation energy the base contacts
  give the flow at the contacts. "Slip work − base dissipation = Q_b" (eq. 40's structure)
  holds for these by construction; each term is measured. Its sign is measured, not assumed.

The contacts sit below z_b (at 0.6–1.0 d); EKT's domain starts at z_b = 1.5 d. What crosses the
plane z_b is the field there in the limit w → 0, where the kernel no longer mixes the base's
force and power into it: ``u_b``, ``Q_b`` (and ``T_b``) handed to EKT are the values of the
smallest width (0.1 d), with a systematic error, the change from w = 0.25 to 0.1 d, added to
their statistical one (``*_w0``, ``*_w0_se``; the ladder w = 1, 0.5, 0.25, 0.1 is reported
beside). Between the contacts and z_b the first layer loses ``Q_b_base − Q_b`` by collisions in
the base's pockets. ν_b at w = 0.1 d is a density of centres (layering), not a solid fraction:
reported, never handed over. Entries without the width ladder hand over no sharp u_b, Q_b.

>>> import pandas as pd
>>> p = pd.DataFrame({"z": [0.0, 1.5, 3.0, 4.5], "nu": [0.0, 0.5, 0.5, 0.0], "vx": [0.0, 1.0, 2.0, 3.0]})
>>> p.attrs.update(base_drag=0.8, base_drag_se=0.01, base_slip_power=1.2, base_slip_power_se=0.02,
...                base_power=1.5, base_power_se=0.02, base_fluct_power=-0.3, base_fluct_power_se=0.01,
...                base_load=1.6, base_load_se=0.02)
>>> b = base_values({"w1": p}, theta_deg=26.0)
>>> round(b["u_b_work"], 3), round(b["Q_b_base"], 3), abs(b["slip_work"] - b["D_b"] - b["Q_b_base"]) < 1e-12
(1.5, -0.3, True)
>>> import math; math.isnan(b["u_b"])  # no w = 0.25 and 0.1 d profiles: nothing to hand over
True
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from harness.dem import regions

__all__ = ["base_values", "Z_B", "WIDTH_NAMES"]

#: EKT's base: the top of the glued spheres (d), `harness.dem.regions.Z_B`.
Z_B = regions.Z_B
#: Profile names per width (as in the committed data set) and the width in d.
WIDTH_NAMES = {"w1": 1.0, "w05": 0.5, "w025": 0.25, "w01": 0.1}


def _scalar(attrs: Mapping[str, Any], name: str) -> tuple[float, float]:
    v = attrs.get(name)
    if v is None:
        return float("nan"), float("nan")
    return float(v), float(attrs.get(f"{name}_se", float("nan")))


def _at(p, col: str, z0: float) -> float:
    if col not in p:
        return float("nan")
    return float(np.interp(z0, p["z"].to_numpy(), p[col].to_numpy()))


def _mass(p) -> float:
    z, nu = p["z"].to_numpy(), np.nan_to_num(p["nu"].to_numpy())
    return float(np.trapezoid(nu, z))


def base_values(profiles: Mapping[str, Any], theta_deg: float, z_b: float = Z_B) -> dict[str, Any]:
    """Sharp-interface base values (module docstring) of an entry's profiles (``{"w1": frame, ...}``,
    the base scalars in the w = 1 frame's ``attrs``), with standard errors, the momentum-balance
    check and the CG values at z_b per width. Where the entry lacks the slip and fluctuation
    powers (exported before they were measured), u_b and Q_b are NaN and ``u_b_source`` says why."""
    th = math.radians(theta_deg)
    p1 = profiles["w1"]
    a = p1.attrs
    out: dict[str, Any] = {"z_b": z_b}
    out["s_b"], out["s_b_se"] = _scalar(a, "base_drag")
    out["szz_b"], out["szz_b_se"] = _scalar(a, "base_load")
    out["D_b"], out["D_b_se"] = _scalar(a, "base_power")
    out["slip_work"], out["slip_work_se"] = _scalar(a, "base_slip_power")
    out["Q_b_base"], out["Q_b_base_se"] = _scalar(a, "base_fluct_power")
    mass = _mass(p1)
    out["s_b_momentum"], out["szz_b_momentum"] = math.sin(th) * mass, math.cos(th) * mass
    if math.isfinite(out["s_b"]) and out["s_b"] != 0:
        out["traction_rel_dev"] = out["s_b"] / out["s_b_momentum"] - 1.0
    if math.isfinite(out["slip_work"]) and math.isfinite(out["s_b"]) and out["s_b"] > 0:
        u = out["slip_work"] / out["s_b"]
        # ratio of two means: first-order propagation, the two errors taken as independent
        # (they are positively correlated, so this bounds the error from above)
        rel = math.hypot(out["slip_work_se"] / out["slip_work"], out["s_b_se"] / out["s_b"]) if out["slip_work"] else 0.0
        out["u_b_work"], out["u_b_work_se"] = u, abs(u) * rel
        out["energy_balance_residual"] = out["slip_work"] - out["D_b"] - out["Q_b_base"]
    else:
        out["u_b_work"] = out["u_b_work_se"] = float("nan")
    for name, w in WIDTH_NAMES.items():
        p = profiles.get(name)
        if p is None:
            continue
        sfx = name
        out[f"u_b_cg_{sfx}"] = _at(p, "vx", z_b)
        out[f"T_b_cg_{sfx}"] = _at(p, "T", z_b)
        out[f"nu_b_cg_{sfx}"] = _at(p, "nu", z_b)
        out[f"s_b_cg_{sfx}"] = _at(p, "s", z_b)
        out[f"Q_b_cg_{sfx}"] = _at(p, "Qz", z_b)
        out[f"s_b_momentum_{sfx}"] = math.sin(th) * float(np.trapezoid(
            np.nan_to_num(p["nu"].to_numpy()) * (p["z"].to_numpy() >= z_b), p["z"].to_numpy()))
    # the handoff: the fields at z_b as w -> 0 (the smallest width, its change over the last
    # halving of w as a systematic error)
    small, next_ = profiles.get("w01"), profiles.get("w025")
    for name, col in (("u_b", "vx"), ("Q_b", "Qz"), ("T_b", "T")):
        if small is None or next_ is None:
            out[name] = out[f"{name}_se"] = float("nan")
            continue
        v, v2 = _at(small, col, z_b), _at(next_, col, z_b)
        stat = _at(small, f"{col}_se", z_b)
        out[name], out[f"{name}_se"] = v, math.hypot(abs(v - v2), stat if math.isfinite(stat) else 0.0)
    if math.isfinite(out["u_b"]):
        out["u_b_source"] = ("sharp: the fields at z_b as w -> 0 (w = 0.1 d, error incl. the change from "
                             "w = 0.25 d)")
        if math.isfinite(out.get("Q_b_base", float("nan"))):
            out["first_layer_loss"] = out["Q_b_base"] - out["Q_b"]
    else:
        out["u_b_source"] = ("not measured: the entry has no w = 0.25 d profile (exported before the width "
                             "ladder); its snapshots are gone")
    return out
