"""Coarse-graining against exact answers (paper Sec. 2.2, eqs. 5–17). Units d = rho_p = g = 1.

Expected values come from the physics (virial, momentum balance, moments of a Gaussian,
sampling statistics of a Maxwellian gas), never from this code's output.
"""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad, trapezoid
from scipy.special import ndtr

from harness import cli
from harness.coarse_grain import (CONTACT_FIELDS, FIELDS, BlockSeries, CGAccumulator, CGSpec, Lattice,
                                  coarse_grain_series, coarse_grain_snapshot, default_z, momentum_balance)
from harness.time_mean import mean_standard_error
from harness.snapshot import validate_arrays, write_snapshot

M1 = math.pi / 6  # mass of a unit-diameter sphere with rho_p = 1


def make(pos, vel=None, radius=0.5, mass=M1, fixed=None, box=(10.0, 10.0, 40.0), periodic=(1, 1, 0),
         contacts=None, **extra):
    pos = np.asarray(pos, float)
    n = len(pos)
    arrays = dict(time=0.0, box=np.asarray(box, float), periodic=np.asarray(periodic, bool), pos=pos,
                  vel=np.zeros((n, 3)) if vel is None else np.asarray(vel, float), omega=np.zeros((n, 3)),
                  radius=np.broadcast_to(radius, (n,)).astype(float),
                  mass=np.broadcast_to(mass, (n,)).astype(float),
                  fixed=np.zeros(n, bool) if fixed is None else np.asarray(fixed, bool))
    if contacts is not None:
        arrays.update(contacts)
    arrays.update(extra)
    return validate_arrays(arrays)


def contacts(rows):
    """rows of (id1, id2, force(3), contact_point(3), shift(3))."""
    if not rows:
        return dict(id1=np.zeros(0, int), id2=np.zeros(0, int), force=np.zeros((0, 3)),
                    contact_point=np.zeros((0, 3)), shift=np.zeros((0, 3)))
    i, j, f, c, s = zip(*rows)
    return dict(id1=np.array(i), id2=np.array(j), force=np.array(f, float), contact_point=np.array(c, float),
                shift=np.array(s, float))


def gauss(u, w):
    return np.exp(-0.5 * (u / w) ** 2) / (math.sqrt(2 * math.pi) * w)


# ----------------------------------------------------------------------------- homogeneous gas

def test_homogeneous_maxwellian_gas():
    rng = np.random.default_rng(1)
    n, box, w, T, U = 6000, (10.0, 10.0, 60.0), 1.5, 0.4, np.array([1.3, -0.4, 0.2])
    pos = rng.uniform(0, 1, (n, 3)) * box
    vel = U + rng.normal(0, math.sqrt(T), (n, 3))
    snap = make(pos, vel, box=box, contacts=contacts([]))
    z = np.array([15.0, 22.0, 30.0, 38.0, 45.0])  # >= 10 w from the open ends, >= 4.7 w apart
    f = coarse_grain_snapshot(snap, CGSpec(w=w, points=len(z)), z)
    A, Lz = box[0] * box[1], box[2]
    nu0 = n * M1 / (A * Lz)
    # sampling sd of sum V phi(z - z_i)/A for n uniform z_i: Var = n (E phi^2 - (E phi)^2)
    sd_nu = M1 / A * math.sqrt(n * (1 / (Lz * 2 * math.sqrt(math.pi) * w) - 1 / Lz**2))
    assert np.all(np.abs(f["nu"] - nu0) < 5 * sd_nu)
    assert np.allclose(f["rho"], f["nu"], rtol=1e-12)  # rho_p = 1
    phi = gauss(z[:, None] - pos[None, :, 2], w)
    neff_inv = (phi**2).sum(1) / phi.sum(1) ** 2  # 1/N_eff of the kernel weights at each point
    for k, c in enumerate(("vx", "vy", "vz")):
        assert np.all(np.abs(f[c] - U[k]) < 5 * np.sqrt(T * neff_inv))
    # E[T_cg] = T (1 - 1/N_eff) (fluctuations about the kernel-weighted mean); sd ~ T sqrt(2/(3 N_eff))
    expect = T * (1 - neff_inv)
    assert np.all(np.abs(f["T"] - expect) < 5 * T * np.sqrt(2 * neff_inv / 3))
    # no contacts: p is the kinetic pressure rho T; no shear, no energy flux on average
    assert np.allclose(f["p"], f["rho"] * f["T"], rtol=1e-10)
    assert np.all(np.abs(f["Qz"]) < 5 * f["rho"] * T**1.5 * np.sqrt(15 * neff_inv))


# ----------------------------------------------------------------------------- uniform shear, eq. 17

def sheared_lattice(gdot, a, h=0.1, box=(10.0, 10.0, 40.0)):
    """Levels every h in z; each level has 6 particles with C = ±a e_x, ±a e_y, ±a e_z on top of
    u = gdot z e_x: per level mean C = 0, <C_a C_b> = a^2/3 delta_ab, T = a^2/3."""
    rng = np.random.default_rng(2)
    zs = (np.arange(int(box[2] / h)) + 0.5) * h
    dirs = np.vstack([np.eye(3), -np.eye(3)]) * a
    pos, vel = [], []
    for z in zs:
        for d in dirs:
            pos.append([rng.uniform(0, box[0]), rng.uniform(0, box[1]), z])
            vel.append(d + [gdot * z, 0, 0])
    return make(pos, vel, radius=0.05, mass=1.0, box=box, contacts=contacts([])), 6 / (h * box[0] * box[1])


@pytest.mark.parametrize("w", [0.5, 1.0, 2.0])
def test_uniform_shear_kinetic_stress_and_scale_correction(w):
    gdot, a = 0.8, 0.6
    snap, rho0 = sheared_lattice(gdot, a)
    z = np.linspace(15, 25, 11)  # >= 7.5 w from the ends of the lattice
    raw = coarse_grain_snapshot(snap, CGSpec(w=w), z)
    cor = coarse_grain_snapshot(snap, CGSpec(w=w, correct_scale=True), z)
    # the Gaussian sum over levels spaced h << w is exact up to exp(-2 pi^2 w^2/h^2) (Poisson summation)
    tol = dict(rtol=1e-9, atol=1e-12)
    assert np.allclose(raw["rho"], rho0, **tol)
    assert np.allclose(raw["vx"], gdot * z, **tol)
    assert np.allclose(raw["gamma_dot"], gdot, **tol)
    # the kernel's z-variance w^2 turns the mean shear into apparent xx "temperature": rho gdot^2 w^2
    assert np.allclose(raw["sxx"], rho0 * (a * a / 3 + gdot**2 * w * w), **tol)
    assert np.allclose(raw["szz"], rho0 * a * a / 3, **tol)
    assert np.allclose(raw["sxz"], 0, atol=1e-9 * rho0)
    assert np.allclose(raw["T"], a * a / 3 + gdot**2 * w * w / 3, **tol)  # eq. 17 on the trace
    # corrected: no w-dependence left
    assert np.allclose(cor["sxx"], rho0 * a * a / 3, **tol)
    assert np.allclose(cor["T"], a * a / 3, **tol)
    assert np.allclose(cor["p"], rho0 * a * a / 3, **tol)
    assert np.allclose(cor["syy"], raw["syy"], **tol)


def test_kinetic_energy_flux_exact():
    """Levels every h; three unit masses per level with C_z = 2a, -a, -a (zero mean) on top of
    V = (gdot z, 0, 0.3): 1/2 sum m C^2 C_z psi = rho a^3 exactly (the shear part cancels per level)."""
    gdot, a, h, box = 0.5, 0.4, 0.1, (10.0, 10.0, 40.0)
    rng = np.random.default_rng(4)
    pos, vel = [], []
    for z in (np.arange(int(box[2] / h)) + 0.5) * h:
        for cz in (2 * a, -a, -a):
            pos.append([rng.uniform(0, 10), rng.uniform(0, 10), z])
            vel.append([gdot * z, 0.0, 0.3 + cz])
    snap = make(pos, vel, radius=0.05, mass=1.0, box=box, contacts=contacts([]))
    z = np.linspace(15, 25, 21)
    f = coarse_grain_snapshot(snap, CGSpec(w=1.0), z)
    rho0 = 3 / (h * box[0] * box[1])
    assert np.allclose(f["vz"], 0.3, rtol=1e-9)
    assert np.allclose(f["Qz"], rho0 * a**3, rtol=1e-9)
    # <C_z^2> = 2 a^2 per level, <C_x^2> = gdot^2 w^2 from the kernel (w = 1), T = trace / 3
    assert np.allclose(f["T"], (2 * a * a + gdot**2) / 3, rtol=1e-9)


@pytest.mark.parametrize("method", ["auto", "direct"])
def test_collisional_energy_flux_pair_and_galilean_invariance(method):
    w, box = 0.6, (10.0, 10.0, 30.0)
    ri, b = np.array([3.0, 4.0, 6.0]), np.array([0.3, -0.2, 0.9])
    b *= 0.98 / np.linalg.norm(b)
    rj = ri - b
    vi, vj = np.array([1.0, 0.2, -0.5]), np.array([0.4, -0.1, 0.8])
    F = np.array([0.3, 0.1, 2.5])
    rows = contacts([(0, 1, F, ri - b / 2, [0, 0, 0])])
    z = np.linspace(2, 10, 161)
    f = coarse_grain_snapshot(make([ri, rj], [vi, vj], box=box, contacts=rows), CGSpec(w=w, method=method), z)
    A, m = box[0] * box[1], M1
    for k in (40, 75, 80, 85, 120):
        gi, gj = gauss(z[k] - ri[2], w), gauss(z[k] - rj[2], w)
        V = (vi * gi + vj * gj) / (gi + gj)
        Ci, Cj = vi - V, vj - V
        qk = 0.5 * m * (Ci @ Ci * Ci[2] * gi + Cj @ Cj * Cj[2] * gj) / A
        qc = F @ (0.5 * (vi + vj) - V) * b[2] * line_integral(z[k], ri[2], rj[2], w) / A
        assert f["Qz"][k] == pytest.approx(qk + qc, rel=1e-9, abs=1e-14)
    U = np.array([5.0, -3.0, 2.0])
    g = coarse_grain_snapshot(make([ri, rj], [vi + U, vj + U], box=box, contacts=rows), CGSpec(w=w, method=method), z)
    for k in ("T", "p", "sxx", "szz", "sxz", "Qz", "gamma_dot"):
        assert np.allclose(g[k], f[k], rtol=1e-8, atol=1e-12), k
    assert np.allclose(g["vx"] - U[0], f["vx"], rtol=1e-10)


# ----------------------------------------------------------------------------- contact stress

def line_integral(zq, z0, z1, w):
    """∫_0^1 phi_w(zq - z0 + s (z0 - z1)) ds by adaptive quadrature (independent of the code's erf)."""
    return quad(lambda s: gauss(zq - z0 + s * (z0 - z1), w), 0, 1, epsabs=1e-14, epsrel=1e-12)[0]


@pytest.mark.parametrize("method", ["auto", "direct"])
@pytest.mark.parametrize("bz", [0.9, 0.3, 1e-2, 3.3e-5, 3.1e-5, 1e-7, 0.0])  # both sides of |b_z| = 1e-4 w
def test_pair_contact_line_integral_and_virial(bz, method):
    w, box = 0.5, (10.0, 10.0, 40.0)
    ri = np.array([9.8, 3.0, 5.0])
    b = np.array([0.6, 0.2, bz])  # b = r_i - r_j
    b *= 0.98 / np.linalg.norm(b)
    rj = ri - b
    # put j in the cell: wrapped across x, so the touching image is pos[j] + shift
    shift = np.array([box[0], 0.0, 0.0]) if rj[0] < box[0] else np.array([-box[0], 0.0, 0.0])
    rj_wrapped = rj - shift
    F = np.array([0.7, -0.3, 1.9])  # force on i from j
    snap = make([ri, rj_wrapped], box=box, contacts=contacts([(0, 1, F, ri - b / 2, shift)]))
    z = np.linspace(-3, 13, 321)  # h = w/10: small enough for the cached lattice table of "auto"
    assert Lattice.fits(z, w)  # so "auto" really exercises the lattice expansion here
    f = coarse_grain_snapshot(snap, CGSpec(w=w, method=method), z)
    A = box[0] * box[1]
    # virial: the z-integral of sigma^c_ab is F_a b_b / A (trapezoid of an analytic function varying
    # on the scale w, h = w/10: error ~ exp(-2 pi^2 (w/h)^2), nil)
    for comp, (p, q) in {"sxx": (0, 0), "syy": (1, 1), "szz": (2, 2), "sxz": (0, 2)}.items():
        assert trapezoid(f[comp], z) == pytest.approx(F[p] * b[q] / A, rel=1e-9, abs=1e-13)
    # pointwise against quadrature of the line integral
    for zq in (4.0, 4.7, 5.0, 5.3, 6.5):
        k = int(np.argmin(np.abs(z - zq)))
        expect = F[2] * b[2] / A * line_integral(z[k], ri[2], rj[2], w)
        expect_xx = F[0] * b[0] / A * line_integral(z[k], ri[2], rj[2], w)
        assert f["szz"][k] == pytest.approx(expect, rel=1e-10, abs=1e-15)
        assert f["sxx"][k] == pytest.approx(expect_xx, rel=1e-10, abs=1e-15)


@pytest.mark.parametrize("order", ["flowing_first", "fixed_first", "wall"])
def test_fixed_contact_stress_ends_at_contact_point(order):
    w, box = 0.02, (10.0, 10.0, 40.0)
    rf, rb = np.array([2.0, 2.0, 1.45]), np.array([2.2, 2.0, 0.5])
    c = rb + 0.5 * (rf - rb) / np.linalg.norm(rf - rb)  # on the fixed sphere's surface
    F = np.array([0.2, 0.0, 3.0])  # on the flowing particle
    if order == "flowing_first":
        rows, fixed = [(0, 1, F, c, [0, 0, 0])], [False, True]
    elif order == "fixed_first":
        rows, fixed = [(1, 0, -F, c, [0, 0, 0])], [False, True]
    else:
        rows, fixed = [(0, -1, F, c, [0, 0, 0])], [False, True]
    snap = make([rf, rb], fixed=fixed, box=box, contacts=contacts(rows))
    z = np.linspace(0, 3, 3001)
    f = coarse_grain_snapshot(snap, CGSpec(w=w), z)
    a = rf - c
    A = box[0] * box[1]
    assert trapezoid(f["szz"], z) == pytest.approx(F[2] * a[2] / A, rel=1e-9)
    assert trapezoid(f["sxz"], z) == pytest.approx(F[0] * a[2] / A, rel=1e-9)
    # nothing below the contact point nor above the flowing centre (8 w away: phi < 1e-14)
    outside = (z < c[2] - 8 * w) | (z > rf[2] + 8 * w)
    assert np.max(np.abs(f["szz"][outside])) < 1e-12
    inside = (z > c[2] + 8 * w) & (z < rf[2] - 8 * w)
    assert np.allclose(f["szz"][inside], F[2] * a[2] / a[2] / A, rtol=1e-9)  # = F_z / A on the segment


def test_fixed_fixed_contacts_ignored():
    rows = [(0, 1, [0, 0, 5.0], [1.5, 1, 0.5], [0, 0, 0])]
    snap = make([[1, 1, 0.5], [2, 1, 0.5], [5, 5, 3]], fixed=[True, True, False], contacts=contacts(rows))
    f = coarse_grain_snapshot(snap, CGSpec(w=0.5, points=50, z_range=(0, 5)))
    assert np.all(f["szz"] == f["szz"]) and np.allclose(f["szz"] - f["rho"] * f["T"], 0, atol=1e-14)


# ----------------------------------------------------------------------------- momentum balance

@pytest.mark.parametrize("method", ["auto", "direct"])
def test_static_packing_momentum_balance(method):
    """Chains of touching spheres standing on fixed base spheres, in static equilibrium under
    g = (sin θ, 0, -cos θ): the force on each sphere from the one below carries the weight of all
    spheres from it upwards. Branches zig-zag (and wrap through the periodic x, y boundaries); one
    link is exactly horizontal and one nearly so (the Δz -> 0 path of the line integral)."""
    rng = np.random.default_rng(3)
    th = math.radians(26.0)
    g = np.array([math.sin(th), 0.0, -math.cos(th)])
    L = np.array([20.0, 10.0, 60.0])
    per = np.array([1.0, 1.0, 0.0])

    def wrap(p):
        return p - np.floor(p / L) * L * per

    pos, rad, mass, fixed, rows = [], [], [], [], []
    for c in range(12):
        chain, rs = [np.array([rng.uniform(0, L[0]), rng.uniform(0, L[1]), 0.5])], [0.5]
        n = int(rng.integers(3, 12))
        for k in range(n):
            nz = 0.0 if (c, k) == (0, 3) else (1e-7 if (c, k) == (1, 2) else rng.uniform(0.3, 1.0))
            d = np.array([rng.normal(), rng.normal(), 0.0])
            d *= math.sqrt(1 - nz * nz) / np.linalg.norm(d)
            d[2] = nz
            rs.append(rng.uniform(0.4, 0.6))
            chain.append(chain[-1] + 0.99 * (rs[-2] + rs[-1]) * d)
        m = (4 / 3) * math.pi * np.array(rs[1:]) ** 3
        i0 = len(pos)
        for k in range(1, n + 1):
            lo, hi = chain[k - 1], chain[k]
            cp = lo + rs[k - 1] / (rs[k - 1] + rs[k]) * (hi - lo)
            to_cell = wrap(hi) - hi  # id1 (upper) is stored wrapped: its frame is shifted by this
            shift = (lo + to_cell) - wrap(lo)  # pos[id2] + shift = lower image touching id1
            rows.append((i0 + k, i0 + k - 1, -g * m[k - 1:].sum(), cp + to_cell, shift))
        pos += [wrap(p) for p in chain]
        rad += rs
        mass += [1.0] + list(m)
        fixed += [True] + [False] * n
    snap = make(pos, radius=rad, mass=mass, fixed=fixed, box=L, contacts=contacts(rows), gravity=g)
    for w in (0.3, 1.0):
        z = np.linspace(0, 20, 401)
        f = coarse_grain_snapshot(snap, CGSpec(w=w, method=method), z)
        P = np.array(pos)
        flow = ~np.array(fixed)
        A = L[0] * L[1]
        # weight per area above z: W(z) = ∫_z^∞ rho dz' = sum m (1 - Phi((z - z_i)/w)) / A
        W = (np.array(mass)[flow][None, :] * ndtr(-(z[:, None] - P[flow, 2][None, :]) / w)).sum(1) / A
        base_cp = max(cp[2] for (i, j, F, cp, s) in rows if fixed[j])
        above = z > base_cp + 8 * w  # the boundary source at the base contact points has decayed
        # ∂_b sigma_ab = rho g_a integrated from the top: sigma_az(z) = -g_a W(z)
        assert np.allclose(f["szz"][above], -g[2] * W[above], rtol=1e-9, atol=1e-12)
        assert np.allclose(f["sxz"][above], -g[0] * W[above], rtol=1e-9, atol=1e-12)
        # and the derivative form: d sigma_zz/dz = rho g_z (central differences, error O(h^2 / w^2))
        dz = np.gradient(f["szz"], z)
        h = z[1] - z[0]
        scale = np.max(np.abs(f["rho"])) * abs(g[2])
        assert np.allclose(dz[above][1:-1], f["rho"][above][1:-1] * g[2], atol=2 * (h / w) ** 2 * scale)
        # at rest T = 0 wherever there is mass; far from all particles the ratio may be NaN
        # the same through the public helper on a DataFrame profile
        import pandas as pd

        mb = momentum_balance(pd.DataFrame({"z": z, **f}), g)
        assert np.allclose(mb["res_z"][above][1:-1], 0, atol=2 * (h / w) ** 2 * scale)
        assert np.allclose(mb["res_x"][above][1:-1], 0, atol=2 * (h / w) ** 2 * scale)
        live = f["rho"] > 1e-6 * f["rho"].max()
        assert np.allclose(f["T"][live], 0, atol=1e-14)
        assert np.all(np.isnan(f["T"][~live]) | (np.abs(f["T"][~live]) < 1e-14))


# ----------------------------------------------------------------------------- fast path

@pytest.mark.parametrize("w,periodic_z", [(1.0, False), (0.2, False), (3.0, False), (0.7, True)])
def test_lattice_expansion_equals_direct_sums(w, periodic_z):
    """The uniform-grid lattice expansion must reproduce the direct Gaussian/erf tables."""
    rng = np.random.default_rng(11)
    n, box = 400, (6.0, 6.0, 20.0 if periodic_z else 40.0)
    pos = rng.uniform(0, 1, (n, 3)) * box
    vel = rng.normal(0, 1, (n, 3)) + [2.0, 0, 0]
    fixed = rng.uniform(size=n) < 0.1
    rows = []
    for k in range(0, 300, 3):
        b = rng.normal(0, 1, 3)
        b *= 0.9 / np.linalg.norm(b)
        if k == 0:
            b[2] = 0.0
        pos[k + 1] = pos[k] - b
        sh = np.floor(pos[k + 1] / box) * box * ([1, 1, 1] if periodic_z else [1, 1, 0])
        pos[k + 1] -= sh
        rows.append((k, k + 1, rng.normal(0, 1, 3), pos[k] - 0.45 * b, sh))
    s = make(pos, vel, fixed=fixed, box=box, periodic=(1, 1, periodic_z), contacts=contacts(rows))
    z = np.linspace(-2.0, box[2] + 2.0, 157)
    a = coarse_grain_snapshot(s, CGSpec(w=w, correct_scale=True), z)
    b = coarse_grain_snapshot(s, CGSpec(w=w, correct_scale=True, method="direct"), z)
    for k in FIELDS:
        ok = np.isfinite(b[k]) & (b["rho"] > 1e-6 * b["rho"].max())  # ratios resolved in double
        # truncation of the expansion < 1e-16 of the peak per source; sums of ~1e3 sources
        assert np.allclose(a[k][ok], b[k][ok], rtol=0, atol=1e-11 * np.nanmax(np.abs(b[k]))), k


# ----------------------------------------------------------------------------- mass

@settings(max_examples=15, deadline=None)
@given(w=st.floats(0.05, 3.0), seed=st.integers(0, 2**16))
def test_mass_integral_independent_of_w(w, seed):
    rng = np.random.default_rng(seed)
    n = 200
    pos = rng.uniform(0, 1, (n, 3)) * [10, 10, 20]
    fixed = rng.uniform(size=n) < 0.2
    mass = rng.uniform(0.5, 2.0, n)
    snap = make(pos, mass=mass, fixed=fixed)
    h = w / 5  # trapezoid of a Gaussian sum with h <= w/5: error < 1e-12 (Poisson summation)
    z = np.arange(-10 * w, 20 + 10 * w + h, h)
    f = coarse_grain_snapshot(snap, CGSpec(w=w), z)
    assert trapezoid(f["rho"], z) == pytest.approx(mass[~fixed].sum() / 100.0, rel=1e-9)


# ----------------------------------------------------------------------------- yz mode

def test_yz_mode_matches_z_mode_when_y_periodic():
    rng = np.random.default_rng(5)
    n, box = 600, (8.0, 6.0, 16.0)
    pos = rng.uniform(0, 1, (n, 3)) * box
    rows = []
    for k in range(0, 200, 2):  # arbitrary short branches (stress is linear: geometry need not be real)
        b = rng.normal(0, 1, 3)
        b *= 0.95 / np.linalg.norm(b)
        pos[k + 1] = pos[k] - b
        pos[k + 1, 2] = np.clip(pos[k + 1, 2], 0, None)
        sh = np.floor(pos[k + 1] / box) * box * [1, 1, 0]
        pos[k + 1] -= sh
        rows.append((k, k + 1, rng.normal(0, 1, 3), pos[k] - 0.4 * b, sh))
    # static (v = 0): every field is linear in the kernel, so the spanwise average of the (y, z)
    # fields over a whole period must equal the z-resolved fields (velocity-dependent fields are
    # not linear: fluctuations about V(y, z) and about V(z) differ, and must)
    s = make(pos, box=box, periodic=(1, 1, 0), contacts=contacts(rows))
    z = np.linspace(2, 14, 25)
    fz = coarse_grain_snapshot(s, CGSpec(w=1.0), z)
    fyz = coarse_grain_snapshot(s, CGSpec(axis="yz", w=1.0), z)
    for k in ("nu", "rho", "p", "sxx", "syy", "szz", "sxz"):
        scale = np.max(np.abs(fz[k]))
        # particle fields: periodic trapezoid of a Gaussian sum (spectrally exact); contact fields:
        # 2-point Gauss–Legendre panels <= w/2 along the branch (relative error ~1e-5)
        assert np.allclose(fyz[k], fz[k], atol=1e-4 * scale, rtol=0), k


def test_yz_mode_sidewall_band_virial():
    box = (10.0, 20.0, 20.0)
    ri = np.array([5.0, 10.0, 6.0])
    b = np.array([0.3, 0.4, 0.8])
    b *= 0.97 / np.linalg.norm(b)
    F = np.array([0.5, 0.1, 2.0])
    s = make([ri, ri - b], box=box, periodic=(1, 0, 0), contacts=contacts([(0, 1, F, ri - b / 2, [0, 0, 0])]))
    z = np.linspace(0, 12, 601)
    f = coarse_grain_snapshot(s, CGSpec(axis="yz", w=0.5, wall_band=2.0), z)
    # the whole kernel lies inside the band y in [2, 18]: band average of ∫∫ sigma dy dz = F b / L_x
    assert trapezoid(f["szz"], z) == pytest.approx(F[2] * b[2] / (box[0] * 16.0), rel=1e-4)
    assert trapezoid(f["rho"], z) == pytest.approx(2 * M1 / (box[0] * 16.0), rel=1e-6)
    with pytest.raises(ValueError, match="periodic"):
        coarse_grain_snapshot(s, CGSpec(axis="z", w=0.5), z)


def test_yz_banded_sums_equal_dense_sums():
    """The tiled (8.5 w cut) evaluation used with sidewalls equals the dense products; at
    w = 0.1 on a 0.05 d grid both axes are cut into tiles (asserted on the grids of that case)."""
    from harness.cg.kernels import Kernel2D

    rng = np.random.default_rng(12)
    n, box = 500, (6.0, 24.0, 12.0)
    pos = rng.uniform(0, 1, (n, 3)) * box
    vel = rng.normal(0, 0.5, (n, 3))
    vel[:, 0] += 0.2 * pos[:, 2] * np.sin(np.pi * pos[:, 1] / 24)  # a sheared, wall-slowed mean flow
    rows = []
    for k in range(0, 200, 2):
        b = rng.normal(0, 1, 3)
        b *= 0.9 / np.linalg.norm(b)
        pos[k + 1] = pos[k] - b
        pos[k + 1, 1:] = np.clip(pos[k + 1, 1:], 0.5, None)
        sh = np.floor(pos[k + 1] / box) * box * [1, 0, 0]
        pos[k + 1] -= sh
        rows.append((k, k + 1, rng.normal(0, 1, 3), pos[k] - 0.45 * (pos[k] - pos[k + 1] - sh), sh))
    wall = pos[:, 1] < 0.5  # touching the sidewall y = 0
    for k in np.flatnonzero(wall)[:10]:
        rows.append((k, -1, [0.0, 1.0, 0.1], [pos[k, 0], 0.0, pos[k, 2]], [0, 0, 0]))
    s = make(pos, vel, box=box, periodic=(1, 0, 0), contacts=contacts(rows))
    k = Kernel2D(s, np.linspace(1.0, 23.0, 441), np.linspace(0, 12, 241), 0.1)
    assert len(k._tiles(k.y, k.imy, pos[:, 1], k.TILE_Y)) > 1 and len(k._tiles(k.z, k.imz, pos[:, 2], k.TILE_Z)) > 1
    for w, z in ((0.4, np.linspace(0, 12, 40)), (1.0, np.linspace(0, 12, 40)), (0.1, np.linspace(0, 12, 241))):
        a = coarse_grain_snapshot(s, CGSpec(axis="yz", w=w, correct_scale=True, wall_band=1.0), z)
        b = coarse_grain_snapshot(s, CGSpec(axis="yz", w=w, correct_scale=True, wall_band=1.0, method="direct"), z)
        for k in FIELDS:
            ok = np.isfinite(b[k])
            assert np.array_equal(ok, np.isfinite(a[k])), k
            # 1e-12 of the field's peak: rounding of the products; + 1e-20: a field made only of
            # kernel tails beyond the cut (Gamma_base at w = 0.1: its sources lie far from every
            # node, dense sum ~1e-25, tiled exactly 0), each tail below 2e-16 of its source's peak
            atol = 1e-12 * np.max(np.abs(b[k][ok])) + 1e-20
            assert np.allclose(a[k][ok], b[k][ok], rtol=0, atol=atol), k


# ----------------------------------------------------------------------------- time averaging

def test_block_series_mean_bounded_memory_and_stderr():
    rng = np.random.default_rng(7)
    x = rng.normal(0, 1, (4096, 3))
    b = BlockSeries(max_blocks=64)
    for v in x:
        b.add(v)
    assert np.allclose(b.mean(), x.mean(0), rtol=1e-12)
    assert len(b.blocks) < 128 and b.block == 64  # memory bounded: 4096 samples in 64 blocks of 64
    # iid: SE = 1/sqrt(n) = 1/64; the blocking estimator on 64 block means has ~10 % scatter: 2x bounds
    assert np.all((b.stderr() > 0.5 / 64) & (b.stderr() < 2.0 / 64))
    # AR(1) with tau ~ 100 samples: the error of the mean is far above the naive one, and the
    # bounded series of block means gives what the code base's one estimator gives on the full
    # series (4096 = 256 blocks of 16: the same blocking levels from 16 samples up; 25 % allows
    # a level choice one step apart)
    a, y = 0.98, np.zeros(4096)
    for k in range(1, 4096):
        y[k] = a * y[k - 1] + rng.normal(0, math.sqrt(1 - a * a))
    b2 = BlockSeries()
    for v in y:
        b2.add(np.array([v]))
    full = float(mean_standard_error(y))
    assert abs(b2.stderr()[0] / full - 1) < 0.25
    assert b2.stderr()[0] > 2 * y.std() / 64  # correlations seen (naive = std/64)
    # fewer than 8 samples: the naive estimate of independent samples, flagged
    b3 = BlockSeries()
    for v in x[:5]:
        b3.add(v)
    assert b3.naive and np.allclose(b3.stderr(), x[:5].std(0, ddof=1) / math.sqrt(5))


def test_series_csv_cli_and_missing_contacts(tmp_path):
    rng = np.random.default_rng(8)
    paths = []
    for t in range(4):
        pos = rng.uniform(0, 1, (300, 3)) * [10, 10, 10]
        arrays = dict(time=float(t), box=np.array([10.0, 10, 20]), periodic=np.array([True, True, False]),
                      pos=pos, vel=rng.normal(0, 1, (300, 3)), omega=np.zeros((300, 3)), radius=np.full(300, 0.5),
                      mass=np.full(300, M1), fixed=np.zeros(300, bool), meta={"run": "test"})
        if t != 2:
            arrays.update(contacts([(0, 1, [0, 0, 1.0], pos[0], pos[0] - pos[1] - [0, 0, 0.9])]))
        paths.append(write_snapshot(tmp_path / f"s{t}.npz", **arrays))
    df = coarse_grain_series(paths[:2], w=1.0, points=30, z_range=(0, 12))
    assert list(df.columns) == ["z", *FIELDS, "dEf_dt", *[f"{f}_se" for f in FIELDS], "dEf_dt_se"]
    assert df.attrs["n_snapshots"] == 2 and df.attrs["contacts"]
    # a density's time mean is the mean of the per-snapshot profiles; a ratio field's is the
    # ratio of time means, i.e. the density-weighted mean of the per-snapshot values
    acc = [coarse_grain_series([p], w=1.0, points=30, z_range=(0, 12)) for p in paths[:2]]
    assert np.allclose(df["Ef"], 0.5 * (acc[0]["Ef"] + acc[1]["Ef"]), rtol=1e-12)
    rho = acc[0]["rho"] + acc[1]["rho"]
    for f in ("T", "vx", "Tzz"):
        assert np.allclose(df[f], (acc[0]["rho"] * acc[0][f] + acc[1]["rho"] * acc[1][f]) / rho, rtol=1e-10)
    assert not np.allclose(df["T"], 0.5 * (acc[0]["T"] + acc[1]["T"]), rtol=1e-3)  # the two means differ here
    assert "T_se" not in acc[0].columns
    # a snapshot without contact keys: contact fields NaN and flagged, kinetic fields still there
    out = tmp_path / "prof.csv"
    rc = cli.main(["cg", *map(str, paths), "--w", "1.0", "--points", "30", "--zmin", "0", "--zmax", "12",
                   "--correct-scale", "--out", str(out), "--json"])
    assert rc == 0
    import pandas as pd

    prof = pd.read_csv(out)
    assert prof["p"].isna().all() and prof["T"].notna().all() and len(prof) == 30
    # bad input through the CLI: a clear message and exit code 2
    assert cli.main(["cg", str(paths[0]), "--w", "0", "--out", str(out)]) == 2
    assert cli.main(["cg", str(tmp_path / "nope.npz"), "--w", "1", "--out", str(out)]) == 2


def test_cli_json_summary(tmp_path, capsys):
    pos = np.random.default_rng(9).uniform(0, 5, (50, 3))
    p = write_snapshot(tmp_path / "a.npz", time=0.0, box=[5.0, 5.0, 5.0], periodic=[True, True, False], pos=pos,
                       vel=np.zeros((50, 3)), omega=np.zeros((50, 3)), radius=np.full(50, 0.5),
                       mass=np.full(50, M1), fixed=np.zeros(50, bool))
    assert cli.main(["cg", str(p), "--w", "0.5", "--points", "10", "--out", str(tmp_path / "o.csv"), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["n_snapshots"] == 1 and s["contacts"] is False and s["axis"] == "z" and s["points"] == 10
    assert set(s["contact_fields_nan"]) == set(CONTACT_FIELDS) and s["base_power"] is None


# ----------------------------------------------------------------------------- bad input

def test_bad_input_errors():
    with pytest.raises(ValueError, match="w"):
        CGSpec(w=0.0)
    with pytest.raises(ValueError, match="w"):
        CGSpec(w=-1.0)
    with pytest.raises(ValueError, match="axis"):
        CGSpec(axis="x")
    with pytest.raises(ValueError, match="pos"):
        make([[0, 0, np.nan], [1, 1, 1]])
    with pytest.raises(ValueError, match="id2"):
        make([[0, 0, 0], [1, 0, 0]], contacts=contacts([(0, 5, [0, 0, 1], [0.5, 0, 0], [0, 0, 0])]))
    with pytest.raises(ValueError, match="id1"):
        make([[0, 0, 0], [1, 0, 0]], contacts=contacts([(-1, 1, [0, 0, 1], [0.5, 0, 0], [0, 0, 0])]))
    snap = make([[0, 0, 1.0]])
    with pytest.raises(ValueError, match="periodic"):
        coarse_grain_snapshot(make([[0, 0, 1.0]], periodic=(1, 0, 0)), CGSpec())
    acc = CGAccumulator(CGSpec(points=5))
    acc.add(snap)
    with pytest.raises(ValueError, match="box"):
        acc.add(make([[0, 0, 1.0]], box=(5.0, 10.0, 40.0)))


# ----------------------------------------------------------------------------- default grid

def test_default_grid_conserves_mass_of_a_homogeneous_slab():
    """1000 spheres uniform in z in [2, 18], periodic 10 x 10, w = 1: int rho dz = N m / A exactly
    up to the tails beyond the default grid (6 w past the outermost centres: Phi(-6) = 1e-9) and the
    trapezoid rule (spectrally accurate for a Gaussian sampled at ~w/14). The brief's bound: 1e-3."""
    rng = np.random.default_rng(14)
    n = 1000
    pos = np.column_stack([rng.uniform(0, 10, n), rng.uniform(0, 10, n), rng.uniform(2, 18, n)])
    snap = make(pos)
    spec = CGSpec(w=1.0)
    z = default_z(snap, spec)
    f = coarse_grain_snapshot(snap, spec)
    assert trapezoid(f["rho"], z) == pytest.approx(n * M1 / 100.0, rel=1e-3)
    assert trapezoid(f["rho"], z) == pytest.approx(n * M1 / 100.0, rel=1e-6)  # what the tails allow


@settings(max_examples=25, deadline=None)
@given(w=st.floats(0.1, 3.0), n=st.integers(1, 60), spread=st.floats(0.0, 30.0), seed=st.integers(0, 2**16))
def test_default_grid_conserves_mass_for_any_snapshot(w, n, spread, seed):
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(0, 10, n), rng.uniform(0, 10, n), 5.0 + rng.uniform(0, spread, n)])
    fixed = rng.uniform(size=n) < 0.2
    fixed[0] = False  # at least one flowing sphere
    snap = make(pos, fixed=fixed)
    # enough points for the trapezoid rule to resolve the kernel (h <= w/4) on the default range
    lo, hi = default_z(snap, CGSpec(w=w, points=2))[[0, -1]]
    spec = CGSpec(w=w, points=max(50, int(4 * (hi - lo) / w) + 2))
    f = coarse_grain_snapshot(snap, spec)
    mass = (~fixed).sum() * M1 / 100.0
    assert trapezoid(f["rho"], default_z(snap, spec)) == pytest.approx(mass, rel=1e-3)


# ----------------------------------------------------------------------------- base interaction fields

@pytest.mark.parametrize("w", [1.0, 0.5, 0.25, 0.1])
def test_base_force_and_power_densities_known_answer(w):
    """Two flowing spheres moving together (velocity v0) on two glued ones, prescribed contact
    forces: the base force density integrates to the total base force per area at every w, the
    base power density to -sum F·v0 per area, and Gamma_base vanishes (no fluctuation about V:
    every flowing particle moves with V). Exact answers from the definitions, independent of w."""
    box = (10.0, 10.0, 40.0)
    v0 = np.array([1.7, 0.0, 0.05])
    rf = np.array([[2.0, 2.0, 1.45], [6.0, 7.0, 1.40]])
    rb = np.array([[2.2, 2.0, 0.5], [6.0, 7.3, 0.5]])
    F = np.array([[-0.4, 0.1, 3.0], [-0.9, 0.0, 2.2]])  # on the flowing particle: drag up-slope, load up
    rows = []
    for k in range(2):
        c = rb[k] + 0.5 * (rf[k] - rb[k]) / np.linalg.norm(rf[k] - rb[k])
        rows.append((k, k + 2, F[k], c, [0, 0, 0]))
    snap = make(np.vstack([rf, rb]), vel=np.vstack([[v0, v0], np.zeros((2, 3))]), fixed=[False, False, True, True],
                box=box, contacts=contacts(rows))
    z = np.linspace(-6, 9, 1501)
    f = coarse_grain_snapshot(snap, CGSpec(w=w, method="direct"), z)
    A = box[0] * box[1]
    # trapezoid on h = 0.01 <= w/10 of Gaussians: error ~ exp(-2 pi^2 (w/h)^2), nil
    assert trapezoid(f["fbx"], z) == pytest.approx(F[:, 0].sum() / A, rel=1e-9)
    assert trapezoid(f["fbz"], z) == pytest.approx(F[:, 2].sum() / A, rel=1e-9)
    assert trapezoid(f["Pb"], z) == pytest.approx(-(F @ v0).sum() / A, rel=1e-9)
    assert np.max(np.abs(f["Gamma_base"])) < 1e-9 * np.max(np.abs(f["Pb"]))
    # the kernel-free base scalars: exact sums over the two base contacts
    from harness.cg.fields import boundary_work

    bw = boundary_work(snap)
    assert bw["base_drag"] == pytest.approx(-F[:, 0].sum() / A, rel=1e-12)
    assert bw["base_load"] == pytest.approx(F[:, 2].sum() / A, rel=1e-12)
    assert bw["base_slip_power"] == pytest.approx(-(F[:, 0] * v0[0]).sum() / A, rel=1e-12)
    assert bw["base_fluct_power"] == pytest.approx((F[:, 2] * v0[2]).sum() / A, rel=1e-12)
    # slip work - base dissipation = Q_b of the sharp interface, exactly
    assert bw["base_slip_power"] - bw["base_power"] == pytest.approx(bw["base_fluct_power"], rel=1e-12)
    # the drag-weighted slip velocity of a base moving under one velocity is that velocity
    assert bw["base_slip_power"] / bw["base_drag"] == pytest.approx(v0[0], rel=1e-12)
    # Pb = Gamma_base - V·f_b pointwise, V = v0 wherever there is mass
    mass = f["rho"] > 1e-6 * f["rho"].max()
    assert np.allclose(f["Pb"][mass], -(v0[0] * f["fbx"] + v0[2] * f["fbz"])[mass], rtol=1e-8, atol=1e-14)


def test_shear_stress_sign_is_ekts():
    """EKT's s (eqs. 19, 22) is positive in a chute: the flowing particle above pushes the one
    below down-slope (+x) and is pushed back (-x) in turn. For a pair with i above j (b_z > 0) and
    the force on i F_x < 0, sigma_xz = F_x b_z / A < 0 per unit height and s = -sigma_xz > 0."""
    box = (10.0, 10.0, 40.0)
    ri, rj = np.array([3.0, 3.0, 6.0]), np.array([3.0, 3.0, 5.02])
    Fi = np.array([-0.5, 0.0, 1.0])  # on i (the upper one) from j: the lower particle holds i back
    snap = make([ri, rj], box=box, contacts=contacts([(0, 1, Fi, 0.5 * (ri + rj), [0, 0, 0])]))
    z = np.linspace(0, 11, 1101)
    f = coarse_grain_snapshot(snap, CGSpec(w=0.5, method="direct"), z)
    A = box[0] * box[1]
    assert trapezoid(f["s"], z) == pytest.approx(0.5 * 0.98 / A, rel=1e-9)
    assert np.all(f["s"] >= -1e-15) and np.allclose(f["s"], -f["sxz"])
