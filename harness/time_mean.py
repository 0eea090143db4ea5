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


@dataclass(frozen=True)
class WanderingMean:
    """Result of `wandering_mean_error`: standard error of the mean, τ in samples, the effective
    number of independent samples n/τ and the half-width of the nominal 90 % interval."""

    se: float
    tau: float
    n_eff: float
    half90: float


#: `wandering_mean_error` reads lags until the autocorrelation falls to this (or to its noise
#: 2/√n): below it ρ(k)^{1/k} is too noisy to say more about the memory than the lags before.
ACF_FLOOR = 0.2


def _acf(x: np.ndarray, kmax: int) -> np.ndarray:
    d = x - x.mean()
    n = len(d)
    c0 = float(d @ d) / n
    return np.array([float(d[: n - k] @ d[k:]) / n / c0 if c0 > 0 else 0.0 for k in range(kmax + 1)])


def wandering_mean_error(x, c: float = 5.0) -> WanderingMean:
    """Error of the mean of a series whose correlation time is a sizeable fraction of its window
    (a paper-level core velocity: τ of 10–60 (d/g)^½ in a 500 window of 250 samples).

    Blocking (`blocking`) needs blocks much longer than τ and finds no plateau there; its s.e. is
    then 10–30 % low. Here, three corrections a short window needs:

    1. τ as the largest of the AR(1) times the autocorrelation implies lag by lag,
       φ_k = ρ(k)^{1/k} for every lag k ≤ n/10 up to the first ρ(k) not above `ACF_FLOOR` (or its
       noise 2/√n),
       each with the finite-sample bias of a lag-1 estimate removed (E r ≈ φ − (1 + 3φ)/n,
       Marriott & Pope 1954), and never below Sokal's windowed integrated τ (window M ≥ c τ; as
       `emcee.autocorr.integrated_time` computes it): a slow component that the lag-1 value
       hides under a fast one is seen at the longer lags;
    2. the sample variance's bias for correlated data, E s² = σ² (1 − τ/n), divided out;
    3. the interval from Student's t with n/τ − 1 degrees of freedom (at least 1), not the
       normal quantile: with four effective samples the 90 % half-width is 2.35 s.e., not 1.64.

    Validated on AR(1) series sampled like a paper window (τ_c = 10, 30, 60 (d/g)^½, 250
    samples 2 apart): coverage of the nominal 90 % intervals 0.91–0.93 (blocking 0.62–0.83, emcee's
    τ 0.54–0.79 there); on a two-timescale series (τ_c 4 and 60 at equal variance) 0.82, short of
    0.90 but above blocking's 0.67 (benchmarks/bench_time_mean.py, benchmarks/results/time_mean.json).
    On long series the lag-by-lag maximum is conservative (τ high by up to ~1.5×).

    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> e = [0.0]
    >>> for _ in range(4999): e.append(0.9 * e[-1] + rng.normal())
    >>> w = wandering_mean_error(np.array(e))
    >>> bool(15 < w.tau < 28), bool(w.half90 > 1.64 * w.se)  # AR(1) phi = 0.9: tau = 19
    (True, True)
    """
    x = np.asarray(x, float).ravel()
    n = len(x)
    if n < 8:
        raise ValueError(f"wandering_mean_error needs at least 8 samples; got {n}")
    rho = _acf(x, n // 2)
    tau_ar = 1.0
    for k in range(1, max(1, n // 10) + 1):
        if k > 1 and rho[k] <= max(2.0 / np.sqrt(n), ACF_FLOOR):
            break
        phi = max(float(rho[k]), 0.0) ** (1.0 / k)
        phi = min(max((n * phi + 1.0) / (n - 3.0), 0.0), 0.999)
        tau_ar = max(tau_ar, (1.0 + phi) / (1.0 - phi))
    # Sokal's automatic window on the empirical autocorrelation
    tau_s = 1.0
    for m in range(1, n // 2):
        tau_s = 1.0 + 2.0 * float(rho[1: m + 1].sum())
        if m >= c * tau_s:
            break
    tau = max(tau_ar, tau_s, 1.0)
    tau = min(tau, n / 2.0)  # at least two effective samples (beyond that the window says nothing)
    var = float(x.var(ddof=1)) / max(1.0 - tau / n, 0.5)
    se = float(np.sqrt(var * tau / n))
    dof = max(n / tau - 1.0, 1.0)
    return WanderingMean(se=se, tau=float(tau), n_eff=float(n / tau), half90=float(stats.t.ppf(0.95, dof) * se))
