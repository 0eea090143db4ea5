"""The code base's one estimator of the error of a time mean of a correlated series.

Units: whatever the samples carry (DEM series are in d = ρ_p = g = 1, time in (d/g)^½). Pure
functions on arrays; no I/O. Used by the steady-state test (`harness.dem.steady`), the DEM
stopping rule (`harness.dem.profiles`) and the coarse-graining (`harness.cg.averaging`); it
lives outside both so that the coarse-graining's code (and its cache key) does not include the
DEM runner.

**Error of a time mean** (`blocking`): the Flyvbjerg–Petersen blocking transformation (J. Chem.
Phys. 91, 461, 1989) averages neighbouring pairs again and again; the naive standard error of
the blocked series grows with the block size until blocks are longer than the correlation time,
then stays flat. The level where it is flat is picked automatically by Jonsson's M-test (Phys.
Rev. E 98, 043304, 2018): the first level from which on every level's lag-1 autocorrelation is
consistent with zero (χ² at 0.99) *and* whose blocks are at least 5 times the correlation time
that level implies (the M-test alone may stop while the naive error is still rising, i.e. too
low). Block sizes go up to a quarter of the series (≥ 4 blocks).
The integrated correlation time τ (in samples) follows from Var(mean) = Var(x) τ / n
(τ = 1 for white noise, (1 + φ)/(1 − φ) for an AR(1) process with coefficient φ).

>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> round(float(blocking(rng.normal(size=4096)).tau), 1)  # white noise: tau = 1
1.0
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

#: Fewest blocks the blocking estimator uses (block sizes up to a quarter of the series).
MIN_BLOCKS = 4
#: The blocking level is accepted once its blocks are >= PLATEAU_TAU times the tau it implies.
PLATEAU_TAU = 5.0


@dataclass(frozen=True)
class Blocking:
    """Result of `blocking`: standard error of the mean, τ in samples, the chosen level."""

    se: np.ndarray  # standard error of the mean (shape of one sample)
    tau: np.ndarray  # integrated correlation time in samples, Var(mean) = Var(x) tau / n
    block_size: np.ndarray  # samples per block at the chosen level
    converged: np.ndarray  # the M-test found a plateau (False: the largest blocks were used)


def blocking(x, min_blocks: int = MIN_BLOCKS, trend_dof: int = 0) -> Blocking:
    """Standard error of the mean of ``x`` (samples along axis 0, equally spaced) by automated
    Flyvbjerg–Petersen blocking (see the module docstring). Works column-wise on x[:, ...].

    ``trend_dof``: parameters beyond the mean already fitted out of ``x`` (1 for the residuals
    of a straight line); each level's variance then has m − 1 − trend_dof degrees of freedom."""
    x = np.asarray(x, float)
    n = x.shape[0]
    if n < min_blocks:
        raise ValueError(f"blocking needs at least {min_blocks} samples; got {n}")
    tail = x.shape[1:]
    y = x.reshape(n, -1)
    var0 = y.var(axis=0, ddof=1 + trend_dof)
    ses, sizes, nlev, ratios = [], [], [], []
    size = 1
    while y.shape[0] >= min_blocks:
        m = y.shape[0]
        d = y - y.mean(axis=0)
        s = (d * d).mean(axis=0)
        g = (d[1:] * d[:-1]).sum(axis=0) / m
        with np.errstate(invalid="ignore", divide="ignore"):
            ratios.append(np.where(s > 0, g / s, 0.0))
        ses.append(np.sqrt(s / (m - 1 - trend_dof)))
        sizes.append(size)
        nlev.append(m)
        if m % 2:
            y = y[1:]  # drop the oldest sample: levels keep the latest data
        y = 0.5 * (y[0::2] + y[1::2])
        size *= 2
    ses, ratios, nlev = np.array(ses), np.array(ratios), np.array(nlev, float)
    L = len(ses)
    # M_j = sum_{i >= j} n_i (gamma_i / s_i)^2  ~  chi^2 with L - j degrees of freedom if levels >= j are white
    M = np.cumsum((nlev[:, None] * ratios**2)[::-1], axis=0)[::-1]
    q = stats.chi2.ppf(0.99, np.arange(L, 0, -1))[:, None]
    size_l = np.array(sizes, float)[:, None]
    tau_l = ses**2 * n / np.where(var0 > 0, var0, 1.0)  # tau each level implies
    ok = (M < q) & (size_l >= PLATEAU_TAU * tau_l)
    conv = ok.any(axis=0)
    level = np.where(conv, ok.argmax(axis=0), L - 1)
    cols = np.arange(y.shape[1])
    se = ses[level, cols]
    with np.errstate(invalid="ignore", divide="ignore"):
        tau = np.where(var0 > 0, n * se**2 / var0, 1.0)
    size_arr = np.array(sizes)[level]
    return Blocking(se.reshape(tail), tau.reshape(tail), size_arr.reshape(tail), conv.reshape(tail))


def mean_standard_error(x, min_blocks: int = MIN_BLOCKS) -> np.ndarray:
    """Standard error of the time mean of ``x`` (samples along axis 0), correlations included
    (`blocking`; with fewer than 2 ``min_blocks`` samples only the unblocked level exists, so a
    correlation cannot be measured). Fewer than ``min_blocks`` samples give inf."""
    x = np.asarray(x, float)
    if x.shape[0] < min_blocks:
        return np.full(x.shape[1:], np.inf)
    return blocking(x, min_blocks).se
