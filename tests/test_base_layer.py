"""One glued base for both engines and for EKT (`harness.base_layer`). Units d = ρ_p = g = 1."""

from __future__ import annotations

import ast
import json
import math
import re

import numpy as np
import pytest

from harness import base_layer
from harness.dem import contact
from harness.dem.lammps import inputs
from harness.scenarios import Scenario, load, load_all
from yade_scripts.generate import generate as yade_script

SCENES = [Scenario(id="a", en=0.7, theta=26.0, n_base=130),
          Scenario(id="b", en=0.5, theta=24.0),
          Scenario(id="c", en=0.7, theta=24.0, sidewalls=True, lx=10.0, ly=22.0, n_flowing=3056, n_base=196)]


def _yade_base(sc):
    c = contact.ContactParameters.from_restitution(sc.en, sc.kn, sc.mu, sc.mu_wall)
    text = yade_script(sc, "paper", c)
    line = next(ln for ln in text.splitlines() if ln.startswith("BASE_XY = "))
    return np.array(ast.literal_eval(line.split(" = ", 1)[1].split("  #")[0]))


def _lammps_base(sc):
    lines = inputs.data_file(sc).splitlines()
    i = lines.index("Atoms # sphere") + 2
    rows = [ln.split() for ln in lines[i:i + sc.n_base]]
    assert all(r[1] == str(inputs.BASE_TYPE) for r in rows)
    return np.array([[float(r[4]), float(r[5]), float(r[6])] for r in rows])


@pytest.mark.parametrize("sc", SCENES, ids=lambda s: s.id)
def test_both_engines_receive_the_same_base(sc):
    y = _yade_base(sc)
    lm = _lammps_base(sc)
    assert y.shape == (sc.n_base, 2)
    # LAMMPS's data file prints repr() of each coordinate, YADE's script the same floats: bit equal
    assert np.array_equal(y, lm[:, :2]) and np.all(lm[:, 2] == 0.5)
    assert np.array_equal(y, base_layer.generate(sc).xy)


def test_the_yade_script_no_longer_generates_a_base():
    c = contact.ContactParameters.from_restitution(0.7, 2e5, 0.45, 0.35)
    text = yade_script(SCENES[0], "paper", c)
    assert "def relax_base" not in text and "rng.bit_generator.state = BASE_RNG_STATE" in text


def test_the_flowing_spheres_continue_the_bases_stream():
    """The lattice jitter and velocities draw after the base: the same in both engines."""
    sc = SCENES[0]
    layer = base_layer.generate(sc)
    rng = base_layer.continue_stream(layer)
    first_jitter = rng.uniform(-0.03, 0.03, 3)
    st = inputs.initial_state(sc)
    assert st["pos"][0] - first_jitter == pytest.approx(np.array([0.5 * 20.0 / 18, 0.5 * 10.0 / 9, 1.6]), abs=1e-12)


def test_no_overlap_and_papers_gap_on_130_spheres():
    b = base_layer.generate(SCENES[0])
    d = b.xy[:, None, :] - b.xy[None, :, :]
    d[..., 0] -= 20.0 * np.round(d[..., 0] / 20.0)
    d[..., 1] -= 10.0 * np.round(d[..., 1] / 10.0)
    r = np.sqrt((d ** 2).sum(-1))
    np.fill_diagonal(r, np.inf)
    assert r.min() > 1.0 - base_layer.OVERLAP_TOL
    # the paper's stated l = 0.4 d (sin ψ = 0.7) within 0.02 d: 130 spheres on 200 d² reach 0.41
    assert abs(b.mean_edge_gap - 0.4) < 0.02


def test_mean_edge_gap_of_a_square_lattice():
    """Known answer: a square lattice of spacing a has Delaunay edges along the sides (length a)
    and one diagonal per square (a√2); per square: 2 sides + 1 diagonal."""
    a, n = 1.25, 8
    xy = np.array([[(i + 0.5) * a, (j + 0.5) * a] for i in range(n) for j in range(n)])
    # jitter breaks the co-circular degeneracy; the diagonals then form one per square
    xy += np.random.default_rng(3).normal(0, 1e-9, xy.shape)
    gap = base_layer.mean_edge_gap(xy, 0.5, (n * a, n * a), (True, True))
    assert gap == pytest.approx((2 * a + a * math.sqrt(2)) / 3 - 1.0, abs=1e-6)


def _all_scenes():
    from pathlib import Path

    from harness.scenarios import load_file

    return load_all() + [s for p in sorted(Path("validation/scenarios/variants").glob("*.toml")) for s in load_file(p)]


def test_the_measured_table_lists_every_base_and_matches_a_fresh_generation():
    table = json.loads(base_layer.MEASURED_TABLE.read_text())
    for sc in _all_scenes():
        if sc.n_base < 3:
            continue
        row = table[base_layer.key(sc)]
        if sc.n_base <= 500:  # the 1760-sphere base takes ~2 min: checked in the slow test below
            fresh = base_layer.table_row(base_layer.generate(sc))
            assert fresh["xy_sha256"] == row["xy_sha256"], sc.id
            assert fresh["mean_edge_gap"] == row["mean_edge_gap"]


@pytest.mark.slow
def test_the_largest_base_in_the_table_matches_a_fresh_generation():
    table = json.loads(base_layer.MEASURED_TABLE.read_text())
    for sc in _all_scenes():
        if sc.n_base > 500:
            assert base_layer.table_row(base_layer.generate(sc))["xy_sha256"] == table[base_layer.key(sc)]["xy_sha256"]


@pytest.mark.parametrize("sid, paper_gap", [("en0.7-th26", True), ("en0.7-th26-base180", False),
                                             ("en0.5-th24-walls10x22", False)])
def test_ekt_uses_the_scenes_own_base(sid, paper_gap):
    from harness.scenarios import get

    sc = get(sid)
    gap = base_layer.measured_gap(sc)
    m = sc.model()
    assert m.psi == pytest.approx(math.asin((1 + gap) / 2), rel=1e-12)
    # the printed ψ is a named variant
    assert sc.model(psi="printed").psi == pytest.approx(math.asin(0.7), rel=1e-12)
    if paper_gap:  # the matrix's 130 spheres: the paper's 0.4 d within a tenth of a gap
        assert gap == pytest.approx(0.4, abs=0.05) and m.psi == pytest.approx(math.asin(0.7), abs=0.02)
    else:  # 180 on 20 x 10 d, 196 on 10 x 22 d: much smoother than the paper's
        assert gap < 0.3 and m.psi < sc.model(psi="printed").psi - 0.05


def test_psi_source_is_checked():
    with pytest.raises(ValueError, match="psi must be one of measured, printed"):
        SCENES[0].model(psi="paper")


def test_a_target_gap_gives_the_number_of_glued_spheres_that_reaches_it(capsys):
    """`harness scenarios --base-for-gap`: the paper's 0.4 d on the matrix tile; the answer is
    the best of its neighbours (the gap falls with n, with a ~0.01 d scatter between layouts)."""
    from harness.cli import main

    assert main(["scenarios", "--base-for-gap", "0.4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    n = out["n_base"]
    gaps = {k: base_layer._generate(k, 20.0, 10.0, False, 1).mean_edge_gap for k in range(n - 3, n + 4)}
    assert out["mean_edge_gap"] == gaps[n] and abs(gaps[n] - 0.4) == min(abs(g - 0.4) for g in gaps.values())
    assert abs(out["mean_edge_gap"] - 0.4) < 0.02 and out["psi"] == pytest.approx(math.asin(1.4 / 2), abs=0.02)
    assert main(["scenarios", "--base-for-gap", "1.2"]) == 2
    assert "target gap must be in (0, 1) d" in capsys.readouterr().err
