"""The stopping rule's slab profiles (`harness.dem.profiles`): T between sidewalls is a fluctuation
about the local mean velocity, not about the channel's spanwise mean.

Synthetic particles (units d = ρ_p = g = 1): a uniform random packing of spheres of diameter 1 in
a channel, velocity = a shear u_x(y) plus Gaussian thermal noise of known temperature T0 per
component. Without sidewalls (y periodic) the same particles must give what they gave before
(fluctuations about the slab mean: T0 plus the spanwise variance of u_x, /3).
"""

from __future__ import annotations

import numpy as np
import pytest

from harness.dem import profiles
from harness.snapshot import validate_arrays

LX, LY, N = 10.0, 40.0, 6000
T0 = 0.01
SHEAR = 0.1  # du_x/dy across the channel


def _channel(walls: bool, seed: int = 0):
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(0, LX, N), rng.uniform(0, LY, N), rng.uniform(2.0, 12.0, N)])
    vel = rng.normal(0.0, np.sqrt(T0), (N, 3))
    vel[:, 0] += SHEAR * pos[:, 1]
    fixed = np.zeros(N, bool)
    fixed[:150] = True  # a "base": glued spheres count in nu, not in u and T
    pos[:150, 2] = 0.5
    vel[:150] = 0.0
    arrays = dict(time=0.0, box=np.array([LX, LY, 40.0]), periodic=np.array([True, not walls, False]), pos=pos,
                  vel=vel, omega=np.zeros((N, 3)), radius=np.full(N, 0.5), mass=np.full(N, np.pi / 6),
                  fixed=fixed)
    return validate_arrays(arrays)


def _core_T(p) -> float:
    sel = (p["z"] > 4.0) & (p["z"] < 10.0)
    return float(np.mean(p["T"][sel]))


def test_sidewall_temperature_leaves_out_the_spanwise_shear():
    p = profiles.slab_profiles(_channel(walls=True))
    # Within a 2 d spanwise bin the shear still adds (SHEAR dy)^2 / 12 to <u_x'^2>, i.e. /3 to T
    # (a 1 d or 3 d bin would give 0.98 or 1.13 times this). The bias of a variance about a mean of
    # ~ 15 spheres per (bin, slab) is corrected; what is left is sampling noise: over seeds 0-3 the
    # core T scatters by 3 % about the expectation, hence 5 %.
    want = T0 + (SHEAR * profiles.SPANWISE_BIN) ** 2 / 12.0 / 3.0
    assert _core_T(p) == pytest.approx(want, rel=0.05)
    # about the channel's spanwise mean (the old definition) it would be T0 + SHEAR^2 (LY - 4)^2 / 36 = 37 T0
    assert _core_T(p) < 1.5 * T0
    # the wall bands are left out of the slab volume fraction too: uniform packing, same nu
    nu_walls = float(np.mean(p["nu"][(p["z"] > 4.0) & (p["z"] < 10.0)]))
    q = profiles.slab_profiles(_channel(walls=False))
    nu_periodic = float(np.mean(q["nu"][(q["z"] > 4.0) & (q["z"] < 10.0)]))
    assert nu_walls == pytest.approx(nu_periodic, rel=0.03)  # 3 %: sampling of 5400 vs 6000 spheres


def test_without_sidewalls_the_fluctuation_is_about_the_slab_mean():
    # y periodic: the whole width, the slab's mean; the shear across y is part of the fluctuation
    snap = _channel(walls=False)
    p = profiles.slab_profiles(snap)
    want = T0 + SHEAR**2 * LY**2 / 12.0 / 3.0  # variance of a uniform u_x(y) over LY, /3
    assert _core_T(p) == pytest.approx(want, rel=0.1)  # 10 %: sampling noise of 6000 spheres
    assert not p["walls"]
    # ... exactly the definition runs without sidewalls have always used (their committed records
    # and partial averages stay comparable): written out here, empty slabs (NaN) included
    edges = np.arange(0.0, 41.0, 1.0)
    z, r = snap.pos[:, 2][:, None], snap.radius[:, None]
    w = profiles._cap_integral(edges[None, 1:] - z, r) - profiles._cap_integral(edges[None, :-1] - z, r)
    wf, vf = w[~snap.fixed], snap.vel[~snap.fixed]
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_v = (wf[:, :, None] * vf[:, None, :]).sum(0) / wf.sum(0)[:, None]
        T = (wf * ((vf[:, None, :] - mean_v[None]) ** 2).sum(-1)).sum(0) / wf.sum(0) / 3.0
    assert np.array_equal(p["T"], T, equal_nan=True) and np.isnan(T[-1])
    assert np.array_equal(p["nu"], w.sum(0) / (LX * LY))


def test_slab_statistics_say_what_the_sidewall_temperature_is_about(tmp_path):
    from harness.snapshot import write_snapshot

    paths = []
    for i in range(4):
        s = _channel(walls=True, seed=i)
        paths.append(write_snapshot(tmp_path / f"snap_{i:06d}.npz", time=float(i), box=s.box, periodic=s.periodic,
                                    pos=s.pos, vel=s.vel, omega=s.omega, radius=s.radius, mass=s.mass,
                                    fixed=s.fixed))
    a = profiles.summarize(profiles.slab_stats(paths))
    assert a["T_about"] == profiles.T_ABOUT_SPANWISE_BINS
    old = dict(profiles.slab_stats(paths[:2]))
    old.pop("T_about")  # a chunk written before the field existed
    both = profiles.combine([old, profiles.slab_stats(paths[2:])])
    assert both["T_about"].startswith("mixed")


def test_slab_statistics_read_each_file_once_and_again_when_it_changes(tmp_path, monkeypatch):
    """The stopping rule reads the whole window after every segment: a file already read is not
    loaded again, the statistics are those of the files as they are now (a rewritten file, here
    with every flowing sphere 1 faster down the slope, is read anew), and equal the uncached ones."""
    import os

    from harness.snapshot import write_snapshot

    def write(i, du=0.0):
        s = _channel(walls=False, seed=i)
        vel = s.vel.copy()
        vel[~s.fixed.astype(bool), 0] += du
        return write_snapshot(tmp_path / f"snap_{i:06d}.npz", time=float(i), box=s.box, periodic=s.periodic,
                              pos=s.pos, vel=vel, omega=s.omega, radius=s.radius, mass=s.mass, fixed=s.fixed)

    paths = [write(i) for i in range(3)]
    loads = []
    real = profiles.load_snapshot
    monkeypatch.setattr(profiles, "load_snapshot", lambda p: loads.append(p) or real(p))
    first = profiles.slab_stats(paths)
    again = profiles.slab_stats(paths)
    assert repr(first) == repr(again) and len(loads) == 3  # the same numbers (NaN above the flow); nothing read
    plain = [profiles.slab_profiles(real(p)) for p in paths]
    assert np.allclose(first["u"], np.nanmean([p["u"] for p in plain], axis=0), equal_nan=True)
    write(1, du=1.0)
    os.utime(paths[1], ns=(1, 1))  # a new mtime even on a coarse clock
    moved = profiles.slab_stats(paths)
    assert len(loads) == 4
    core = np.isfinite(first["u"])
    assert np.allclose(np.array(moved["u"])[core], np.array(first["u"])[core] + 1.0 / 3.0)  # one file of three
