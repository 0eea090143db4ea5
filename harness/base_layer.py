"""The glued base of a scene: generated once, measured, and described the same way to both sides.

Units d = ρ_p = g = 1. The bumpy base is one layer of fixed spheres of diameter d, centres at
z = d/2, on the l_x × l_y floor (periodic in x, and in y unless the scene has sidewalls, where
the centres keep 0.5 d from the walls). This module is the one home of

- the layout (`relax_base`): random positions from the scene's seed, then overlaps pushed apart
  (random sequential addition jams below the paper's area fraction of 0.707, hence the
  relaxation). Both engines receive its coordinates (`generate`): LAMMPS writes them into its
  data file, the YADE script gets them as a parameter; neither regenerates them. The random
  stream continues after the base (``rng_state``), so the flowing spheres' lattice jitter and
  velocities are also the same in both engines.
- its measurement (`mean_edge_gap`): the mean edge-to-edge gap l between neighbouring glued
  spheres, neighbours = the Delaunay edges of their centres in the base plane (periodic images
  included), and the bumpiness EKT's Richman base conditions use, sin ψ = (d + l)/(2d)
  (paper Sec. 3, eq. 38; ``ekt_equations.md``). The paper states l = 0.4 d, ψ = 0.78 rad.

>>> from harness.scenarios import Scenario
>>> b = generate(Scenario(id="demo", en=0.7, theta=26.0, n_base=130))
>>> b.xy.shape, round(b.mean_edge_gap, 2), round(b.psi, 3)
((130, 2), 0.39, 0.768)
>>> generate(Scenario(id="demo", en=0.7, theta=26.0, n_base=130)).xy is b.xy  # generated once
True
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["BaseLayer", "generate", "relax_base", "mean_edge_gap", "psi_of_gap", "measured_gap", "key"]

#: Contact distance the relaxation pushes neighbours to (d): 1 + 5e-4, i.e. no overlap.
CLEAR = 1.0005
#: The relaxation stops when the largest overlap is below this (d) or after MAX_SWEEPS sweeps.
OVERLAP_TOL = 1e-3
MAX_SWEEPS = 20000


def relax_base(n: int, lx: float, ly: float, walls: bool, rng: np.random.Generator) -> np.ndarray:
    """(n, 2) x, y of the glued spheres: uniform at random, then overlaps pushed apart (half the
    overlap to each sphere of a pair per sweep, with a 1e-4 d jitter that breaks symmetric jams).
    Draws from ``rng`` in a fixed order: the stream it leaves is part of the scene."""
    if n == 0:
        return np.zeros((0, 2))
    ylo, yhi = (0.5, ly - 0.5) if walls else (0.0, ly)
    xy = np.column_stack([rng.uniform(0.0, lx, n), rng.uniform(ylo, yhi, n)])
    for _ in range(MAX_SWEEPS):
        d = xy[:, None, :] - xy[None, :, :]
        d[..., 0] -= lx * np.round(d[..., 0] / lx)
        if not walls:
            d[..., 1] -= ly * np.round(d[..., 1] / ly)
        r = np.sqrt((d**2).sum(-1))
        np.fill_diagonal(r, np.inf)
        ov = np.clip(CLEAR - r, 0.0, None)
        if ov.max() < OVERLAP_TOL:
            break
        push = (d / np.where(r > 1e-12, r, 1.0)[..., None] * (0.5 * ov)[..., None]).sum(1)
        xy += push + rng.normal(0.0, 1e-4, xy.shape)
        xy[:, 0] %= lx
        xy[:, 1] = np.clip(xy[:, 1], ylo, yhi) if walls else xy[:, 1] % ly
    return xy


def mean_edge_gap(xy: np.ndarray, radius: np.ndarray | float, box: tuple[float, float],
                  periodic: tuple[bool, bool]) -> float:
    """Mean edge-to-edge gap (d) between neighbouring glued spheres: over the Delaunay edges of
    their centres (periodic images included along periodic axes), centre distance minus the two
    radii, each neighbour pair once. NaN for fewer than three spheres."""
    from scipy.spatial import Delaunay

    xy = np.asarray(xy, float)
    n = len(xy)
    if n < 3:
        return float("nan")
    r = np.broadcast_to(np.asarray(radius, float), (n,))
    shifts = [(i * box[0] if periodic[0] else 0.0, j * box[1] if periodic[1] else 0.0)
              for i in ((-1, 0, 1) if periodic[0] else (0,)) for j in ((-1, 0, 1) if periodic[1] else (0,))]
    shifts.sort(key=lambda s: (s != (0.0, 0.0)))  # the central copy first: indices 0..n-1
    pts = np.vstack([xy + np.array(s) for s in shifts])
    # Every Delaunay edge with an end in the central copy. An edge inside the central copy is one
    # neighbour pair; an edge that crosses the cell's boundary appears twice (from each end's
    # central copy), so it weighs 1/2 each time: weight = (ends in the central copy) / 2.
    edges = set()
    for simplex in Delaunay(pts).simplices:
        for a, b in ((0, 1), (1, 2), (0, 2)):
            i, j = sorted((int(simplex[a]), int(simplex[b])))
            if i < n:
                edges.add((i, j))
    e = np.array(sorted(edges))
    d = np.linalg.norm(pts[e[:, 0]] - pts[e[:, 1]], axis=1)
    wts = 0.5 * ((e[:, 0] < n).astype(float) + (e[:, 1] < n))
    return float(np.sum(wts * (d - r[e[:, 0] % n] - r[e[:, 1] % n])) / np.sum(wts))


def psi_of_gap(gap: float) -> float:
    """Richman's bumpiness ψ (rad) of a base of touching-diameter-d spheres with mean edge gap l:
    sin ψ = (d + l)/(2d), capped at π/2 (l ≥ d: the flowing sphere falls through)."""
    return math.asin(min(1.0, (1.0 + gap) / 2.0))


@dataclass(frozen=True)
class BaseLayer:
    """A scene's generated glued layer: ``xy`` (n, 2) centres at z = 0.5, its measured
    ``mean_edge_gap`` (d) and ``psi`` (rad), and the random stream's state after it
    (``rng_state``, numpy's PCG64 state dict: where the flowing spheres' draws continue)."""

    xy: np.ndarray
    mean_edge_gap: float
    psi: float
    rng_state: dict

    @property
    def n(self) -> int:
        return len(self.xy)

    def summary(self) -> dict[str, Any]:
        """Plain values for provenance and the report."""
        return {"n_base": self.n, "mean_edge_gap": self.mean_edge_gap, "psi": self.psi,
                "gap_definition": "mean over Delaunay neighbours of centre distance - d (periodic images)",
                "psi_definition": "sin psi = (d + l)/(2 d)"}


@lru_cache(maxsize=64)
def _generate(n: int, lx: float, ly: float, walls: bool, seed: int) -> BaseLayer:
    rng = np.random.default_rng(seed)
    xy = relax_base(n, lx, ly, walls, rng)
    xy.setflags(write=False)
    gap = mean_edge_gap(xy, 0.5, (lx, ly), (True, not walls)) if n >= 3 else float("nan")
    return BaseLayer(xy=xy, mean_edge_gap=gap, psi=psi_of_gap(gap) if math.isfinite(gap) else float("nan"),
                     rng_state=rng.bit_generator.state)


#: The measured gap of every base the scenario files use, so that building a scene's EKT model
#: does not regenerate its layer (the 1760-sphere base of the paper's sidewall scene takes ~2 min):
#: a table of this module's own deterministic output, checked against a fresh generation by the
#: tests (`measured_gap`, ``tests/test_base_layer.py``).
MEASURED_TABLE = Path(__file__).with_name("base_layers.json")


def key(scenario) -> str:
    """The layer's identity: what `generate` depends on."""
    return (f"n{int(scenario.n_base)}-lx{float(scenario.lx):g}-ly{float(scenario.ly):g}"
            f"-{'walls' if scenario.sidewalls else 'periodic'}-seed{int(scenario.seed)}")


@lru_cache(maxsize=1)
def _table() -> dict[str, dict]:
    return json.loads(MEASURED_TABLE.read_text()) if MEASURED_TABLE.exists() else {}


def measured_gap(scenario) -> float:
    """The mean edge gap (d) of ``scenario``'s generated layer: from `MEASURED_TABLE` when the
    layer is listed there, else generated and measured (NaN for fewer than three spheres)."""
    row = _table().get(key(scenario))
    return float(row["mean_edge_gap"]) if row else generate(scenario).mean_edge_gap


def table_row(layer: BaseLayer) -> dict[str, Any]:
    """A `MEASURED_TABLE` row: the measurement and a digest of the coordinates."""
    return {**layer.summary(), "xy_sha256": hashlib.sha256(np.ascontiguousarray(layer.xy).tobytes()).hexdigest()}


def generate(scenario) -> BaseLayer:
    """The glued layer of ``scenario`` (its n_base, l_x, l_y, sidewalls and seed), generated once
    per process and shared by every caller."""
    return _generate(int(scenario.n_base), float(scenario.lx), float(scenario.ly), bool(scenario.sidewalls),
                     int(scenario.seed))


def continue_stream(layer: BaseLayer) -> np.random.Generator:
    """A generator positioned where the base's draws ended (the flowing spheres draw from it)."""
    rng = np.random.default_rng()
    rng.bit_generator.state = layer.rng_state
    return rng


def n_base_for_gap(target: float, lx: float, ly: float, walls: bool = False, seed: int = 1) -> tuple[int, float]:
    """The number of glued spheres whose generated layer (`generate` with this tile and seed)
    comes closest to the mean edge gap ``target`` (d), and the gap it reaches: a bisection on n
    (the gap falls as n grows, with a scatter of ~0.01 d from one random layout to the next),
    then the best of the seven n around it. What a scene that states a target gap needs.

    >>> n, gap = n_base_for_gap(0.4, 20.0, 10.0)
    >>> 120 <= n <= 135 and abs(gap - 0.4) < 0.02
    True
    """
    if not (0.0 < target < 1.0):
        raise ValueError(f"target gap must be in (0, 1) d (a gap of d lets a sphere fall through); got {target!r}")
    area = lx * ly

    def gap(n: int) -> float:
        return _generate(int(n), float(lx), float(ly), bool(walls), int(seed)).mean_edge_gap

    # a hexagonal layer of spacing d + l holds (2/√3) A/(d + l)² spheres; random ones need ~10 % more
    lo = max(3, int(0.8 * 2 / math.sqrt(3) * area / (1 + target) ** 2))
    hi = max(lo + 1, int(1.5 * 2 / math.sqrt(3) * area / (1 + target) ** 2))
    while gap(lo) < target and lo > 3:
        lo = max(3, lo // 2)
    while gap(hi) > target and hi < 4 * area:
        hi *= 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if gap(mid) > target else (lo, mid)
    best = min(range(max(3, lo - 3), hi + 4), key=lambda n: (abs(gap(n) - target), n))
    return best, gap(best)
