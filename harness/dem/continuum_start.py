"""A DEM start built from a continuum solution: the packing of ν(z), moving with u(z) and T(z).

Units d = ρ_p = g = 1 (z in d, u in (g d)^½, T in g d).

A paper-level DEM run spends 100–400 (d/g)^½ of flow reaching its steady state from rest, while
the continuum routes give the steady profiles' shape in seconds. This module turns a continuum
profile (z, ν, u, T from any route, base to free surface) into flowing spheres:

1. **Heights** are drawn from ν(z) (its cumulative ∫ν dz inverted at stratified quantiles), so
   the packing's hold-up and density profile are the continuum's; x and y are uniform (y kept
   ½ d from sidewalls). Every centre lies at or above the base plane z_b, ≥ 1 d above the
   glued centres (z = ½): no flowing sphere touches the base.
2. **No overlaps**: the random positions are pushed apart by a soft-sphere relaxation (each
   overlapping pair moved apart along its line of centres, pairs found with a periodic k-d tree)
   until no two centres are closer than 1 − `OVERLAP_TOL`. Where ν(z) is denser than a random
   packing can be made this way quickly (above ~0.55) the relaxation expands the layer a little;
   ``nu_generated`` (on ``z_generated``) reports the packing's own profile. Random, not a
   lattice: a lattice start would seed the layered (crystallized) state the 24° flows are prone to.
3. **Velocities**: u(z) along x plus Maxwellian fluctuations of variance T(z) per component;
   their sample mean over the packing is removed so the mean flow is u(z) exactly.

>>> import numpy as np
>>> z = np.linspace(1.5, 12.0, 50)
>>> nu = np.full_like(z, 0.45); u = 0.5 * (z - 1.5); T = np.full_like(z, 0.04)
>>> n = int(round(0.45 * 10.5 * 10 * 10 * 6 / np.pi))
>>> st = packing_from_profile(z, nu, u, T, n=n, lx=10.0, ly=10.0, z_b=1.5, walls=False, seed=3)
>>> len(st["pos"]) == n, st["min_distance"] >= 1 - OVERLAP_TOL, bool(st["pos"][:, 2].min() >= 1.5)
(True, True, True)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["packing_from_profile", "write_start_state", "OVERLAP_TOL"]

#: Overlap tolerated between two generated spheres, in d (LAMMPS and YADE resolve 1e-6 d
#: overlaps within one step at the harness's contact stiffness without a measurable kick).
OVERLAP_TOL = 1e-6
#: Relaxation steps before the packing is declared stuck.
MAX_RELAX_STEPS = 5000
#: Bin width (d) of the generated density profile ``nu_generated``.
PROFILE_BIN = 0.5


def _relax(P: np.ndarray, lx: float, ly: float, walls: bool, z_b: float) -> np.ndarray:
    """Push overlapping spheres apart until no pair is closer than 1 − OVERLAP_TOL."""
    big = 1e9  # a box size along the non-periodic axes that no pair can wrap around
    box = np.array([lx, big if walls else ly, big])
    ylo, yhi = (0.5, ly - 0.5) if walls else (0.0, ly)
    for _ in range(MAX_RELAX_STEPS):
        Q = P.copy()
        Q[:, 0] %= lx
        if not walls:
            Q[:, 1] %= ly
        pairs = cKDTree(Q, boxsize=box).query_pairs(1.0 - OVERLAP_TOL, output_type="ndarray")
        if len(pairs) == 0:
            return Q
        i, j = pairs[:, 0], pairs[:, 1]
        d = Q[i] - Q[j]
        d[:, 0] -= lx * np.round(d[:, 0] / lx)
        if not walls:
            d[:, 1] -= ly * np.round(d[:, 1] / ly)
        r = np.sqrt(np.sum(d * d, axis=1))
        r = np.where(r > 1e-12, r, 1e-12)
        push = (0.5 * (1.0 + 2e-3 - r) / r)[:, None] * d  # each sphere half of the way, a little past contact
        dP = np.zeros_like(Q)
        np.add.at(dP, i, push)
        np.add.at(dP, j, -push)
        P = Q + dP
        if walls:
            P[:, 1] = np.clip(P[:, 1], ylo, yhi)
        P[:, 2] = np.maximum(P[:, 2], z_b)
    raise RuntimeError(f"{len(P)} spheres still overlap after {MAX_RELAX_STEPS} relaxation steps")


def packing_from_profile(z, nu, u, T, *, n: int, lx: float, ly: float, z_b: float, walls: bool,
                         seed: int = 1) -> dict[str, Any]:
    """Positions and velocities of ``n`` flowing spheres distributed like the continuum profile.

    ``z`` ascending from the base plane ``z_b`` (d) to the free surface; ``nu``, ``u``, ``T`` on it.
    Returns ``pos`` (n × 3, snapshot frame: x periodic in [0, l_x), y across, z up), ``vel``
    (n × 3), ``z_generated`` and ``nu_generated`` (the packing's density profile in bins of
    `PROFILE_BIN`), ``holdup`` (n π/6 / (l_x l_y)) and ``min_distance`` between centres.
    """
    z, nu, u, T = (np.asarray(a, float) for a in (z, nu, u, T))
    if z.ndim != 1 or z.size < 2 or not np.all(np.diff(z) > 0):
        raise ValueError("z must be a strictly increasing 1-D profile of at least 2 points")
    for name, a in (("nu", nu), ("u", u), ("T", T)):
        if a.shape != z.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite and on the z grid ({z.size} points)")
    if np.any(nu < 0) or np.any(nu >= 0.74) or not np.any(nu > 0):
        raise ValueError("nu must satisfy 0 <= nu < 0.74 (the densest packing) and be > 0 somewhere")
    if np.any(T < 0):
        raise ValueError("T must be >= 0")
    if not (n >= 1 and lx > 0 and ly > 1 and z[0] >= z_b - 1e-9):
        raise ValueError("need n >= 1, lx > 0, ly > 1 and the profile starting at or above z_b")
    rng = np.random.default_rng(seed)
    fine = np.linspace(z[0], z[-1], 50 * z.size)
    nu_f = np.interp(fine, z, nu)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (nu_f[1:] + nu_f[:-1]) * np.diff(fine))])
    q = (np.arange(n) + rng.uniform(0.0, 1.0, n)) / n * cum[-1]  # stratified quantiles of ∫ν dz
    zs = np.maximum(np.interp(q, cum, fine), z_b)
    ylo, yhi = (0.5, ly - 0.5) if walls else (0.0, ly)
    P = np.column_stack([rng.uniform(0.0, lx, n), rng.uniform(ylo, yhi, n), zs])
    P = _relax(P, lx, ly, walls, z_b)
    v = rng.normal(0.0, 1.0, (n, 3))
    zc = P[:, 2]
    v *= np.sqrt(np.interp(zc, z, T))[:, None]
    v -= v.mean(axis=0)
    v[:, 0] += np.interp(zc, z, u)
    edges = np.arange(z_b, zc.max() + PROFILE_BIN + 1e-9, PROFILE_BIN)
    hist = np.histogram(zc, edges)[0]
    return {"pos": P, "vel": v, "z_generated": 0.5 * (edges[1:] + edges[:-1]),
            "nu_generated": hist * (math.pi / 6.0) / (lx * ly * PROFILE_BIN),
            "holdup": n * (math.pi / 6.0) / (lx * ly), "min_distance": _min_distance(P, lx, ly, walls)}


def _min_distance(P: np.ndarray, lx: float, ly: float, walls: bool) -> float:
    """Smallest centre distance among ``P`` (periodic in x, and in y without walls)."""
    box = np.array([lx, 1e9 if walls else ly, 1e9])
    Q = P.copy()
    Q[:, 0] %= lx
    if not walls:
        Q[:, 1] %= ly
    d, _ = cKDTree(Q, boxsize=box).query(Q, k=2)
    return float(d[:, 1].min())


def write_start_state(scenario, profile, path, seed: int | None = None) -> dict[str, Any]:
    """The start state of ``scenario`` (its effective scene at a level) built from a continuum
    ``profile`` (mapping with z, nu, u, T): the scene's glued layer (`harness.base_layer`, centres
    at z = ½) and the flowing packing (`packing_from_profile`, z_b = 1.5), written atomically to
    ``path`` as the ``.npz`` a run imports (`harness.dem.run.StateStart`). Returns a summary
    (spheres, hold-up, the generated density profile's peak, the smallest centre distance)."""
    import io

    from continuum.fileio import atomic_write_bytes
    from harness import base_layer

    layer = base_layer.generate(scenario)
    base = np.asarray(layer.xy, float).reshape(-1, 2)
    st = packing_from_profile(profile["z"], profile["nu"], profile["u"], profile["T"], n=scenario.n_flowing,
                              lx=scenario.lx, ly=scenario.ly, z_b=1.5, walls=bool(scenario.sidewalls),
                              seed=scenario.seed if seed is None else seed)
    bpos = np.column_stack([base, np.full(len(base), 0.5)]) if len(base) else np.zeros((0, 3))
    pos = np.vstack([bpos, st["pos"]])
    vel = np.vstack([np.zeros_like(bpos), st["vel"]])
    fixed = np.concatenate([np.ones(len(bpos), bool), np.zeros(len(st["pos"]), bool)])
    buf = io.BytesIO()
    np.savez(buf, pos=pos, vel=vel, omega=np.zeros_like(pos), fixed=fixed, time=np.float64(0.0), step=np.int64(0))
    atomic_write_bytes(path, buf.getvalue())
    return {"n_flowing": int(len(st["pos"])), "n_base": int(len(bpos)), "holdup": st["holdup"],
            "nu_generated_max": float(np.max(st["nu_generated"])), "min_distance": st["min_distance"],
            "h_generated": float(st["pos"][:, 2].max() + 0.5)}
