"""Coarse-graining (CG) of DEM snapshots into continuum profiles (paper Sec. 2.2, eqs. 5–17).

Units d = rho_p = g = 1. Works on plain arrays (:class:`harness.snapshot.Snapshot`), so it does
not need YADE.

Kernel
------
psi is the 3-D Gaussian of eq. 7 with standard deviation ``w``. Periodic directions are
integrated *exactly*: integrating eq. 7 over a whole period of x (and y) of every periodic image
gives a 1-D (2-D) Gaussian in the resolved coordinate(s) divided by the cell length (area), so

* ``axis="z"`` (no sidewalls; x and y periodic):  psi -> phi_w(z - z_i) / (L_x L_y);
* ``axis="yz"`` (sidewalls; x periodic): psi -> phi_w(y - y_i) phi_w(z - z_i) / L_x, followed by a
  spanwise average over y in [b, L_y - b] (b = ``wall_band``, default 2 d: the paper's exclusion
  of measurements within two diameters of the walls); Simpson's rule on nodes spaced <= w/2.

Cut-off: none in the physics. The Gaussian is only dropped where it is below double precision
relative to its peak (beyond 8.5 w: phi(8.5 w)/phi(0) = 2e-16; the erf saturates to 0 or 1 there),
which is where the fast paths skip work; contact line integrals along z are exact (erf). If a
resolved axis is marked periodic, the kernel is summed over all periodic images within 8.5 w.

Fields (only flowing particles, ``fixed == False``, contribute to the particle sums)
---------------------------------------------------------------------------------
* rho = sum m_i psi (eq. 6); nu = sum V_i psi with V_i = (4/3) pi r_i^3 (eq. 8).
* M = sum m_i v_i psi (eq. 10), V = M / rho (eq. 11).
* sigma^k = sum m_i C_i C_i psi with C_i = v_i - V(r) the fluctuation about the local mean at the
  field point (eqs. 12–13). Evaluated through the exact identity sum m C C psi =
  sum m v v psi - rho V V after subtracting the snapshot's mean flowing velocity (a Galilean shift
  that leaves C unchanged and keeps the cancellation small).
* sigma^c (eq. 14) = sum_contacts F ⊗ b ∫_0^1 psi(r - r_0 + s b) ds, with F the force on the
  flowing particle at r_0 and b its branch vector: b = r_i - r_j (image of j) for two flowing
  particles, b = r_i - c (c = contact point) for a flowing particle touching a fixed particle or a
  wall (the second sum of eq. 14: the stress ends at the contact point). Fixed–fixed contacts are
  ignored. Along z the line integral is exact: [Phi((z - z_1)/w) - Phi((z - z_0)/w)] / b_z, and for
  |b_z| < 1e-4 w the midpoint expansion phi(z - z_m)(1 + b_z^2/24 (u^2/w^4 - 1/w^2)) (error
  ~ (b_z/w)^4 / 1920 < 1e-19) avoids the 0/0; above it the rounding error of the erf difference
  is < 6e-16 w/|b_z| < 6e-12 relative. In ``yz`` mode the line integral uses composite 2-point
  Gauss–Legendre panels no longer than w/2 along the branch (relative error ~1e-5).
  Index convention: sigma_ab = sum F_a b_b, compression positive; the static momentum balance
  reads ∂_b sigma_ab = rho g_a, so in a chute sigma_xz < 0 and EKT's shear stress s = -sigma_xz.
* p = tr(sigma)/3 (eq. 15); T = tr(sigma^k)/(3 rho) (eq. 16).
* Q_z: fluctuation-energy flux, kinetic part 1/2 sum m C^2 C_z psi plus collisional part
  sum_contacts (F · C̄) b_z ∫psi ds with C̄ = 1/2 (v_i + v_j) - V(r) for flowing pairs (the
  Irving–Kirkwood / Babic 1997 / Glasser & Goldhirsch 2001 form: work done across the contact at
  the mean of the two velocities, fluctuations about the local mean at the field point) and
  C̄ = v_i - V(r) for contacts with fixed particles/walls (the boundary does not move, so the power
  crossing the segment from r_i to the contact point is F · v_i). Sign: Q_z < 0 means energy flows
  down (into the base).
* gamma_dot = ∂V_x/∂z by the *analytic* derivative of the kernel ratio,
  (∂_z M_x - V_x ∂_z rho)/rho with ∂_z of the Gaussian (no finite difference, no grid dependence).
* Scale correction (eq. 17, option ``correct_scale``): for V linear over the kernel width the
  kernel adds rho w^2 Σ_k ∂_k V_a ∂_k V_b (k over resolved axes) to sigma^k_ab; this is subtracted.
  For V = (V_x(z), 0, 0) it is rho gamma_dot^2 w^2 on sigma_xx, i.e. p and T decrease by
  rho gamma_dot^2 w^2 / 3 and gamma_dot^2 w^2 / 3: exactly eq. 17 of the paper on the trace
  (the paper writes it as an isotropic subtraction; the tensor form puts it where the kernel put
  it, on xx, and leaves syy, szz, sxz unchanged).

In ``yz`` mode the kernel densities, sigma^k (about the local V(y, z)), the correction, sigma^c
and Q_z are formed on the (y, z) grid and then averaged over y; V, T, p and gamma_dot are formed
from the averaged densities (V = <M>/<rho>, T = tr<sigma^k>/(3<rho>)).

Evaluation: on a uniform z grid (the CLI's) the sums use an exact Hermite expansion about a
lattice (:class:`_Lattice`, truncation < 1e-16 of the kernel peak per source, one cached
geometry table per (grid, w)); otherwise, or with ``method="direct"``, full (points x sources)
tables of exp and erf. Both agree to ~1e-14 of each field's maximum. Ratio fields (V, T,
gamma_dot) are NaN where rho < 1e-10 max(rho) (no particle within ~6.8 w: the ratio is not
resolved in double precision there). Cost for 3500 + 180 particles, ~6300 contacts, 400 points:
~25 ms CPU per snapshot (benchmarks/bench_cg.py); linear in particles+contacts and in points.

Time averaging: :class:`CGAccumulator` adds one snapshot at a time (memory independent of the
number of snapshots) and gives the mean of every field with a standard error from streaming
block averaging (:class:`BlockAverager`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
from scipy.special import ndtr

from .snapshot import WALL_ID, Snapshot, load_snapshot

FIELDS = ("nu", "rho", "vx", "vy", "vz", "T", "p", "sxx", "syy", "szz", "sxz", "Qz", "gamma_dot")
#: fields that need contact data (NaN when a snapshot has no contact keys)
CONTACT_FIELDS = ("p", "sxx", "syy", "szz", "sxz", "Qz")
AXES = ("z", "yz")
#: below this |b_z| / w the erf difference is replaced by its midpoint expansion
FLAT_BRANCH = 1e-4
_SQ2PI = math.sqrt(2.0 * math.pi)
#: ratio fields (V, T, gamma_dot) are NaN where rho < EMPTY * max(rho) over the grid
EMPTY = 1e-10


@dataclass(frozen=True)
class CGSpec:
    """What to coarse-grain: ``axis`` "z" or "yz", Gaussian std ``w`` > 0 (in d), ``points``
    z-points, ``z_range`` (zmin, zmax) or None (from the first snapshot: lowest particle bottom
    to highest flowing particle top + 2 w), ``correct_scale`` (eq. 17), ``wall_band`` excluded
    next to each sidewall in ``yz`` mode (default 2 d; with periodic y the whole period is
    averaged and no band is excluded). ``method`` "auto" uses the exact lattice
    expansion (:class:`_Lattice`) on a uniform z grid in ``z`` mode; "direct" evaluates the full
    (points x particles) kernel tables (the two agree to ~1e-14; "direct" is the reference)."""

    axis: str = "z"
    w: float = 1.0
    points: int = 400
    z_range: tuple[float, float] | None = None
    correct_scale: bool = False
    wall_band: float = 2.0
    method: str = "auto"

    def __post_init__(self) -> None:
        if self.method not in ("auto", "direct"):
            raise ValueError(f"method must be 'auto' or 'direct', got {self.method!r}")
        if self.axis not in AXES:
            raise ValueError(f"axis must be one of {AXES}, got {self.axis!r}")
        try:
            w = float(self.w)
        except (TypeError, ValueError):
            w = float("nan")
        if not (math.isfinite(w) and w > 0):
            raise ValueError(f"w (kernel width) must be a finite number > 0, got {self.w!r}")
        object.__setattr__(self, "w", w)
        if int(self.points) != self.points or self.points < 2:
            raise ValueError(f"points must be an integer >= 2, got {self.points!r}")
        if self.z_range is not None:
            lo, hi = self.z_range
            if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
                raise ValueError(f"z_range must be finite with zmax > zmin, got {self.z_range!r}")
        if not (math.isfinite(self.wall_band) and self.wall_band >= 0):
            raise ValueError(f"wall_band must be >= 0, got {self.wall_band!r}")


def default_z(snap: Snapshot, spec: CGSpec) -> np.ndarray:
    """The z grid: ``spec.z_range`` or the default range of :class:`CGSpec`."""
    if spec.z_range is not None:
        lo, hi = spec.z_range
    else:
        z, r = snap.pos[:, 2], snap.radius
        flow = ~snap.fixed
        lo = float(np.min(z - r))
        hi = float(np.max((z + r)[flow])) + 2.0 * spec.w if flow.any() else float(np.max(z + r))
    return np.linspace(lo, hi, int(spec.points))


# ----------------------------------------------------------------------------- kernels (1-D)

def _images(snap: Snapshot, axis: int, w: float) -> np.ndarray:
    """Offsets of periodic images summed in a *resolved* direction (just 0 if not periodic):
    enough images that every point within 8.5 w (phi < 1e-16 phi(0) beyond) of any grid point
    or (possibly unwrapped, by up to a period) particle is included."""
    if not snap.periodic[axis]:
        return np.zeros(1)
    L = float(snap.box[axis])
    k = 2 + int(math.ceil(8.5 * w / L))
    return L * np.arange(-k, k + 1, dtype=float)


def _phi(grid: np.ndarray, x: np.ndarray, w: float, images: np.ndarray, deriv: bool = False):
    """phi_w(grid - x) summed over images, shape (len(grid), len(x)); with ``deriv`` also its
    derivative with respect to the grid coordinate. In-place arithmetic: this is the hot loop."""
    val = der = None
    c = 1.0 / (_SQ2PI * w)
    for off in images:
        t = np.subtract.outer(grid, x + off)
        t *= 1.0 / w
        g = t * t
        g *= -0.5
        np.exp(g, out=g)
        g *= c
        if deriv:
            t *= g
            t *= -1.0 / w  # d/dz phi = -(u / w^2) phi
            der = t if der is None else der + t
        val = g if val is None else val + g
    return val, der


class _KernelBase:
    def evaluate(self, pos, moments, dmoments, seg):
        """Particle densities, their gradients and (if ``seg``) the contact line integrals."""
        dens, grad = self.particles(pos, moments, dmoments)
        return dens, grad, (None if seg is None else self.contacts(*seg))


class _Kernel1D(_KernelBase):
    """Particle and contact sums for z-resolved CG over a grid of P points (x, y integrated)."""

    def __init__(self, snap: Snapshot, z: np.ndarray, w: float):
        self.z, self.w = z, w
        self.img = _images(snap, 2, w)
        self.norm = 1.0 / (snap.box[0] * snap.box[1])

    def particles(self, pos: np.ndarray, moments: np.ndarray, dmoments: np.ndarray):
        phi, dphi = _phi(self.z, pos[:, 2], self.w, self.img, deriv=True)
        dens = (phi @ moments).T * self.norm
        grad = {"z": (dphi @ dmoments).T * self.norm}
        return dens, grad

    def contacts(self, p0: np.ndarray, p1: np.ndarray, coef: np.ndarray) -> np.ndarray:
        """sum_c coef_c ∫_0^1 psi(r - p0_c + s (p0_c - p1_c)) ds, shape (ncoef, P)."""
        z, w = self.z, self.w
        out = np.zeros((coef.shape[1], z.size))
        if coef.shape[0] == 0:
            return out
        bz = p0[:, 2] - p1[:, 2]
        flat = np.abs(bz) < FLAT_BRANCH * w
        if flat.any():
            zm = 0.5 * (p0[flat, 2] + p1[flat, 2])
            b2 = bz[flat] ** 2
            acc = np.zeros((z.size, zm.size))
            for off in self.img:
                u = z[:, None] - (zm[None, :] + off)
                g = np.exp(-0.5 * (u / w) ** 2) / (_SQ2PI * w)
                acc += g * (1.0 + b2[None, :] / 24.0 * (u * u / w**4 - 1.0 / w**2))
            out += (acc @ coef[flat]).T
        reg = ~flat
        if reg.any():
            # [Phi((z - z1)/w) - Phi((z - z0)/w)] / b_z, scattered onto the distinct endpoints
            g = coef[reg] / bz[reg, None]
            ends, inv = np.unique(np.concatenate([p1[reg, 2], p0[reg, 2]]), return_inverse=True)
            k = int(reg.sum())
            sign = np.concatenate([np.ones(k), -np.ones(k)])
            G = np.empty((ends.size, coef.shape[1]))
            for c in range(coef.shape[1]):
                G[:, c] = np.bincount(inv, weights=sign * np.tile(g[:, c], 2), minlength=ends.size)
            cdf = None
            for off in self.img:
                t = np.subtract.outer(z, ends + off)
                t *= 1.0 / w
                ndtr(t, out=t)
                cdf = t if cdf is None else cdf + t
            out += (cdf @ G).T
        return out * self.norm


class _Lattice:
    """Exact Gaussian sums on a *uniform* grid z_p = z0 + p h without a full (P, N) table.

    Every source x is written as x = z0 + (n + f) h/r (n integer, |f| <= 1/2, r >= 1 chosen so
    that delta = h/(r w) <= 0.5), so that t = (z_p - x)/w = t_m - s with t_m = m delta on a
    lattice (m = p r - n) and |s| <= delta/2. The kernel is expanded in its Taylor series in s,
    K(t_m - s) = sum_k (-s)^k/k! K^(k)(t_m), with K^(k) from Hermite polynomials (phi^(k) =
    (-1)^k He_k phi), truncated where the remainder < 1.1 |s|^K / sqrt(K!) < 1e-16 (Cramér's
    bound on He_k phi). Sources are binned by n, so a sum costs one (P, K nb) @ (K nb, C) product
    with a geometry-only table that is built once per (grid, w) and cached. Beyond |t| = 9.5 the
    kernels are 0 (phi < 1e-19) or saturate (Phi = 0 or 1): the lattice is clamped there.
    """

    _cache: dict = {}

    def __new__(cls, z: np.ndarray, w: float):
        key = (float(z[0]), float(z[-1]), int(z.size), float(w))
        obj = cls._cache.get(key)
        if obj is None:
            obj = super().__new__(cls)
            obj._build(z, w)
            if len(cls._cache) > 4:
                cls._cache.clear()
            cls._cache[key] = obj
        return obj

    def _build(self, z: np.ndarray, w: float) -> None:
        P = z.size
        h = (z[-1] - z[0]) / (P - 1)
        self.P, self.w, self.z0 = P, w, float(z[0])
        self.r = max(1, int(math.ceil(h / (0.5 * w))))
        self.hs = h / self.r
        self.delta = self.hs / w
        s = 0.5 * self.delta
        K = 2
        while 1.1 * s**K / math.sqrt(math.factorial(K)) > 1e-16:
            K += 1
        self.K = K
        M = int(math.ceil(9.5 / self.delta)) + 1
        self.n_lo, self.n_hi = -M - 1, (P - 1) * self.r + M + 1
        nb = self.n_hi - self.n_lo + 1
        t = np.arange(-M, M + 1) * self.delta
        he = [np.ones_like(t), t.copy()]
        for k in range(1, K + 1):
            he.append(t * he[k] - k * he[k - 1])
        pdf = np.exp(-0.5 * t * t) / _SQ2PI
        rows = [ndtr(t)] + [(-1) ** j * he[j] * pdf for j in range(K + 2)]  # Phi, D_0 .. D_{K+1}
        idx = np.clip(np.arange(P)[:, None] * self.r - (np.arange(nb)[None, :] + self.n_lo), -M, M) + M
        self.G = np.empty((P, nb, len(rows)))  # G[p, n, j] = row_j(t at lattice index p r - n)
        for j, row in enumerate(rows):
            self.G[:, :, j] = row[idx]
        self.nb = nb

    #: kind -> (first table row, power of 1/w): phi_w, d/dz phi_w, d2/dz2 phi_w, Phi((z - x)/w)
    KINDS = {"phi": (1, 1), "dphi": (2, 2), "d2phi": (3, 3), "cdf": (0, 0)}

    def sums(self, requests: list[tuple[np.ndarray, dict[str, np.ndarray]]]) -> list[dict[str, np.ndarray]]:
        """For each request (x, {kind: coef}) the sums {kind: sum_i coef_i,c K_kind(z_p - x_i)}
        of shape (P, C); all requests share one product of the table, restricted to the occupied
        lattice bins, with the binned Taylor coefficients."""
        K, nb, R = self.K, self.nb, self.K + 3
        P = self.P
        binned, ctot = [], 0
        for x, coefs in requests:
            if x.size == 0:
                binned.append((None, coefs))
                continue
            c = (x - self.z0) / self.hs
            n = np.rint(c)
            s = (c - n) * self.delta
            out_of = (n < self.n_lo) | (n > self.n_hi)
            n = np.clip(n, self.n_lo, self.n_hi).astype(np.int64) - self.n_lo
            s[out_of] = 0.0  # clamped lattice: the kernel is saturated there, no Taylor terms
            order = np.argsort(n, kind="stable")
            ns, s = n[order], s[order]
            pw = np.empty((x.size, K))  # (-s)^k / k!, sorted by bin
            pw[:, 0] = 1.0
            for k in range(1, K):
                pw[:, k] = pw[:, k - 1] * (-s / k)
            starts = np.flatnonzero(np.r_[True, ns[1:] != ns[:-1]])
            binned.append(((pw, order, ns, starts), coefs))
            ctot += sum(v.shape[1] for v in coefs.values())
        occupied = [b[0][2] for b in binned if b[0] is not None]
        results: list[dict[str, np.ndarray]] = []
        if not occupied:
            return [{k: np.zeros((P, v.shape[1])) for k, v in coefs.items()} for _, coefs in requests]
        b0 = min(int(o[0]) for o in occupied)
        b1 = max(int(o[-1]) for o in occupied) + 1
        A = np.zeros((b1 - b0, R, ctot))
        layout, col = [], 0
        for data, coefs in binned:
            entry = {}
            for kind, coef in coefs.items():
                row, pw_w = self.KINDS[kind]
                C = coef.shape[1]
                if data is None:
                    entry[kind] = (None, C, pw_w)
                    continue
                pw, order, ns, starts = data
                a = pw[:, :, None] * coef[order][:, None, :]
                A[ns[starts] - b0, row:row + K, col:col + C] += np.add.reduceat(a, starts, axis=0)
                entry[kind] = (col, C, pw_w)
                col += C
            layout.append(entry)
        # a view: G[:, b0:b1, :] keeps unit stride in its merged last two axes
        out = self.G[:, b0:b1, :].reshape(P, (b1 - b0) * R) @ A.reshape((b1 - b0) * R, ctot)
        for entry in layout:
            results.append({kind: (np.zeros((P, C)) if c0 is None else out[:, c0:c0 + C] / self.w**p)
                            for kind, (c0, C, p) in entry.items()})
        return results

    @staticmethod
    def fits(z: np.ndarray, w: float, limit: float = 8e6) -> bool:
        """Whether the cached table stays below ``limit`` doubles (else use the direct sums)."""
        P = z.size
        h = (z[-1] - z[0]) / (P - 1)
        r = max(1, int(math.ceil(h / (0.5 * w))))
        delta = h / (r * w)
        K = 2
        while 1.1 * (0.5 * delta) ** K / math.sqrt(math.factorial(K)) > 1e-16:
            K += 1
        nb = (P - 1) * r + 2 * (int(math.ceil(9.5 / delta)) + 1) + 3
        return P * (K + 3) * nb <= limit


class _LatticeKernel1D(_Kernel1D):
    """:class:`_Kernel1D` on a uniform grid through :class:`_Lattice` (same results to ~1e-15)."""

    def __init__(self, snap: Snapshot, z: np.ndarray, w: float):
        super().__init__(snap, z, w)
        self.lat = _Lattice(z, w)

    def _src(self, *requests):
        reps = self.img.size
        if reps > 1:
            requests = [(np.concatenate([x + off for off in self.img]),
                         {k: np.tile(v, (reps, 1)) for k, v in coefs.items()}) for x, coefs in requests]
        return self.lat.sums(list(requests))

    def evaluate(self, pos, moments, dmoments, seg):
        # particles and contacts share one product with the cached table
        req = [(pos[:, 2], {"phi": moments, "dphi": dmoments})]
        if seg is not None:
            p0, p1, coef = seg
            bz = p0[:, 2] - p1[:, 2]
            flat = np.abs(bz) < FLAT_BRANCH * self.w
            reg = ~flat
            g = coef[reg] / bz[reg, None]
            # regular: [Phi((z - z1)/w) - Phi((z - z0)/w)] / b_z; flat: phi + b_z^2/24 phi''
            req.append((np.concatenate([p1[reg, 2], p0[reg, 2]]), {"cdf": np.concatenate([g, -g])}))
            req.append((0.5 * (p0[flat, 2] + p1[flat, 2]),
                        {"phi": coef[flat], "d2phi": coef[flat] * (bz[flat, None] ** 2 / 24.0)}))
        r = self._src(*req)
        dens, grad = r[0]["phi"].T * self.norm, {"z": r[0]["dphi"].T * self.norm}
        sc = None
        if seg is not None:
            sc = (r[1]["cdf"] + r[2]["phi"] + r[2]["d2phi"]).T * self.norm
        return dens, grad, sc


class _Kernel2D(_KernelBase):
    """Particle and contact sums for (y, z)-resolved CG on a (Ny, Nz) grid (x integrated).

    Separable: sum_i f_i a(y - y_i) b(z - z_i) is a matrix product per column. With non-periodic
    y (sidewalls) and ``banded``, y nodes are taken in chunks and only sources within 8.5 w of a
    chunk enter (phi(8.5 w) / phi(0) = 2e-16: the same double-precision exactness as the rest).
    """

    CHUNK = 12

    def __init__(self, snap: Snapshot, y: np.ndarray, z: np.ndarray, w: float, banded: bool = True):
        self.y, self.z, self.w = y, z, w
        self.imy, self.imz = _images(snap, 1, w), _images(snap, 2, w)
        self.norm = 1.0 / snap.box[0]
        self.banded = banded and self.imy.size == 1

    def _sum2d(self, ys, zs, terms):
        """terms: list of (d/dy?, d/dz?, coef (n, C)) -> list of (C, Ny, Nz) arrays."""
        ny = self.y.size
        out = [np.zeros((c.shape[1], ny, self.z.size)) for _, _, c in terms]
        if ys.size == 0:
            return out
        need_dy = any(t[0] for t in terms)
        need_dz = any(t[1] for t in terms)
        if self.banded:
            order = np.argsort(ys, kind="stable")
            ysort = ys[order]
            cut = 8.5 * self.w
            chunks = []
            for j0 in range(0, ny, self.CHUNK):
                j1 = min(ny, j0 + self.CHUNK)
                lo = np.searchsorted(ysort, self.y[j0] - cut)
                hi = np.searchsorted(ysort, self.y[j1 - 1] + cut, side="right")
                chunks.append((j0, j1, order[lo:hi]))
        else:
            chunks = [(0, ny, slice(None))]
        for j0, j1, sel in chunks:
            py, dpy = _phi(self.y[j0:j1], ys[sel], self.w, self.imy, deriv=need_dy)
            pz, dpz = _phi(self.z, zs[sel], self.w, self.imz, deriv=need_dz)
            for t, (dy, dz, coef) in enumerate(terms):
                ay, az = (dpy if dy else py), (dpz if dz else pz)
                cs = coef[sel]
                for c in range(cs.shape[1]):
                    out[t][c, j0:j1] += (ay * cs[:, c]) @ az.T
        return out

    def particles(self, pos, moments, dmoments):
        dens, gy, gz = self._sum2d(pos[:, 1], pos[:, 2], [(False, False, moments), (True, False, dmoments),
                                                          (False, True, dmoments)])
        n = self.norm
        return dens * n, {"y": gy * n, "z": gz * n}

    def contacts(self, p0, p1, coef):
        if coef.shape[0] == 0:
            return np.zeros((coef.shape[1], self.y.size, self.z.size))
        # composite 2-point Gauss–Legendre along each branch, panels no longer than w/2
        b = p0 - p1
        blen = float(np.max(np.hypot(b[:, 1], b[:, 2])))
        npanel = max(1, int(math.ceil(blen / (0.5 * self.w))))
        nodes = [(p + 0.5 + 0.5 * xq) / npanel for p in range(npanel) for xq in (-1 / math.sqrt(3), 1 / math.sqrt(3))]
        q = np.concatenate([p0 - s * b for s in nodes])  # points on the segments p0 -> p1
        wq = np.tile(coef * (0.5 / npanel), (len(nodes), 1))
        (out,) = self._sum2d(q[:, 1], q[:, 2], [(False, False, wq)])
        return out * self.norm


# ----------------------------------------------------------------------------- one snapshot

def _contact_segments(snap: Snapshot, u: np.ndarray):
    """Segments of eq. 14 with the force on the flowing end: p0 (flowing centre), p1 (other end),
    F, branch b = p0 - p1, and the velocity whose power crosses the segment (u: shifted v)."""
    i, j = snap.id1, snap.id2
    wall = j == WALL_ID
    jj = np.where(wall, 0, j)
    fi = snap.fixed[i]
    fj = np.where(wall, True, snap.fixed[jj])
    img_j = snap.pos[jj] + snap.shift
    # both flowing: segment centre i -> image of j, mean velocity of the pair
    a = ~fi & ~fj
    # i flowing, j fixed or wall: centre i -> contact point
    bnd1 = ~fi & fj
    # i fixed, j flowing: centre of j's image -> contact point, force on j = -F
    bnd2 = fi & ~fj
    p0 = np.concatenate([snap.pos[i[a]], snap.pos[i[bnd1]], img_j[bnd2]])
    p1 = np.concatenate([img_j[a], snap.contact_point[bnd1], snap.contact_point[bnd2]])
    F = np.concatenate([snap.force[a], snap.force[bnd1], -snap.force[bnd2]])
    vel = np.concatenate([0.5 * (u[i[a]] + u[jj[a]]), u[i[bnd1]], u[jj[bnd2]]])
    return p0, p1, F, vel


def _local_fields(snap: Snapshot, kern, spec: CGSpec) -> dict[str, np.ndarray]:
    """Kernel densities at every grid point: rho, nu, M, sigma^k (optionally corrected),
    sigma^c, q_z and the z-gradients of rho and M_x. Arrays have the grid's shape."""
    flow = ~snap.fixed
    pos, m = snap.pos[flow], snap.mass[flow]
    u0 = (m[:, None] * snap.vel[flow]).sum(0) / m.sum() if flow.any() else np.zeros(3)
    u = snap.vel - u0  # Galilean shift: C = v - V is unchanged
    uf = u[flow]
    vol = (4.0 / 3.0) * math.pi * snap.radius[flow] ** 3
    ux, uy, uz = uf.T
    u2 = ux * ux + uy * uy + uz * uz
    mom = np.column_stack([m, vol, m * ux, m * uy, m * uz, m * ux * ux, m * uy * uy, m * uz * uz,
                           m * ux * uy, m * ux * uz, m * uy * uz, m * u2 * uz])
    dmom = np.column_stack([m, m * ux, m * uy, m * uz])
    seg = None
    if snap.has_contacts:
        p0, p1, F, cv = _contact_segments(snap, u)
        b = p0 - p1
        coef = np.column_stack([F[:, 0] * b[:, 0], F[:, 1] * b[:, 1], F[:, 2] * b[:, 2], F[:, 0] * b[:, 2],
                                F[:, 1] * b[:, 2], (F * cv).sum(1) * b[:, 2]])
        seg = (p0, p1, coef)
    dens, grad, sc = kern.evaluate(pos, mom, dmom, seg)
    rho = dens[0]
    # where rho < EMPTY max(rho) (no particle within ~6.8 w) the ratio M / rho is not resolved in
    # double precision: V = 0 there keeps sigma^k, q^k at their (negligible) raw sums
    empty = rho <= EMPTY * np.max(rho)
    with np.errstate(divide="ignore", invalid="ignore"):
        V = np.where(empty, 0.0, dens[2:5] / np.where(empty, 1.0, rho))
        S = {"xx": dens[5], "yy": dens[6], "zz": dens[7], "xy": dens[8], "xz": dens[9], "yz": dens[10]}
        ab = {"xx": (0, 0), "yy": (1, 1), "zz": (2, 2), "xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
        sk = {c: S[c] - rho * V[a] * V[b] for c, (a, b) in ab.items()}
        # kinetic flux 1/2 sum m C^2 C_z psi expanded in moments of u about V(r)
        Vz = V[2]
        trS = S["xx"] + S["yy"] + S["zz"]
        S_z = (S["xz"], S["yz"], S["zz"])
        qk = 0.5 * (dens[11] - Vz * trS - 2.0 * sum(V[a] * S_z[a] for a in range(3))
                    + 2.0 * rho * Vz * (V[0] ** 2 + V[1] ** 2 + V[2] ** 2))
        dV = {k: np.where(empty, 0.0, (g[1:4] - V * g[0]) / np.where(empty, 1.0, rho)) for k, g in grad.items()}
        if spec.correct_scale:
            w2 = spec.w**2
            for c, (a, b) in ab.items():
                sk[c] = sk[c] - rho * w2 * sum(d[a] * d[b] for d in dV.values())
    out = {"rho": rho, "nu": dens[1], "Mx": dens[2], "My": dens[3], "Mz": dens[4],
           "drho_z": grad["z"][0], "dMx_z": grad["z"][1], "qk": qk}
    out.update({f"sk_{c}": v for c, v in sk.items()})
    if sc is not None:
        out.update({"sc_xx": sc[0], "sc_yy": sc[1], "sc_zz": sc[2], "sc_xz": sc[3]})
        with np.errstate(invalid="ignore"):
            out["qc"] = sc[5] - (V[0] * sc[3] + V[1] * sc[4] + V[2] * sc[2])
    else:
        nan = np.full_like(rho, np.nan)
        out.update({k: nan for k in ("sc_xx", "sc_yy", "sc_zz", "sc_xz", "qc")})
    out["u0x"] = u0[0]
    out["u0y"] = u0[1]
    out["u0z"] = u0[2]
    return out


def _final_fields(loc: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Profile columns from (spanwise-averaged) densities."""
    rho = np.where(loc["rho"] > EMPTY * np.max(loc["rho"]), loc["rho"], np.nan)  # NaN: ratios undefined
    with np.errstate(divide="ignore", invalid="ignore"):
        trk = loc["sk_xx"] + loc["sk_yy"] + loc["sk_zz"]
        trc = loc["sc_xx"] + loc["sc_yy"] + loc["sc_zz"]
        return {
            "nu": loc["nu"], "rho": loc["rho"],
            "vx": loc["Mx"] / rho + loc["u0x"], "vy": loc["My"] / rho + loc["u0y"],
            "vz": loc["Mz"] / rho + loc["u0z"],
            "T": trk / (3.0 * rho), "p": (trk + trc) / 3.0,
            "sxx": loc["sk_xx"] + loc["sc_xx"], "syy": loc["sk_yy"] + loc["sc_yy"],
            "szz": loc["sk_zz"] + loc["sc_zz"], "sxz": loc["sk_xz"] + loc["sc_xz"],
            "Qz": loc["qk"] + loc["qc"],
            "gamma_dot": (loc["dMx_z"] - loc["Mx"] / rho * loc["drho_z"]) / rho,
        }


def _span_nodes(snap: Snapshot, spec: CGSpec):
    """y nodes and Simpson weights (summing to 1) of the spanwise average."""
    Ly = float(snap.box[1])
    h = 0.5 * spec.w
    if snap.periodic[1]:
        n = max(8, int(math.ceil(Ly / h)))
        return (np.arange(n) + 0.5) * (Ly / n), np.full(n, 1.0 / n)
    lo, hi = spec.wall_band, Ly - spec.wall_band
    if hi <= lo:
        raise ValueError(f"{snap.source}: wall_band {spec.wall_band:g} leaves nothing of L_y = {Ly:g}")
    n = max(3, int(math.ceil((hi - lo) / h)) + 1)
    n += (n + 1) % 2  # odd for Simpson
    y = np.linspace(lo, hi, n)
    wts = np.ones(n)
    wts[1:-1:2], wts[2:-1:2] = 4.0, 2.0
    return y, wts / wts.sum()


def coarse_grain_snapshot(snap: Snapshot, spec: CGSpec, z: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """All profile fields (:data:`FIELDS`) of one snapshot on the z grid (default
    :func:`default_z`); in ``yz`` mode spanwise averaged over the band of :class:`CGSpec`."""
    z = default_z(snap, spec) if z is None else np.asarray(z, float)
    if spec.axis == "z":
        if not (snap.periodic[0] and snap.periodic[1]):
            raise ValueError(f"{snap.source}: axis 'z' integrates x and y exactly and needs both periodic "
                             f"(periodic = {snap.periodic.tolist()}); use axis 'yz' with sidewalls")
        dz = np.diff(z)
        uniform = z.size > 2 and np.all(dz > 0) and np.ptp(dz) <= 1e-9 * dz[0]
        fast = uniform and spec.method == "auto" and _Lattice.fits(z, spec.w)
        kern = _LatticeKernel1D if fast else _Kernel1D
        loc = _local_fields(snap, kern(snap, z, spec.w), spec)
    else:
        if not snap.periodic[0]:
            raise ValueError(f"{snap.source}: axis 'yz' integrates x exactly and needs x periodic")
        y, wts = _span_nodes(snap, spec)
        loc2 = _local_fields(snap, _Kernel2D(snap, y, z, spec.w, banded=spec.method == "auto"), spec)
        loc = {k: (np.tensordot(wts, v, axes=(0, 0)) if np.ndim(v) == 2 else v) for k, v in loc2.items()}
    return _final_fields(loc)


# ----------------------------------------------------------------------------- time averaging

class BlockAverager:
    """Streaming mean and block-averaging standard error of a series of equal-shape arrays.

    Level l holds running sums over blocks of 2**l consecutive samples (Flyvbjerg & Petersen
    1989), so memory is O(log n). The standard error is the largest block estimate
    sqrt(var_l / n_l) over the levels with at least ``min_blocks`` blocks (conservative: it
    reaches the plateau once blocks are longer than the correlation time); with fewer samples
    than ``min_blocks`` the naive estimate of level 0 (n >= 2) is used. The series must be
    equally spaced in time for the blocks to be meaningful.
    """

    def __init__(self, min_blocks: int = 16):
        self.min_blocks = int(min_blocks)
        self._sum: list[np.ndarray] = []
        self._sq: list[np.ndarray] = []
        self._n: list[int] = []
        self._pending: list[np.ndarray | None] = []

    @property
    def n(self) -> int:
        return self._n[0] if self._n else 0

    def add(self, x: np.ndarray) -> None:
        x = np.asarray(x, float)
        level = 0
        while x is not None:
            if level == len(self._n):
                self._sum.append(np.zeros_like(x))
                self._sq.append(np.zeros_like(x))
                self._n.append(0)
                self._pending.append(None)
            self._sum[level] += x
            self._sq[level] += x * x
            self._n[level] += 1
            if self._pending[level] is None:
                self._pending[level], x = x, None
            else:
                x, self._pending[level] = 0.5 * (self._pending[level] + x), None
                level += 1

    def mean(self) -> np.ndarray:
        if not self._n:
            raise ValueError("no samples added")
        return self._sum[0] / self._n[0]

    def _se_level(self, l: int) -> np.ndarray:
        n = self._n[l]
        var = np.maximum(self._sq[l] - self._sum[l] ** 2 / n, 0.0) / (n - 1)
        return np.sqrt(var / n)

    def stderr(self) -> np.ndarray:
        if self.n < 2:
            return np.full_like(self.mean(), np.nan)
        ok = [l for l, n in enumerate(self._n) if n >= self.min_blocks]
        if not ok:
            return self._se_level(0)
        return np.max(np.stack([self._se_level(l) for l in ok]), axis=0)


class CGAccumulator:
    """Streaming time average of CG profiles: ``add(snapshot)`` one at a time, then ``frame()``.

    The z grid is fixed by the first snapshot (or ``z``/``spec.z_range``); every later snapshot
    must have the same box and periodicity. Each snapshot has equal weight; the mean of each
    field is the mean of the per-snapshot fields and ``<field>_se`` its block-averaging standard
    error (:class:`BlockAverager`). A ratio field that is NaN in one snapshot (no mass within
    ~6.8 w of that point) is NaN in the mean."""

    def __init__(self, spec: CGSpec, z: np.ndarray | None = None, min_blocks: int = 16):
        self.spec = spec
        self.z = None if z is None else np.asarray(z, float)
        self._stats = BlockAverager(min_blocks)
        self._box = None
        self.contacts = True
        self.t_first: float | None = None
        self.t_last: float | None = None

    @property
    def n(self) -> int:
        return self._stats.n

    def add(self, snap: Snapshot) -> None:
        if self.z is None:
            self.z = default_z(snap, self.spec)
        if self._box is None:
            self._box = (snap.box.copy(), snap.periodic.copy())
        elif not (np.allclose(self._box[0], snap.box) and np.array_equal(self._box[1], snap.periodic)):
            raise ValueError(f"{snap.source}: box/periodic differ from the first snapshot "
                             f"({self._box[0].tolist()}, {self._box[1].tolist()})")
        fields = coarse_grain_snapshot(snap, self.spec, self.z)
        self.contacts &= snap.has_contacts
        self._stats.add(np.stack([fields[f] for f in FIELDS]))
        if self.t_first is None:
            self.t_first = snap.time
        self.t_last = snap.time

    def frame(self):
        """pandas DataFrame: z, the :data:`FIELDS` and, with > 1 snapshot, ``<field>_se``."""
        import pandas as pd

        if self.n == 0:
            raise ValueError("no snapshots were coarse-grained")
        mean = self._stats.mean()
        cols = {"z": self.z}
        cols.update({f: mean[k] for k, f in enumerate(FIELDS)})
        if self.n > 1:
            se = self._stats.stderr()
            cols.update({f"{f}_se": se[k] for k, f in enumerate(FIELDS)})
        if not self.contacts:
            for f in CONTACT_FIELDS:
                cols[f] = np.full_like(self.z, np.nan)
                if f"{f}_se" in cols:
                    cols[f"{f}_se"] = np.full_like(self.z, np.nan)
        df = pd.DataFrame(cols)
        df.attrs.update(self.summary())
        return df

    def summary(self) -> dict:
        s = self.spec
        return {
            "n_snapshots": self.n, "axis": s.axis, "w": s.w, "points": int(s.points),
            "zmin": float(self.z[0]) if self.z is not None else None,
            "zmax": float(self.z[-1]) if self.z is not None else None,
            "correct_scale": s.correct_scale,
            "wall_band": s.wall_band if s.axis == "yz" else None,
            "contacts": bool(self.contacts),
            "contact_fields_nan": [] if self.contacts else list(CONTACT_FIELDS),
            "t_first": self.t_first,
            "t_last": self.t_last,
            "stderr": "block averaging, max over levels with >= %d blocks" % self._stats.min_blocks
            if self.n >= self._stats.min_blocks else ("naive (fewer snapshots than blocks)" if self.n > 1 else None),
            "kernel": "Gaussian (eq. 7) of std w, no truncation above double precision; "
                      "periodic axes integrated exactly",
        }


def coarse_grain_series(paths: Iterable[str | os.PathLike], axis: str = "z", w: float = 1.0,
                        points: int = 400, correct_scale: bool = False,
                        z_range: tuple[float, float] | None = None, wall_band: float = 2.0):
    """Coarse-grain and time-average snapshot files (streaming); returns the DataFrame of
    :meth:`CGAccumulator.frame` (CSV columns, ``*_se`` with > 1 snapshot; summary in ``.attrs``)."""
    acc = CGAccumulator(CGSpec(axis, w, points, z_range, correct_scale, wall_band))
    for p in paths:
        acc.add(load_snapshot(p))
    return acc.frame()


def momentum_balance(df, gravity: Sequence[float]):
    """Residual of the steady, fully developed momentum balance on a z profile (compression
    positive): d sigma_az / dz = rho g_a for a = x (shear, sxz) and a = z (szz), including the
    kinetic stress. Derivatives by second-order finite differences on the profile grid
    (``numpy.gradient``), so the residual also carries an O(h^2 / w^2) discretisation part.
    Returns a DataFrame: z, dsxz_dz, rho_gx, res_x, dszz_dz, rho_gz, res_z. Useful on DEM output
    to check the whole chain (snapshot conventions, forces, CG) before comparing with EKT."""
    import pandas as pd

    g = np.asarray(gravity, float)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise ValueError(f"gravity must be 3 finite numbers, got {gravity!r}")
    z = df["z"].to_numpy()
    out = {"z": z}
    for comp, a, name in (("sxz", 0, "x"), ("szz", 2, "z")):
        d = np.gradient(df[comp].to_numpy(), z)
        rg = df["rho"].to_numpy() * g[a]
        out[f"d{comp}_dz"], out[f"rho_g{name}"], out[f"res_{name}"] = d, rg, d - rg
    return pd.DataFrame(out)
