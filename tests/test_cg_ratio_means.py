"""Time means of the ratio fields (V, T, gamma_dot): the ratio of time means of their densities.

Synthetic particle data with answers known by hand (units d = rho_p = g = 1).
"""

import math

import numpy as np
import pandas as pd

from harness.cg.combine import combine_frames
from harness.cg.fields import RATIO_FIELDS
from harness.coarse_grain import CGAccumulator, CGSpec
from harness.snapshot import validate_arrays

M1 = math.pi / 6  # mass of a unit-diameter sphere


def snap(pos, vel, t):
    pos, vel = np.asarray(pos, float), np.asarray(vel, float)
    n = len(pos)
    return validate_arrays(dict(time=float(t), box=np.array([10.0, 10.0, 40.0]), periodic=np.array([True, True, False]),
                                pos=pos, vel=vel, omega=np.zeros((n, 3)), radius=np.full(n, 0.5),
                                mass=np.full(n, M1), fixed=np.zeros(n, bool)))


def layer(z, u, rng, n=40):
    xy = rng.uniform(0, 10, (n, 2))
    return np.column_stack([xy, np.full(n, z)]), np.column_stack([np.full(n, u), np.zeros((n, 2))])


def test_a_point_empty_in_some_snapshots_has_its_mean_velocity():
    """A lone sphere at z = 15 in every other snapshot, moving at 3: at w = 0.1 the grid point
    z = 15 sees mass only then. The mean of per-snapshot ratios was NaN there (half the snapshots
    have no mass within 6.8 w); the ratio of time means is the sphere's own velocity, 3, and its
    temperature 0 (one sphere has no fluctuation about its own velocity)."""
    rng = np.random.default_rng(3)
    z = np.linspace(4.0, 16.0, 121)
    acc = CGAccumulator(CGSpec(w=0.1, points=z.size), z=z)
    for t in range(10):
        pos, vel = layer(5.0, 1.0 + 0.1 * t, rng)
        if t % 2 == 0:
            pos, vel = np.vstack([pos, [[5.0, 5.0, 15.0]]]), np.vstack([vel, [[3.0, 0.0, 0.0]]])
        acc.add(snap(pos, vel, t))
    df = acc.frame()
    k = int(np.argmin(abs(z - 15.0)))
    assert df["nu"][k] > 0
    assert abs(df["vx"][k] - 3.0) < 1e-9 and abs(df["T"][k]) < 1e-9  # a single sphere: exact to roundoff
    assert np.isfinite(df["vx_se"][k]) and np.isfinite(df["gamma_dot"][k])
    # between the layer and the lone sphere (10 d from both, ~100 w) there is no mass: NaN, as before
    assert np.isnan(df["vx"][int(np.argmin(abs(z - 10.0)))])
    # no NaN wherever the mean density is resolved
    resolved = df["rho"] > 1e-10 * df["rho"].max()
    for f in RATIO_FIELDS:
        assert df[f][resolved].notna().all(), f


def test_ratio_standard_error_equals_the_velocity_series_error_at_constant_density():
    """Same positions in every snapshot (rho constant in time), every sphere moving at u_t: V = u_t
    at every z, so the delta-method error of <rho V>/<rho> must be the naive standard error of the
    series u_t itself (linear: exact), std(u_t)/sqrt(n) with n = 6 < 8 snapshots."""
    rng = np.random.default_rng(4)
    pos, _ = layer(5.0, 0.0, rng, n=60)
    u = np.array([1.0, 1.4, 0.7, 1.1, 1.9, 0.8])
    z = np.linspace(4.0, 6.0, 11)
    acc = CGAccumulator(CGSpec(w=0.5, points=z.size), z=z)
    for t, ut in enumerate(u):
        acc.add(snap(pos, np.column_stack([np.full(len(pos), ut), np.zeros((len(pos), 2))]), t))
    df = acc.frame()
    expect = np.std(u, ddof=1) / math.sqrt(u.size)
    assert np.allclose(df["vx"], u.mean(), rtol=1e-12)
    # finite-difference linearization: relative error ~ 1e-6 (eps) x fluctuation / mean
    assert np.allclose(df["vx_se"], expect, rtol=1e-5)


def test_combining_parts_gives_the_ratio_of_the_combined_time_means():
    """Two partial averages combined (harness.cg.combine) equal one average over all snapshots:
    exactly for V and T (weights n_i rho_i), and for gamma_dot to second order in the part-to-part
    differences (here a few per cent of gamma_dot: 1e-2 relative)."""
    rng = np.random.default_rng(5)
    z = np.linspace(3.0, 9.0, 25)
    snaps = []
    for t in range(12):
        parts = [layer(zl, 0.5 * zl + 0.05 * rng.normal(), rng, n=30 + 5 * (t % 3)) for zl in (4.0, 5.0, 6.0, 7.0)]
        pos = np.vstack([p for p, _ in parts])
        vel = np.vstack([v for _, v in parts]) + rng.normal(0, 0.2, (len(pos), 3))
        snaps.append(snap(pos, vel, t))

    def avg(ss):
        a = CGAccumulator(CGSpec(w=0.7, points=z.size), z=z)
        for s in ss:
            a.add(s)
        return a.frame()

    whole = avg(snaps)
    comb = combine_frames([avg(snaps[:5]), avg(snaps[5:])])
    for f in ("vx", "vy", "T", "Txx", "Tzz"):
        assert np.allclose(comb[f], whole[f], rtol=1e-10, atol=1e-12), f
    assert np.allclose(comb["nu"], whole["nu"], rtol=1e-12)
    assert np.allclose(comb["gamma_dot"], whole["gamma_dot"], rtol=1e-2)
    assert isinstance(comb, pd.DataFrame) and comb.attrs["n_snapshots"] == 12


def test_every_profile_column_is_documented_with_how_it_is_time_averaged():
    """docs/profiles.md lists each CG field once, as a ratio exactly when the code forms it as one."""
    import re
    from pathlib import Path

    from harness.cg.fields import FIELDS

    text = (Path(__file__).resolve().parents[1] / "docs" / "profiles.md").read_text()
    rows = dict(re.findall(r"^\| `(\w+)` \| (\w+) \|", text, flags=re.M))
    assert set(FIELDS) <= set(rows), set(FIELDS) - set(rows)
    for f in FIELDS:
        assert (rows[f] == "ratio") == (f in RATIO_FIELDS), f
