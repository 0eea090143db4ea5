"""Time averaging of coarse-grained profiles (streaming, bounded memory) with standard errors.

Units d = rho_p = g = 1. Each snapshot has equal weight. The standard error of a time mean is the
code base's one estimator, :func:`harness.time_mean.mean_standard_error` (automated
Flyvbjerg–Petersen blocking), applied to a bounded series of block means: the accumulator keeps
at most 2 x ``max_blocks`` block means, merging neighbours (doubling the block length) when full,
so memory does not grow with the number of snapshots and the series handed to the estimator is
a coarser blocking of the same time series (blocking is what the estimator does anyway). With
fewer than 8 snapshots that estimator has too few blocks; the naive standard error of
independent samples is given instead and the summary says so. Snapshots must be equally spaced
in time for blocks to be meaningful.

The time derivative of the fluctuation energy, ``dEf_dt`` = (Ef(t_last) - Ef(t_first)) /
(t_last - t_first), is the storage term of the energy balance (:mod:`harness.energy_budget`):
zero in a steady state, not in a flow still accelerating; ``dEf_dt_se`` = sqrt(2) x the
snapshot-to-snapshot standard deviation of Ef / (t_last - t_first).
"""

from __future__ import annotations

import math
import os
from typing import Iterable

import numpy as np

from ..time_mean import mean_standard_error
from ..snapshot import Snapshot, load_snapshot
from .fields import (BOUNDARY_SCALARS, CONTACT_FIELDS, FIELDS, RATIO_FIELDS, CGSpec, boundary_work,
                     coarse_grain_snapshot, default_z, ratio_fields, uses_lattice)
from .kernels import Lattice

#: scalars per snapshot (:func:`harness.cg.fields.boundary_work`), averaged like the fields
SCALARS = BOUNDARY_SCALARS
#: fewest samples for the blocking estimator (its 2 x 4 blocks); below it the naive error is used
MIN_SAMPLES = 8


class BlockSeries:
    """Exact running mean of equal-shape arrays plus a bounded series of block means (at most
    2 ``max_blocks``; full -> neighbours merged, block length doubled) for the standard error."""

    def __init__(self, max_blocks: int = 128):
        if int(max_blocks) < MIN_SAMPLES:
            raise ValueError(f"max_blocks must be an integer >= {MIN_SAMPLES}, got {max_blocks!r}")
        self.max_blocks = int(max_blocks)
        self.block = 1
        self.n = 0
        self._sum = self._sq = self._acc = None
        self._k = 0
        self.blocks: list[np.ndarray] = []

    def add(self, x) -> None:
        x = np.asarray(x, float)
        if self._sum is None:
            self._sum, self._sq = np.zeros_like(x), np.zeros_like(x)
        self._sum += x
        self._sq += x * x
        self.n += 1
        self._acc = x.copy() if self._acc is None else self._acc + x
        self._k += 1
        if self._k == self.block:
            self.blocks.append(self._acc / self.block)
            self._acc, self._k = None, 0
            if len(self.blocks) >= 2 * self.max_blocks:
                self.blocks = [0.5 * (a + b) for a, b in zip(self.blocks[0::2], self.blocks[1::2])]
                self.block *= 2

    def mean(self) -> np.ndarray:
        if self.n == 0:
            raise ValueError("no samples added")
        return self._sum / self.n

    def std(self) -> np.ndarray:
        """Sample standard deviation of single samples (NaN below 2 samples)."""
        if self.n < 2:
            return np.full_like(self.mean(), np.nan)
        return np.sqrt(np.maximum(self._sq - self._sum**2 / self.n, 0.0) / (self.n - 1))

    @property
    def naive(self) -> bool:
        """Whether :meth:`stderr` is the naive (independent samples) estimate."""
        return len(self.blocks) < MIN_SAMPLES

    def stderr(self) -> np.ndarray:
        if self.n < 2:
            return np.full_like(self.mean(), np.nan)
        if self.naive:
            return self.std() / math.sqrt(self.n)
        return np.asarray(mean_standard_error(np.stack(self.blocks)))

    def stderr_of(self, f, eps: float = 1e-6) -> np.ndarray:
        """Standard error of f(mean) for a smooth f (delta method): the estimator applied to the
        series f'(mean)·(x_t - mean), whose blocks are the linearization at the mean of the
        block means, f'(m)·(b - m) ≈ (f(m + eps (b - m)) - f(m)) / eps. The finite difference's
        relative error is ~ eps x (fluctuation / mean) plus roundoff 1e-16 / eps, both far below a
        standard error's own ~ 1/sqrt(blocks) uncertainty."""
        m = self.mean()
        f0 = np.asarray(f(m), float)
        if self.n < 2:
            return np.full_like(f0, np.nan)
        g = np.stack([(np.asarray(f(m + eps * (b - m)), float) - f0) / eps for b in self.blocks])
        if self.naive:  # fewer than MIN_SAMPLES snapshots: every block is one snapshot
            return np.std(g, axis=0, ddof=1) / math.sqrt(g.shape[0])
        return np.asarray(mean_standard_error(g))


class CGAccumulator:
    """Streaming time average of CG profiles: ``add(snapshot)`` one at a time, then ``frame()``.

    The z grid is fixed by the first snapshot (or ``z``/``spec.z_range``); every later snapshot
    must have the same box and periodicity. The mean of each density field is the mean of the
    per-snapshot fields and ``<field>_se`` its standard error (module docstring). A ratio field
    (:data:`~harness.cg.fields.RATIO_FIELDS`: V, T, gamma_dot) is the ratio of time means of its
    densities (:func:`~harness.cg.fields.ratio_fields` of the mean :data:`~harness.cg.fields.MOMENTS`:
    V = <rho V>/<rho>, the density-weighted mean), with the delta-method standard error
    (:meth:`BlockSeries.stderr_of`): defined wherever the mean density is non-zero, also where some
    snapshots have no mass within ~6.8 w. The accumulator holds the lattice table of its grid
    (built once, at the first snapshot)."""

    def __init__(self, spec: CGSpec, z: np.ndarray | None = None, max_blocks: int = 128):
        self.spec = spec
        self.z = None if z is None else np.asarray(z, float)
        self._stats = BlockSeries(max_blocks)
        self._moments = BlockSeries(max_blocks)
        self._scalars = BlockSeries(max_blocks)
        self._lattice: Lattice | None = None
        self._box = None
        self.contacts = True
        self.t_first: float | None = None
        self.t_last: float | None = None
        self._ef_first = self._ef_last = None

    @property
    def n(self) -> int:
        return self._stats.n

    def add(self, snap: Snapshot) -> None:
        if self.z is None:
            self.z = default_z(snap, self.spec)
        if self._box is None:
            self._box = (snap.box.copy(), snap.periodic.copy())
            if uses_lattice(self.z, self.spec):
                self._lattice = Lattice(self.z, self.spec.w)
        elif not (np.allclose(self._box[0], snap.box) and np.array_equal(self._box[1], snap.periodic)):
            raise ValueError(f"{snap.source}: box/periodic differ from the first snapshot "
                             f"({self._box[0].tolist()}, {self._box[1].tolist()})")
        fields, mom = coarse_grain_snapshot(snap, self.spec, self.z, self._lattice, with_moments=True)
        self.contacts &= snap.has_contacts
        self._stats.add(np.stack([fields[f] for f in FIELDS]))
        self._moments.add(mom)
        bw = boundary_work(snap)
        self._scalars.add(np.array([bw[k] for k in SCALARS]))
        if self.t_first is None:
            self.t_first, self._ef_first = snap.time, fields["Ef"]
        self.t_last, self._ef_last = snap.time, fields["Ef"]

    def scalars(self) -> dict[str, float]:
        """Time means of :data:`SCALARS` and ``<name>_se``."""
        if self.n == 0:
            raise ValueError("no snapshots were coarse-grained")
        mean, se = self._scalars.mean(), self._scalars.stderr()
        out = {}
        for k, name in enumerate(SCALARS):
            out[name] = float(mean[k])
            out[f"{name}_se"] = float(se[k])
        return out

    def frame(self):
        """pandas DataFrame: z, the :data:`FIELDS`, ``dEf_dt`` and, with > 1 snapshot,
        ``<field>_se``; :meth:`summary` and :meth:`scalars` in ``.attrs``."""
        import pandas as pd

        if self.n == 0:
            raise ValueError("no snapshots were coarse-grained")
        mean = self._stats.mean()
        cols = {"z": self.z}
        cols.update({f: mean[k] for k, f in enumerate(FIELDS)})
        span = (self.t_last - self.t_first) if self.n > 1 else 0.0
        nan = np.full_like(self.z, np.nan)
        cols["dEf_dt"] = (self._ef_last - self._ef_first) / span if span > 0 else nan
        ratio = ratio_fields(self._moments.mean())
        cols.update(ratio)
        if self.n > 1:
            se = self._stats.stderr()
            cols.update({f"{f}_se": se[k] for k, f in enumerate(FIELDS)})
            rse = self._moments.stderr_of(lambda m: np.stack([ratio_fields(m)[f] for f in RATIO_FIELDS]))
            cols.update({f"{f}_se": rse[k] for k, f in enumerate(RATIO_FIELDS)})
            std_ef = self._stats.std()[FIELDS.index("Ef")]
            cols["dEf_dt_se"] = math.sqrt(2.0) * std_ef / span if span > 0 else nan
        if not self.contacts:
            for f in CONTACT_FIELDS:
                cols[f] = nan.copy()
                if f"{f}_se" in cols:
                    cols[f"{f}_se"] = nan.copy()
        df = pd.DataFrame(cols)
        df.attrs.update(self.summary())
        df.attrs.update(self.scalars())
        return df

    def summary(self) -> dict:
        s = self.spec
        if self.n < 2:
            stderr = None
        elif self._stats.naive:
            stderr = f"naive (independent samples: fewer than {MIN_SAMPLES} snapshots)"
        else:
            stderr = (f"harness.time_mean.mean_standard_error on {len(self._stats.blocks)} block means "
                      f"of {self._stats.block} snapshot(s)")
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
            "stderr": stderr,
            "ratio_fields": "ratio of time means of the densities (V = <rho V>/<rho>, T = <tr sigma^k>/(3<rho>), "
                            "gamma_dot = d<V_x>/dz), delta-method standard errors",
            "kernel": "Gaussian (eq. 7) of std w, no truncation above double precision; "
                      "periodic axes integrated exactly",
        }


def coarse_grain_series(paths: Iterable[str | os.PathLike], axis: str = "z", w: float = 1.0,
                        points: int = 400, correct_scale: bool = False,
                        z_range: tuple[float, float] | None = None, wall_band: float = 2.0):
    """Coarse-grain and time-average snapshot files (streaming); returns the DataFrame of
    :meth:`CGAccumulator.frame` (CSV columns, ``*_se`` with > 1 snapshot; summary and the base
    scalars in ``.attrs``)."""
    acc = CGAccumulator(CGSpec(axis, w, points, z_range, correct_scale, wall_band))
    for p in paths:
        acc.add(load_snapshot(p))
    return acc.frame()

