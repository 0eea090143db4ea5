"""The base as the flow sees it: the glued spheres plus the flowing spheres trapped among them.

Units d = ρ_p = g = 1. The glued spheres sit with their centres at z = ½ on the floor (z = 0).
Where the gap between glued spheres is wide enough, a flowing sphere drops into it and rests on
the floor, in the plane of the glued layer: it fills the base's holes, and the base the flow
above meets is denser and smoother than the glued layer alone. Richman's bumpiness ψ (eqs. 39–40,
sin ψ = (d + l)/(2d), `harness.base_layer.psi_of_gap`) is a property of that base plane, so this
module measures both: the glued layer's mean edge gap l and ψ, and the *effective* l and ψ of
glued plus trapped spheres (a flowing sphere counts as trapped when its centre is below the
glued spheres' tops, z < `Z_TRAPPED` = 1: it sits among them, not on them).

Two estimators of the trapped spheres, from what an entry keeps:

- `effective_base`: one state (a checkpoint or a snapshot): counts and the effective gap over the
  Delaunay neighbours of all spheres in the base plane (`harness.base_layer.mean_edge_gap`).
- `trapped_from_profile`: the time mean of the number, and their mean down-slope velocity (the
  trapped spheres are not fixed: they can slide along the floor), from a w = 0.1 d CG profile:
  N = l_x l_y ∫_{z < Z_TRAPPED} ν dz / (π/6) and u = ∫ ν u dz / ∫ ν dz over the same range. The
  glued layer's tops at z = 1 lie 4 kernel widths below the first flowing layer's centre
  (z ≈ 1.4), so the flowing layer adds < 1e-3 of a sphere per d² there.

>>> import numpy as np
>>> a, h = 1.5, 1.5 * 3 ** 0.5 / 2   # a triangular lattice of spacing 1.5 d: edge gap 0.5 d
>>> g = np.array([[i * a + (j % 2) * a / 2, j * h, 0.5] for i in range(4) for j in range(4)])
>>> r = effective_base(g, np.ones(16, bool), (4 * a, 4 * h), (True, True))
>>> round(r["gap_glued"], 6), r["n_trapped"]
(0.5, 0)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from harness import base_layer

#: A flowing sphere whose centre is below this height (d) sits in the glued layer's plane.
Z_TRAPPED = 1.0


def effective_base(pos: np.ndarray, fixed: np.ndarray, box: tuple[float, float],
                   periodic: tuple[bool, bool], z_max: float = Z_TRAPPED) -> dict[str, Any]:
    """Glued and effective base of one state: ``pos`` (n, 3) centres, ``fixed`` (n,) the glued
    spheres, ``box`` (l_x, l_y), ``periodic`` per axis (a sidewall channel is periodic in x only).
    Returns n_glued, n_trapped, gap_glued, psi_glued, gap_effective, psi_effective (d, rad)."""
    pos, fixed = np.asarray(pos, float), np.asarray(fixed, bool)
    trapped = ~fixed & (pos[:, 2] < z_max)
    glued_xy, plane_xy = pos[fixed, :2], pos[fixed | trapped, :2]
    out: dict[str, Any] = {"n_glued": int(fixed.sum()), "n_trapped": int(trapped.sum()), "z_trapped_max": z_max}
    for name, xy in (("glued", glued_xy), ("effective", plane_xy)):
        gap = base_layer.mean_edge_gap(xy, 0.5, box, periodic) if len(xy) >= 3 else float("nan")
        out[f"gap_{name}"] = gap
        out[f"psi_{name}"] = base_layer.psi_of_gap(gap) if math.isfinite(gap) else float("nan")
    return out


def trapped_from_profile(profile, area: float, z_max: float = Z_TRAPPED) -> dict[str, float]:
    """Time-mean number of trapped spheres and their mean down-slope velocity from a w = 0.1 d
    profile (columns z, nu, vx; ``nu_se`` if present gives the number's standard error, the
    bins' errors taken as fully correlated, an upper bound). ``area`` = l_x l_y (d²).

    >>> import pandas as pd
    >>> z = np.linspace(0, 3, 301)
    >>> nu = np.where(np.abs(z - 0.5) < 0.05, 0.5, 0.0)           # a slab of 0.05 d² per d² ...
    >>> p = pd.DataFrame({"z": z, "nu": nu, "vx": 0.2 + 0 * z})
    >>> r = trapped_from_profile(p, area=10 * math.pi / 6)        # ... on 10 π/6 d²: 0.5 sphere
    >>> round(r["n_trapped_mean"], 2), round(r["u_trapped"], 3)
    (0.5, 0.2)
    """
    z = np.asarray(profile["z"], float)
    dz = float(np.median(np.diff(z)))
    m = z < z_max
    nu = np.nan_to_num(np.asarray(profile["nu"], float)[m])
    vx = np.nan_to_num(np.asarray(profile["vx"], float)[m])
    vol = float(nu.sum() * dz)
    out = {"n_trapped_mean": vol * area / (math.pi / 6),
           "u_trapped": float((nu * vx).sum() * dz / vol) if vol > 0 else float("nan")}
    if "nu_se" in getattr(profile, "columns", ()):
        se = np.nan_to_num(np.asarray(profile["nu_se"], float)[m])
        out["n_trapped_se"] = float(se.sum() * dz * area / (math.pi / 6))
    return out
