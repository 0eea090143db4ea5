"""The base plane as the flow sees it: glued spheres plus flowing spheres trapped among them.

Synthetic arrangements with a known answer for the measurement, then the committed paper-level
entries (real LAMMPS end states) for what it finds."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from harness.dem import base_plane as bp

ROOT = Path(__file__).resolve().parents[1] / "validation" / "results"


def _triangular(a: float, n: int) -> tuple[np.ndarray, tuple[float, float]]:
    h = a * math.sqrt(3) / 2
    pts = np.array([[i * a + (j % 2) * a / 2, j * h, 0.5] for i in range(n) for j in range(n)])
    return pts, (n * a, n * h)  # n even: the lattice is periodic in the box


def test_a_sphere_in_every_hole_of_a_triangular_base_gives_the_gap_written_out():
    """Glued spheres on a triangular lattice of spacing a, a trapped sphere at the centroid of each
    triangle (two per lattice point, at ± h/3 beside the midpoint above it): together they form a
    triangular lattice of spacing a/√3, so the effective gap is a/√3 − 1 against a − 1."""
    a, n = 1.9, 6
    glued, box = _triangular(a, n)
    h = a * math.sqrt(3) / 2
    holes = np.vstack([glued + [a / 2, h / 3, 0.0], glued + [a / 2, -h / 3, 0.0]])
    holes[:, 0] %= box[0]
    holes[:, 1] %= box[1]
    pos = np.vstack([glued, holes, [[0.3, 0.3, 1.2]]])  # and one sphere resting on top: not trapped
    fixed = np.r_[np.ones(len(glued), bool), np.zeros(len(holes) + 1, bool)]
    r = bp.effective_base(pos, fixed, box, (True, True))
    assert (r["n_glued"], r["n_trapped"]) == (n * n, 2 * n * n)
    assert r["gap_glued"] == pytest.approx(a - 1, abs=1e-9)
    assert r["gap_effective"] == pytest.approx(a / math.sqrt(3) - 1, abs=1e-9)
    assert r["psi_effective"] < r["psi_glued"]  # the filled base is smoother


def test_the_trapped_number_from_a_profile_is_the_integral_of_nu():
    z = np.linspace(0, 4, 401)
    dz = z[1] - z[0]
    nu = 0.3 * np.exp(-0.5 * ((z - 0.5) / 0.1) ** 2) + 0.5 * (z > 1.3)  # a trapped peak and the flow above
    p = pd.DataFrame({"z": z, "nu": nu, "vx": np.where(z < 1, 0.4, 3.0)})
    area = 200.0
    r = bp.trapped_from_profile(p, area)
    expect = 0.3 * 0.1 * math.sqrt(2 * math.pi) * area / (math.pi / 6)  # the Gaussian's integral, by hand
    assert r["n_trapped_mean"] == pytest.approx(expect, rel=2 * dz)  # rectangle rule on a 0.01 d grid
    assert r["u_trapped"] == pytest.approx(0.4)


def _planes():
    for p in sorted((ROOT / "dem_paper").glob("*/*/base_plane.json")):
        yield p.parent, json.loads(p.read_text()), json.loads((p.parent / "provenance.json").read_text())


def test_committed_paper_entries_measure_their_base_plane():
    rows = list(_planes())
    assert len(rows) >= 15  # every LAMMPS paper entry with a checkpoint
    for d, r, prov in rows:
        eff = prov["effective_scenario"]
        assert r["n_glued"] == eff["n_base"], d  # the glued spheres are all there, none else is fixed
        # one end state against the window's time mean: the count fluctuates like a Poisson number
        # (√47 ≈ 7 on the 130 base), so 3 √mean + 1 bounds their difference
        if "n_trapped_mean" in r:
            assert abs(r["n_trapped"] - r["n_trapped_mean"]) <= 3 * math.sqrt(r["n_trapped_mean"]) + 1, d


def test_the_paper_base_fills_its_holes_with_flowing_spheres():
    """On the paper's 0.4 d base (130 glued) flowing spheres fall into the gaps and sit on the floor;
    the base plane the flow meets is then much smoother than the glued layer (measured: ~47
    trapped, effective gap ~0.18 d against 0.39 d); on the 180-sphere base few fit (~10)."""
    seen = {130: [], 180: []}
    for d, r, prov in _planes():
        nb = prov["effective_scenario"]["n_base"]
        if nb in seen and not prov["effective_scenario"]["sidewalls"]:
            seen[nb].append(r)
    assert len(seen[130]) >= 6 and len(seen[180]) >= 6
    for r in seen[130]:
        assert r["n_trapped"] > 25 and r["gap_effective"] < r["gap_glued"] - 0.1
    assert max(r["n_trapped"] for r in seen[180]) < min(r["n_trapped"] for r in seen[130])


def test_the_trapped_base_variant_gives_richman_the_filled_planes_gap():
    from validation.stage_compare import base_values
    from validation.stage_continuum import dem_bc_changes

    dem = {"u_b_sharp": 1.1, "Q_b_sharp": 0.4, "base_plane": {"gap_effective": 0.175}}
    v = dem_bc_changes(None, base_values(dem))
    assert v["full_pressure top, trapped-base psi"] == {"top": "full_pressure", "edge_gap": 0.175}
    assert v["DEM base"]["u_b_measured"] == 1.1  # the other variants are unchanged by it
    assert "full_pressure top, trapped-base psi" not in dem_bc_changes(None, base_values({**dem, "base_plane": {}}))
