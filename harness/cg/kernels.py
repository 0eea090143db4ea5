"""Gaussian kernel sums of the coarse-graining (paper eq. 7), exact in double precision.

Units d = rho_p = g = 1. psi is the 3-D Gaussian of eq. 7 with standard deviation ``w``. Periodic
directions are integrated *exactly*: integrating eq. 7 over a whole period of x (and y) of every
periodic image gives a 1-D (2-D) Gaussian in the resolved coordinate(s) divided by the cell
length (area), so

* ``axis="z"`` (no sidewalls; x and y periodic):  psi -> phi_w(z - z_i) / (L_x L_y);
* ``axis="yz"`` (sidewalls; x periodic): psi -> phi_w(y - y_i) phi_w(z - z_i) / L_x.

Cut-off: none in the physics. The Gaussian is only dropped where it is below double precision
relative to its peak (beyond 8.5 w: phi(8.5 w)/phi(0) = 2e-16; the erf saturates to 0 or 1 there),
which is where the fast paths skip work. If a resolved axis is marked periodic, the kernel is
summed over all periodic images within 8.5 w.

Three kinds of sums, each ``sum_c coef_c K(r - x_c)``: point sources (particles, and the point
sources of the dissipation rate), their z-gradient, and contact line integrals
``int_0^1 psi(r - p0 + s (p0 - p1)) ds``. Along z the line integral is exact:
[Phi((z - z_1)/w) - Phi((z - z_0)/w)] / b_z, and for |b_z| < 1e-4 w the midpoint expansion
phi(z - z_m)(1 + b_z^2/24 (u^2/w^4 - 1/w^2)) (error ~ (b_z/w)^4 / 1920 < 1e-19) avoids the 0/0;
above it the rounding error of the erf difference is < 6e-16 w/|b_z| < 6e-12 relative. In ``yz``
mode the line integral uses composite 2-point Gauss-Legendre panels no longer than w/2 along the
branch (relative error ~1e-5).

On a uniform z grid the sums use an exact Hermite expansion about a lattice (:class:`Lattice`,
truncation < 1e-16 of the kernel peak per source), whose geometry table the caller builds once
per (grid, w) and passes in (the time averaging keeps one per accumulator: no hidden cache);
otherwise full (points x sources) tables of exp and erf. Both agree to ~1e-14.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import ndtr

from ..snapshot import Snapshot

#: below this |b_z| / w the erf difference is replaced by its midpoint expansion
FLAT_BRANCH = 1e-4
_SQ2PI = math.sqrt(2.0 * math.pi)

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
    def evaluate(self, pos, moments, dmoments, seg, pts=None):
        """Particle densities, their gradients, (if ``seg``) the contact line integrals and (if
        ``pts`` = (x (n, 3), coef (n, C))) the point-source sums, shape (C, grid)."""
        dens, grad = self.particles(pos, moments, dmoments)
        sc = None if seg is None else self.contacts(*seg)
        return dens, grad, sc, (None if pts is None else self.points(*pts))


class Kernel1D(_KernelBase):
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

    def points(self, x: np.ndarray, coef: np.ndarray) -> np.ndarray:
        """sum_c coef_c psi(r - x_c), shape (ncoef, P)."""
        if coef.shape[0] == 0:
            return np.zeros((coef.shape[1], self.z.size))
        phi, _ = _phi(self.z, x[:, 2], self.w, self.img)
        return (phi @ coef).T * self.norm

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


class Lattice:
    """Exact Gaussian sums on a *uniform* grid z_p = z0 + p h without a full (P, N) table.

    Every source x is written as x = z0 + (n + f) h/r (n integer, |f| <= 1/2, r >= 1 chosen so
    that delta = h/(r w) <= 0.5), so that t = (z_p - x)/w = t_m - s with t_m = m delta on a
    lattice (m = p r - n) and |s| <= delta/2. The kernel is expanded in its Taylor series in s,
    K(t_m - s) = sum_k (-s)^k/k! K^(k)(t_m), with K^(k) from Hermite polynomials (phi^(k) =
    (-1)^k He_k phi), truncated where the remainder < 1.1 |s|^K / sqrt(K!) < 1e-16 (Cramér's
    bound on He_k phi). Sources are binned by n, so a sum costs one (P, K nb) @ (K nb, C) product
    with a geometry-only table that is built once per (grid, w) (the caller keeps it). Beyond |t| = 9.5 the
    kernels are 0 (phi < 1e-19) or saturate (Phi = 0 or 1): the lattice is clamped there.
    """

    def __init__(self, z: np.ndarray, w: float):
        self.key = (float(z[0]), float(z[-1]), int(z.size), float(w))
        self._build(z, w)

    def matches(self, z: np.ndarray, w: float) -> bool:
        """Whether this table is the one for grid ``z`` and width ``w``."""
        return self.key == (float(z[0]), float(z[-1]), int(z.size), float(w))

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
        """Whether the table stays below ``limit`` doubles (else use the direct sums)."""
        P = z.size
        h = (z[-1] - z[0]) / (P - 1)
        r = max(1, int(math.ceil(h / (0.5 * w))))
        delta = h / (r * w)
        K = 2
        while 1.1 * (0.5 * delta) ** K / math.sqrt(math.factorial(K)) > 1e-16:
            K += 1
        nb = (P - 1) * r + 2 * (int(math.ceil(9.5 / delta)) + 1) + 3
        return P * (K + 3) * nb <= limit


class LatticeKernel1D(Kernel1D):
    """:class:`Kernel1D` on a uniform grid through :class:`Lattice` (same results to ~1e-15);
    ``lattice``: a table built for (z, w) to reuse, else one is built."""

    def __init__(self, snap: Snapshot, z: np.ndarray, w: float, lattice: "Lattice | None" = None):
        super().__init__(snap, z, w)
        self.lat = lattice if lattice is not None and lattice.matches(z, w) else Lattice(z, w)

    def _src(self, *requests):
        reps = self.img.size
        if reps > 1:
            requests = [(np.concatenate([x + off for off in self.img]),
                         {k: np.tile(v, (reps, 1)) for k, v in coefs.items()}) for x, coefs in requests]
        return self.lat.sums(list(requests))

    def evaluate(self, pos, moments, dmoments, seg, pts=None):
        # particles, contacts and point sources share one product with the table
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
        if pts is not None:
            req.append((pts[0][:, 2], {"phi": pts[1]}))
        r = self._src(*req)
        dens, grad = r[0]["phi"].T * self.norm, {"z": r[0]["dphi"].T * self.norm}
        sc = pt = None
        if seg is not None:
            sc = (r[1]["cdf"] + r[2]["phi"] + r[2]["d2phi"]).T * self.norm
        if pts is not None:
            pt = r[-1]["phi"].T * self.norm
        return dens, grad, sc, pt


class Kernel2D(_KernelBase):
    """Particle and contact sums for (y, z)-resolved CG on a (Ny, Nz) grid (x integrated).

    Separable: sum_i f_i a(y - y_i) b(z - z_i) is a matrix product per tile. With ``banded`` the
    grid is cut into tiles of :attr:`TILE_Y` x :attr:`TILE_Z` nodes along each non-periodic,
    increasing axis (y between sidewalls; z), and a tile takes only the sources within 8.5 w of it
    (phi(8.5 w) / phi(0) = 2e-16, its derivative's tail ~3e-15 of the derivative's peak: the same
    double-precision exactness as the rest); an axis of fewer than 3 x its tile size nodes stays
    whole. A source's work per axis is ~ tile + 2 x 8.5 w / node spacing nodes, so tiles are small;
    every column of a term is one matrix product per tile (C·ny rows), so they are not too small
    for the product to be efficient (measured on a 10 x 66 d sidewall snapshot of 9662 spheres:
    24 x 48 nodes take w = 1 d in 6.8 s and w = 0.1 d in 12 s, against 28 s and 32 s with 12 x 24
    nodes and a product per column).
    """

    TILE_Y = 24
    TILE_Z = 48

    def __init__(self, snap: Snapshot, y: np.ndarray, z: np.ndarray, w: float, banded: bool = True):
        self.y, self.z, self.w = y, z, w
        self.imy, self.imz = _images(snap, 1, w), _images(snap, 2, w)
        self.norm = 1.0 / snap.box[0]
        self.banded = banded

    def _tiles(self, grid: np.ndarray, images: np.ndarray, x: np.ndarray, size: int):
        """[(k0, k1, sel)]: tiles grid[k0:k1] of ``size`` nodes and the indices into ``x`` of their sources."""
        n = grid.size
        cut = 8.5 * self.w
        if not self.banded or images.size > 1 or n < 2 or not np.all(np.diff(grid) > 0):
            return [(0, n, slice(None))]
        if n < 3 * size:
            return [(0, n, slice(None))]
        order = np.argsort(x, kind="stable")
        xs = x[order]
        out = []
        for k0 in range(0, n, size):
            k1 = min(n, k0 + size)
            lo = np.searchsorted(xs, grid[k0] - cut)
            hi = np.searchsorted(xs, grid[k1 - 1] + cut, side="right")
            out.append((k0, k1, np.sort(order[lo:hi])))
        return out

    def _sum2d(self, ys, zs, terms):
        """terms: list of (d/dy?, d/dz?, coef (n, C)) -> list of (C, Ny, Nz) arrays."""
        out = [np.zeros((c.shape[1], self.y.size, self.z.size)) for _, _, c in terms]
        if ys.size == 0:
            return out
        need_dy = any(t[0] for t in terms)
        need_dz = any(t[1] for t in terms)
        for j0, j1, sel in self._tiles(self.y, self.imy, ys, self.TILE_Y):
            ysel, zsel = ys[sel], zs[sel]
            csel = [c[sel] for _, _, c in terms]
            py, dpy = _phi(self.y[j0:j1], ysel, self.w, self.imy, deriv=need_dy)
            for k0, k1, sub in self._tiles(self.z, self.imz, zsel, self.TILE_Z):
                pz, dpz = _phi(self.z[k0:k1], zsel[sub], self.w, self.imz, deriv=need_dz)
                ays = {False: py[:, sub], True: dpy[:, sub] if need_dy else None}
                for t, (dy, dz, _c) in enumerate(terms):
                    ay, az = ays[dy], (dpz if dz else pz)
                    cs = csel[t][sub]
                    # every column in one matrix product: (C·ny, n) @ (n, nz), not C small ones
                    ncol, ny = cs.shape[1], ay.shape[0]
                    out[t][:, j0:j1, k0:k1] += ((cs.T[:, None, :] * ay[None, :, :]).reshape(ncol * ny, -1)
                                                @ az.T).reshape(ncol, ny, -1)
        return out

    def particles(self, pos, moments, dmoments):
        dens, gy, gz = self._sum2d(pos[:, 1], pos[:, 2], [(False, False, moments), (True, False, dmoments),
                                                          (False, True, dmoments)])
        n = self.norm
        return dens * n, {"y": gy * n, "z": gz * n}

    def points(self, x, coef):
        (out,) = self._sum2d(x[:, 1], x[:, 2], [(False, False, coef)])
        return out * self.norm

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
