"""Every field of `harness.cg.fields` against an independent evaluation of its definition
(the module docstring, paper eqs. 5–17, 20), on small synthetic snapshots. Units d = rho_p = g = 1.

The oracle (:func:`oracle`) is written from the definitions, not from the code's algebra: it
forms the fluctuations C = v - V(z) at every grid point explicitly (no moment expansion, no
Galilean shift), integrates the contact segments by 64-point Gauss–Legendre quadrature (no erf),
sums the contact rows one by one with the flowing/fixed/wall classification of the docstring and
evaluates the kernel as a plain Gaussian table. The snapshot exercises every kind of contact:
flowing pairs (one across the periodic x boundary), flowing–fixed in both orders, a flat wall
(id2 = -1) and a fixed–fixed contact that must be ignored; masses are not (pi/6) d^3 (so rho and
nu differ) and the box is not square (so L_x and L_y cannot be swapped).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import trapezoid

from harness.cg import fields as cgf
from harness.cg.fields import (CGSpec, boundary_work, coarse_grain_snapshot, default_range, default_z,
                               uses_lattice)
from harness.cg.kernels import Lattice

from test_coarse_grain import contacts, gauss, make

BOX = (7.0, 5.0, 30.0)
_GL_X, _GL_W = np.polynomial.legendre.leggauss(64)
_GL_S, _GL_W = 0.5 * (_GL_X + 1.0), 0.5 * _GL_W  # nodes and weights on [0, 1]


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def mixed_snapshot(seed=0):
    """7 flowing spheres (0-6) and 4 fixed ones (7-10) with every kind of contact (module doc)."""
    rng = np.random.default_rng(seed)
    Lx = BOX[0]
    n = 11
    pos = np.zeros((n, 3))
    rad = np.array([0.5, 0.45, 0.55, 0.5, 0.48, 0.52, 0.5, 0.5, 0.5, 0.45, 0.5])
    pos[7], pos[8], pos[9] = [1.0, 1.0, 0.5], [4.0, 2.5, 0.5], [6.6, 4.0, 0.45]
    pos[10] = pos[8] + [0.99 * (rad[8] + rad[10]), 0.0, 0.0]

    def touch(k, base, d):
        return pos[base] + 0.97 * (rad[k] + rad[base]) * _unit(d)

    pos[0] = touch(0, 7, [0.3, -0.2, 0.93])
    pos[1] = touch(1, 8, [-0.25, 0.3, 0.9])
    pos[2] = touch(2, 0, [0.4, 0.35, 0.85])
    pos[3] = touch(3, 2, [-0.5, 0.1, 0.8])
    pos[4] = touch(4, 9, [0.45, -0.1, 0.88])  # x > L_x before wrapping
    pos[5] = touch(5, 4, [0.2, 0.4, 0.9])
    pos[6] = np.array([2.5, 4.2, 2.1])
    c49 = pos[4] - rad[4] * _unit(pos[4] - pos[9])
    # 4 is wrapped into the cell; 5 stays unwrapped (x > L_x: positions need not be wrapped). So the
    # image of the fixed 9 touching 4 is pos[9] - L_x, and the image of 4 touching 5 is pos[4] + L_x
    pos[4, 0] -= Lx
    c49[0] -= Lx  # contact points are given in the frame of id1
    F = rng.normal(0.0, 1.0, (7, 3)) + [0.0, 0.0, 2.0]
    rows = [(0, 7, F[0], pos[7] + rad[7] * _unit(pos[0] - pos[7]), [0, 0, 0]),  # flowing first
            (8, 1, -F[1], pos[8] + rad[8] * _unit(pos[1] - pos[8]), [0, 0, 0]),  # fixed first: force on 8
            (2, 0, F[2], 0.5 * (pos[2] + pos[0]), [0, 0, 0]),  # flowing pair, id1 above
            (2, 3, F[3], 0.5 * (pos[2] + pos[3]), [0, 0, 0]),  # flowing pair, id1 below
            (4, 9, F[4], c49, [-Lx, 0, 0]),  # flowing on fixed across x
            (6, -1, F[5], pos[6] + [0.1, 0.0, -0.48], [0, 0, 0]),  # a flat wall below 6
            (8, 10, [2.0, -1.0, 3.0], 0.5 * (pos[8] + pos[10]), [0, 0, 0]),  # fixed-fixed: ignored
            (5, 4, F[6], 0.5 * (pos[5] + pos[4] + [Lx, 0, 0]), [Lx, 0, 0])]  # flowing pair across x
    vel = np.zeros((n, 3))
    vel[:7] = rng.normal(0.0, 0.5, (7, 3)) + np.column_stack([0.8 * pos[:7, 2], np.zeros(7), 0.1 * np.ones(7)])
    mass = np.concatenate([rng.uniform(0.3, 0.9, 7), np.full(4, 0.5)])
    fixed = np.arange(n) >= 7
    return make(pos, vel, radius=rad, mass=mass, fixed=fixed, box=BOX, contacts=contacts(rows))


def line_integral(zq, z0, bz, w):
    """∫_0^1 phi_w(zq - z0 + s bz) ds for every zq (Gauss–Legendre, exact to rounding: the
    integrand is entire and varies on the scale w / |b_z| >= w / 1.1 over the unit interval)."""
    return gauss(zq[:, None] - z0 + _GL_S[None, :] * bz, w) @ _GL_W


def oracle(snap, z, w, correct=False):
    """All fields from the definitions (module docstring); z mode (x, y integrated)."""
    A = snap.box[0] * snap.box[1]
    fl = ~snap.fixed
    zi, m, v = snap.pos[fl, 2], snap.mass[fl], snap.vel[fl]
    vol = 4.0 / 3.0 * math.pi * snap.radius[fl] ** 3
    ph = gauss(z[:, None] - zi[None, :], w) / A  # (P, N)
    dph = -(z[:, None] - zi[None, :]) / w**2 * ph
    rho, nu = ph @ m, ph @ vol
    V = (ph @ (m[:, None] * v)) / rho[:, None]
    C = v[None, :, :] - V[:, None, :]  # fluctuation about the local mean at every grid point
    sk = np.einsum("pn,pna,pnb->pab", ph * m, C, C)
    qk = 0.5 * np.einsum("pn,pn,pn->p", ph * m, (C * C).sum(2), C[:, :, 2])
    q9 = 0.5 * ph @ (m * (v * v).sum(1) * v[:, 2])  # eq. 9 as printed: lab-frame velocities
    drho = dph @ m
    dV = ((dph @ (m[:, None] * v)) - V * drho[:, None]) / rho[:, None]
    sc = np.zeros((z.size, 3, 3))
    qc = np.zeros(z.size)
    gam_pair, gam_base, fb, pb = np.zeros(z.size), np.zeros(z.size), np.zeros((z.size, 3)), np.zeros(z.size)
    drag = load = bpow = slip = 0.0
    idx = np.flatnonzero(fl)
    Vof = {int(k): snap.vel[k] for k in idx}
    for i, j, F, c, sh in zip(snap.id1, snap.id2, snap.force, snap.contact_point, snap.shift):
        fi = bool(snap.fixed[i])
        fj = True if j == -1 else bool(snap.fixed[j])
        if fi and fj:
            continue  # fixed-fixed: no part of the flow
        if not fi and not fj:
            p0, p1, vi, vj = snap.pos[i], snap.pos[j] + sh, Vof[int(i)], Vof[int(j)]
            cbar = 0.5 * (vi + vj)[None, :] - V
            # pair loss -F·(v_i - v_j), half at each centre
            gam_pair += -F @ (vi - vj) * 0.5 * (gauss(z - p0[2], w) + gauss(z - p1[2], w)) / A
        else:
            if fi:  # the flowing end is j's image; the force on it is -F
                p0, Ff, vf = snap.pos[j] + sh, -F, Vof[int(j)]
            else:
                p0, Ff, vf = snap.pos[i], F, Vof[int(i)]
            F, p1 = Ff, c
            cbar = vf[None, :] - V
            kc = gauss(z - c[2], w) / A  # the base sources sit at the contact point
            gam_base += -((vf[None, :] - V) @ F) * kc
            fb += kc[:, None] * F[None, :]
            pb += -(F @ vf) * kc
            drag, load, bpow, slip = drag - F[0], load + F[2], bpow - F @ vf, slip - F[0] * vf[0]
        b = p0 - p1
        L = line_integral(z, p0[2], b[2], w) / A
        sc += L[:, None, None] * np.outer(F, b)[None, :, :]
        qc += (cbar @ F) * b[2] * L
    prod = -sum((sk[:, a, 2] + sc[:, a, 2]) * dV[:, a] for a in range(3))  # uncorrected sigma^k
    Ef = 0.5 * np.trace(sk, axis1=1, axis2=2)
    if correct:  # eq. 17, tensor form: rho w^2 dV_a/dz dV_b/dz
        sk = sk - rho[:, None, None] * w**2 * dV[:, :, None] * dV[:, None, :]
    trk, trc = np.trace(sk, axis1=1, axis2=2), np.trace(sc, axis1=1, axis2=2)
    gamma = gam_pair + gam_base
    Qz = qk + qc
    src = prod - gamma
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (src[1:] + src[:-1]) * np.diff(z))])  # trapezoid (doc)
    sxz = sk[:, 0, 2] + sc[:, 0, 2]
    f = {"nu": nu, "rho": rho, "vx": V[:, 0], "vy": V[:, 1], "vz": V[:, 2], "T": trk / (3 * rho),
         "p": (trk + trc) / 3, "sxx": sk[:, 0, 0] + sc[:, 0, 0], "syy": sk[:, 1, 1] + sc[:, 1, 1],
         "szz": sk[:, 2, 2] + sc[:, 2, 2], "sxz": sxz, "Qz": Qz, "gamma_dot": dV[:, 0], "s": -sxz,
         "Txx": sk[:, 0, 0] / rho, "Tyy": sk[:, 1, 1] / rho, "Tzz": sk[:, 2, 2] / rho, "Ef": Ef,
         "Qz_k": qk, "Qz_c": qc, "Gamma": gamma, "Gamma_base": gam_base, "fbx": fb[:, 0], "prod": prod,
         "budget_defect": Qz - Qz[0] - cum, "Qz_eq9": q9, "fbz": fb[:, 2], "Pb": pb}
    scalars = {"base_drag": drag / A, "base_load": load / A, "base_power": bpow / A,
               "base_slip_power": slip / A, "base_fluct_power": (slip - bpow) / A}
    return f, scalars


RATIO = ("vx", "vy", "vz", "T", "Txx", "Tyy", "Tzz", "gamma_dot")


def assert_fields_match(got, want, rho, tol=1e-11):
    """Every field to tol x its peak (measured: <= 3e-14 on the lattice and the direct path;
    1e-11 leaves room for the rounding of the cancellations S - rho V V about the snapshot mean).
    Ratio fields only where rho > 1e-4 max(rho): below, the lattice expansion's truncation (1e-16
    of each source's peak) is no longer small against the local sums that V and T divide."""
    assert set(got) == set(cgf.FIELDS)
    live = rho > 1e-4 * rho.max()
    for k in cgf.FIELDS:
        sel = live if k in RATIO else np.ones(rho.size, bool)
        g, e = got[k][sel], want[k][sel]
        scale = np.max(np.abs(e))
        assert scale > 0, k  # every field of this snapshot is non-trivial: the comparison can fail
        err = float(np.max(np.abs(g - e)))
        assert err <= tol * scale, (k, err / scale)


def _grids(snap, w):
    zf = snap.pos[~snap.fixed, 2]
    lo, hi = zf.min() - 6 * w, zf.max() + 6 * w
    uni = np.linspace(lo, hi, 131)
    s = np.linspace(0.0, 1.0, 97)
    # non-uniform, starting inside the bed (Q_z(z_0) != 0 there): the direct path
    non = 1.6 + (hi - 1.6) * (s + 0.12 * np.sin(np.pi * s))
    return uni, non


@pytest.mark.parametrize("w,correct,method,grid", [
    (0.4, False, "auto", "uniform"), (0.4, True, "direct", "uniform"), (1.0, True, "auto", "uniform"),
    (0.7, False, "auto", "nonuniform"), (0.7, True, "auto", "nonuniform")])
def test_every_field_matches_its_definition(w, correct, method, grid):
    snap = mixed_snapshot()
    uni, non = _grids(snap, w)
    z = uni if grid == "uniform" else non
    assert uses_lattice(z, CGSpec(w=w, method=method)) == (grid == "uniform" and method == "auto")
    got = coarse_grain_snapshot(snap, CGSpec(w=w, correct_scale=correct, method=method), z)
    want, scalars = oracle(snap, z, w, correct)
    # the grids end 6 w beyond the outermost centres: every node resolved (rho > 1e-10 max), so the
    # unresolved-node convention (test_unresolved_nodes_keep_the_raw_sums) does not enter
    assert want["rho"].min() > 1e-9 * want["rho"].max()
    assert_fields_match(got, want, want["rho"])
    bw = boundary_work(snap)
    for k, e in scalars.items():  # kernel-free sums over the base contacts: rounding only
        assert bw[k] == pytest.approx(e, rel=1e-12, abs=1e-15), k


def test_degenerate_grid_takes_the_direct_path():
    """Repeated nodes (dz = 0) are not a uniform grid: the direct sums give every field at that
    height (the lattice table would need a spacing h > 0)."""
    snap = mixed_snapshot()
    z = np.full(3, 2.2)
    assert not uses_lattice(z, CGSpec(w=0.6))
    got = coarse_grain_snapshot(snap, CGSpec(w=0.6), z)
    want, _ = oracle(snap, z, 0.6)
    for k in cgf.FIELDS:
        if k == "budget_defect":  # zero-width trapezoids: Qz(z) - Qz(z0), rounding of equal sums
            assert np.max(np.abs(got[k])) <= 1e-13 * np.max(np.abs(want["Qz"]))
            continue
        assert np.allclose(got[k], want[k], rtol=1e-11, atol=1e-13 * np.max(np.abs(want[k]))), k


def test_single_precision_grid_gives_the_double_precision_fields():
    """z is converted to float64 first: a float32 grid (non-uniform, crossing z = 0, where float32
    differences of the nodes round) gives the fields of the same nodes in float64 (the trapezoid
    of budget_defect included). Tolerance: rounding of identical double-precision sums."""
    snap = mixed_snapshot()
    z32 = np.array([-2.1, -1.3, -0.3, -0.1, 0.1, 0.35, 0.6, 1.1, 1.7, 2.2, 2.9, 3.3, 4.1, 4.6, 5.5, 6.4,
                    7.9], np.float32)
    assert np.any(np.diff(z32).astype(float) != np.diff(z32.astype(float)))  # the case that matters
    a = coarse_grain_snapshot(snap, CGSpec(w=0.7), z32)
    b = coarse_grain_snapshot(snap, CGSpec(w=0.7), z32.astype(float))
    for k in cgf.FIELDS:
        assert np.allclose(a[k], b[k], rtol=0, atol=1e-13 * np.nanmax(np.abs(b[k])), equal_nan=True), k


# ----------------------------------------------------------------------------- special snapshots

def _no_warnings(fn, *args, **kw):
    """Call fn with every warning an error: NaN is the documented output where rho is unresolved,
    with no RuntimeWarning on the way."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return fn(*args, **kw)


@pytest.mark.parametrize("method", ["auto", "direct"])
def test_snapshot_without_flowing_particles(method):
    """Only glued particles (one fixed-fixed contact, which must be ignored): no flowing mass, so
    every density, stress, flux and base term is exactly 0 (empty sums) and every ratio field is
    NaN; the default grid spans the particles; the kernel-free base scalars are 0."""
    pos = [[1.0, 1.0, 0.5], [2.0, 1.0, 0.5], [4.0, 3.0, 0.4]]
    rows = [(0, 1, [0.3, 0.2, 5.0], [1.5, 1.0, 0.5], [0, 0, 0])]
    snap = make(pos, radius=[0.5, 0.5, 0.4], fixed=[True, True, True], box=BOX, contacts=contacts(rows))
    assert default_range(snap, 1.0) == pytest.approx((0.0, 1.0))  # lowest bottom, highest top
    z = default_z(snap, CGSpec(w=1.0, points=7))
    assert z[0] == pytest.approx(0.0) and z[-1] == pytest.approx(1.0)
    f = _no_warnings(coarse_grain_snapshot, snap, CGSpec(w=1.0, points=7, method=method))
    for k in cgf.FIELDS:
        if k in RATIO:
            assert np.all(np.isnan(f[k])), k
        else:
            assert np.all(f[k] == 0.0), k
    assert all(v == 0.0 for v in boundary_work(snap).values())


def test_one_sphere_on_a_flat_floor():
    """A single flowing sphere held by a flat wall (id2 = -1) at its contact point c: the contact
    stress integrates to F b_z / A with b = r - c (eq. 14's boundary sum ends at c), the base force
    density to F / A, its power density to -F·v / A; with one particle V = v, so Gamma_base = 0."""
    v = np.array([0.7, -0.2, 0.1])
    r0, c = np.array([3.0, 2.0, 3.0]), np.array([3.1, 2.0, 2.51])
    F = np.array([-0.4, 0.15, 2.2])
    snap = make([r0], [v], box=BOX, contacts=contacts([(0, -1, F, c, [0, 0, 0])]))
    w = 0.3
    z = np.linspace(-1.0, 7.0, 801)  # h = w/30, >= 11 w beyond c and r0: trapezoid exact to rounding
    f = coarse_grain_snapshot(snap, CGSpec(w=w), z)
    A = BOX[0] * BOX[1]
    b = r0 - c
    # (the kinetic part vanishes: one particle, C = 0)
    for comp, (p, q) in {"szz": (2, 2), "sxz": (0, 2), "sxx": (0, 0)}.items():
        assert trapezoid(f[comp], z) == pytest.approx(F[p] * b[q] / A, rel=1e-9), comp
    assert trapezoid(f["fbz"], z) == pytest.approx(F[2] / A, rel=1e-9)
    assert trapezoid(f["fbx"], z) == pytest.approx(F[0] / A, rel=1e-9)
    assert trapezoid(f["Pb"], z) == pytest.approx(-(F @ v) / A, rel=1e-9)
    assert np.max(np.abs(f["Gamma_base"])) <= 1e-12 * np.max(np.abs(f["Pb"]))  # rounding of v - V
    bw = boundary_work(snap)
    assert bw["base_load"] == pytest.approx(F[2] / A, rel=1e-12)
    assert bw["base_drag"] == pytest.approx(-F[0] / A, rel=1e-12)
    assert bw["base_power"] == pytest.approx(-(F @ v) / A, rel=1e-12)


def test_unresolved_nodes_keep_the_raw_sums():
    """Where rho <= 1e-10 max(rho) the ratio M / rho is not resolved and V is set to 0 (fields.py:
    "V = 0 there keeps sigma^k, q^k at their raw sums"): there sigma^k_ab = sum m u_a u_b psi and
    Q_z^k = 1/2 sum m u^2 u_z psi with u = v - u0 (u0 the snapshot's mean flowing velocity), Ef
    is half that trace, the production (with dV/dz = 0) is exactly 0, and the ratio fields are NaN.
    Heavy spheres in a 1 x 1 cell make those raw sums large enough (rho ~ 1e-3 at the threshold)
    that a V of the order of M there would show at the 1e-6 level."""
    box = (1.0, 1.0, 40.0)
    pos = np.array([[0.5, 0.5, 3.0], [0.2, 0.7, 4.0]])
    vel = np.array([[1.0, 0.0, 0.2], [-0.5, 0.3, 0.0]])
    m = np.array([1e8, 2e8])
    snap = make(pos, vel, mass=m, box=box, contacts=contacts([]))
    w = 1.0
    z = np.linspace(-10.0, 17.0, 109)
    f = _no_warnings(coarse_grain_snapshot, snap, CGSpec(w=w, correct_scale=True, method="direct"), z)
    ph = gauss(z[:, None] - pos[None, :, 2], w) / (box[0] * box[1])
    rho = ph @ m
    empty = rho <= 1e-10 * rho.max()
    assert empty.sum() >= 10 and (~empty).sum() >= 10
    u = vel - (m[:, None] * vel).sum(0) / m.sum()
    raw = {"sxx": ph @ (m * u[:, 0] ** 2), "syy": ph @ (m * u[:, 1] ** 2), "szz": ph @ (m * u[:, 2] ** 2),
           "sxz": ph @ (m * u[:, 0] * u[:, 2]), "Qz_k": 0.5 * ph @ (m * (u * u).sum(1) * u[:, 2]),
           "Ef": 0.5 * ph @ (m * (u * u).sum(1))}
    sel = empty & (rho > 0)  # (underflowed nodes: both 0)
    for k, e in raw.items():
        # positive (or single-signed) sums of exact exponentials: rounding ~1e-15 relative
        assert np.allclose(f[k][sel], e[sel], rtol=1e-12, atol=0), k
    assert np.all(f["prod"][empty] == 0.0)
    for k in RATIO:
        assert np.all(np.isnan(f[k][empty])) and np.all(np.isfinite(f[k][~empty])), k


@pytest.mark.parametrize("method", ["auto", "direct"])
def test_static_packing_raises_no_warnings(method):
    """At rest every (shifted) velocity component is 0: products of them are 0, never 0/0."""
    snap = mixed_snapshot()
    still = make(snap.pos, np.zeros_like(snap.vel), radius=snap.radius, mass=snap.mass, fixed=snap.fixed,
                 box=BOX, contacts=dict(id1=snap.id1, id2=snap.id2, force=snap.force,
                                        contact_point=snap.contact_point, shift=snap.shift))
    z = np.linspace(-8.0, 14.0, 111)  # reaches unresolved nodes at both ends
    f = _no_warnings(coarse_grain_snapshot, still, CGSpec(w=0.5, correct_scale=True, method=method), z)
    want, _ = oracle(still, z, 0.5)
    live = want["rho"] > 1e-4 * want["rho"].max()
    for k in ("Qz", "Qz_k", "Qz_c", "Gamma", "Pb", "prod", "Ef", "Qz_eq9", "budget_defect"):
        assert np.all(f[k] == 0.0), k  # at rest no kinetic part, no power: exact zeros
    assert np.all(f["T"][live] == 0.0)
    assert np.allclose(f["szz"], want["szz"], rtol=0, atol=1e-11 * np.max(np.abs(want["szz"])))


# ----------------------------------------------------------------------------- grid, lattice path

def test_default_range_covers_the_kernel_and_the_particles():
    """lo = min(lowest particle bottom, lowest flowing centre - 6 w), hi = max(highest flowing top
    + 2 w, highest flowing centre + 6 w) (default_range's docstring), for a narrow and a wide kernel."""
    snap = make([[1.0, 1.0, 0.5], [3.0, 3.0, 3.0], [5.0, 2.0, 2.2]], radius=[0.5, 0.5, 0.4],
                fixed=[True, False, False], box=BOX)
    assert default_range(snap, 0.1) == pytest.approx((0.0, 3.7))  # bottom of the glued sphere; top + 2 w
    assert default_range(snap, 1.0) == pytest.approx((2.2 - 6.0, 9.0))  # the 6 w reach both ways
    z = default_z(snap, CGSpec(w=0.1, points=38))
    assert z.size == 38 and z[0] == pytest.approx(0.0) and z[-1] == pytest.approx(3.7)
    assert np.allclose(np.diff(z), 0.1, rtol=1e-12)


def test_uses_lattice_exactly_on_uniform_z_grids():
    spec = CGSpec(w=1.0)
    assert uses_lattice(np.linspace(0.0, 10.0, 101), spec)  # spacing 0.1 < 1
    assert uses_lattice(np.arange(11) * 0.5, spec)  # exactly uniform: ptp(dz) = 0
    assert uses_lattice(np.array([0.0, 0.5, 1.0]), spec)  # three nodes are enough
    assert not uses_lattice(np.linspace(0.0, 10.0, 101), CGSpec(w=1.0, method="direct"))
    assert not uses_lattice(np.linspace(0.0, 10.0, 101), CGSpec(axis="yz", w=1.0))
    assert not uses_lattice(np.linspace(10.0, 0.0, 101), spec)  # decreasing
    assert not uses_lattice(np.array([0.0, 1.0, 1.5, 2.0, 3.0]), spec)
    # a node moved by 1e-9 (2e-7 of the spacing): the lattice would misplace it, the direct sums
    # evaluate the field where the node is
    z = np.linspace(0.0, 1.0, 101)
    z[50] += 1e-9
    assert not uses_lattice(z, spec)
    # a table beyond Lattice.fits' limit: the direct sums
    big = np.linspace(0.0, 100.0, 20001)
    assert not Lattice.fits(big, 0.001) and not uses_lattice(big, CGSpec(w=0.001))


def test_lattice_path_is_taken_and_a_given_lattice_is_reused(monkeypatch):
    snap = mixed_snapshot()
    z, _ = _grids(snap, 0.5)
    lat = Lattice(z, 0.5)
    calls = []
    orig = Lattice.sums
    monkeypatch.setattr(Lattice, "sums", lambda self, req: calls.append(self) or orig(self, req))

    def no_build(self, z, w):
        raise AssertionError("a new lattice table was built although one was given")

    monkeypatch.setattr(Lattice, "_build", no_build)
    f = coarse_grain_snapshot(snap, CGSpec(w=0.5), z, lattice=lat)
    assert calls and all(c is lat for c in calls)
    want, _ = oracle(snap, z, 0.5)
    assert_fields_match(f, want, want["rho"])


def test_axis_z_needs_x_and_y_periodic_and_yz_needs_x_periodic():
    z = np.linspace(0.0, 5.0, 11)
    for per in [(0, 1, 0), (1, 0, 0), (0, 0, 0)]:
        with pytest.raises(ValueError, match="needs both periodic"):
            coarse_grain_snapshot(make([[1.0, 1.0, 2.0]], periodic=per), CGSpec(w=0.5), z)
    with pytest.raises(ValueError, match="needs x periodic"):
        coarse_grain_snapshot(make([[1.0, 3.0, 2.0]], periodic=(0, 1, 0)), CGSpec(axis="yz", w=0.5), z)


def test_yz_auto_drops_the_far_tails_and_direct_keeps_them():
    """kernels.py: the tiled ("auto") 2-D sums skip sources more than 8.5 w from a tile, where phi
    is below 2e-16 of its peak, and "direct" (the reference) keeps the full Gaussian. One sphere at
    z = 5 in a y-periodic cell: the spanwise average over a whole period of the image sum is exactly
    1/L_y (periodic trapezoid on nodes <= w/2 apart: error ~exp(-2 pi^2 (w/h)^2) < 1e-34), so
    rho(z) = m phi_w(z - 5) / (L_x L_y). The z grid (201 nodes, 48-node tiles) has a tile,
    z in [9.6, 19], with no source within 8.5 w."""
    box = (4.0, 3.0, 40.0)
    m, zi, w = 0.6, 5.0, 0.5
    snap = make([[1.0, 1.5, zi]], mass=m, box=box, periodic=(1, 1, 0), contacts=contacts([]))
    z = np.linspace(0.0, 40.0, 201)
    auto = coarse_grain_snapshot(snap, CGSpec(axis="yz", w=w), z)["rho"]
    direct = coarse_grain_snapshot(snap, CGSpec(axis="yz", w=w, method="direct"), z)["rho"]
    exact = m * gauss(z - zi, w) / (box[0] * box[1])
    tail = (z >= 9.6 - 1e-9) & (z <= 19.0 + 1e-9)
    near = np.abs(z - zi) < 3 * w
    assert np.all(auto[tail] == 0.0)
    # exp(-t^2/2) to t ~ 28: relative rounding of the exponent ~ t^2/2 eps < 1e-13
    assert np.all(exact[tail] > 0) and np.allclose(direct[tail], exact[tail], rtol=1e-11, atol=0)
    assert np.allclose(auto[near], exact[near], rtol=1e-12) and np.allclose(direct[near], exact[near], rtol=1e-12)


# ----------------------------------------------------------------------------- spanwise nodes

@pytest.mark.parametrize("Ly,band,w", [(10.0, 2.0, 1.0), (9.3, 2.0, 1.0), (4.6, 2.0, 1.0), (10.0, 2.0, 0.3),
                                       (8.0, 1.0, 0.45), (12.0, 2.0, 0.7)])
def test_span_nodes_are_the_coarsest_simpson_rule_with_spacing_at_most_w_over_2(Ly, band, w):
    """Between sidewalls: nodes from band to L_y - band, spaced <= w/2 (module doc), an odd number
    (Simpson), no more than needed (the next coarser Simpson grid would be spaced > w/2; the yz cost
    is proportional to the nodes), and weights that are Simpson's: exact for cubics and, for y^4,
    with composite Simpson's error (b - a) h^4 f''''/180 = 24 (b - a) h^4/180 over the band."""
    snap = make([[1.0, Ly / 2, 2.0]], box=(5.0, Ly, 20.0), periodic=(1, 0, 0))
    y, wts = cgf._span_nodes(snap, CGSpec(axis="yz", w=w, wall_band=band))
    lo, hi = band, Ly - band
    n = y.size
    h = (hi - lo) / (n - 1)
    assert y[0] == pytest.approx(lo, abs=1e-12) and y[-1] == pytest.approx(hi, abs=1e-12)
    assert np.allclose(np.diff(y), h, rtol=1e-12)
    assert n % 2 == 1 and n >= 3
    assert h <= 0.5 * w * (1 + 1e-12)
    if n > 3:
        assert (hi - lo) / (n - 3) > 0.5 * w
    assert wts.sum() == pytest.approx(1.0, rel=1e-14)
    for k in range(4):
        exact = (hi ** (k + 1) - lo ** (k + 1)) / ((k + 1) * (hi - lo))
        assert wts @ y**k == pytest.approx(exact, rel=1e-12), k
    exact4 = (hi**5 - lo**5) / (5 * (hi - lo))
    assert wts @ y**4 - exact4 == pytest.approx(24 * h**4 / 180, rel=1e-6)


@pytest.mark.parametrize("Ly,w", [(6.0, 0.3), (6.0, 1.0), (2.0, 1.0)])
def test_span_nodes_over_a_periodic_y_are_uniform_and_fine_enough(Ly, w):
    """Periodic y: the trapezoid rule on equally spaced nodes over one period (equal weights),
    spaced <= w/2: exact to ~exp(-2 pi^2 (w/h)^2) for the Gaussian image sums."""
    snap = make([[1.0, 1.0, 2.0]], box=(5.0, Ly, 20.0), periodic=(1, 1, 0))
    y, wts = cgf._span_nodes(snap, CGSpec(axis="yz", w=w))
    n = y.size
    assert np.allclose(np.diff(y), Ly / n, rtol=1e-12) and Ly / n <= 0.5 * w * (1 + 1e-12)
    assert np.allclose(wts, 1.0 / n, rtol=1e-14)


# ----------------------------------------------------------------------------- CGSpec

def test_cgspec_validates_and_converts():
    with pytest.raises(ValueError, match="method must be"):
        CGSpec(method="fast")
    for bad in ("abc", None, float("nan"), float("inf"), 0.0, -1.0):
        with pytest.raises(ValueError, match="kernel width"):
            CGSpec(w=bad)
    spec = CGSpec(w="0.25")
    assert spec.w == 0.25 and type(spec.w) is float
    assert type(CGSpec(w=np.float32(0.5)).w) is float and type(CGSpec(w=1).w) is float
    for bad in (1, 0, 2.5, -3):
        with pytest.raises(ValueError, match="points must be"):
            CGSpec(points=bad)
    assert CGSpec(points=2).points == 2
    for bad in ((5.0, 1.0), (1.0, 1.0), (0.0, float("inf")), (float("nan"), 1.0), (-float("inf"), 0.0)):
        with pytest.raises(ValueError, match="z_range must be"):
            CGSpec(z_range=bad)
    assert CGSpec(z_range=(-1.0, 2.0)).z_range == (-1.0, 2.0)
    for bad in (-1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="wall_band must be"):
            CGSpec(wall_band=bad)
    assert CGSpec(wall_band=0.0).wall_band == 0.0 and CGSpec(wall_band=0.5).wall_band == 0.5
