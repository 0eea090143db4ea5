"""Steady-state test for DEM time series (kinetic energy, flow height).

Units d = ρ_p = g = 1 (time in (d/g)^½). Pure functions on arrays; no I/O. The error of a time
mean (τ, the noise floor) comes from the code base's one estimator, `harness.time_mean`.

**Steady-state test** (`steady_verdict`): each series (kinetic energy, flow height) is tested on
a trailing window of its own length W = max(``window``, ``n_blocks`` × ``block_tau`` × τ), at
most ``max_window``, with τ measured on the window after removing a quadratic trend (so that
neither a drift nor the curvature of a flow still approaching its steady state passes for a
long correlation). By default ``max_window`` = ``window``: a longer window reaches back into
the approach to the steady state, so τ sets the noise floor instead of the window length. The ``n_blocks`` block means of W are regressed linearly on the block centre
times; the drift over the window is D = b W. The series is *stationary* when an equivalence test
(two one-sided t-tests, TOST, at level α each) shows |D| < L: the whole interval D ± H lies
inside ±L, where H is the larger of the block-regression half-width and the half-width H_s a
stationary series of the window's variance and τ gives (from its blocking error; blocks
shorter than a few τ make the former too narrow). The equivalence limit is

    L = min(max(tol · |mean|,  k · H_s),  max_relax · tol · |mean|).

k · H_s is the test's noise floor: with L = tol |mean| alone, a series whose noise puts the
half-width near tol |mean| never passes, however flat it is. L / |mean| is reported per series
as the test's *resolution*: the verdict rules out drifts larger than that, and no smaller ones;
a window noisier than ``max_relax`` × tol is not steady. A flow that still accelerates fails
(D itself is too large), so "steady" is always a positive finding, never a default.

>>> import numpy as np
>>> t = np.linspace(0, 50, 501)
>>> steady_verdict(t, {"KE": 10 + 0.01 * np.sin(7 * t)}, window=40.0, tol=0.02).steady
True
>>> steady_verdict(t, {"KE": 10 + 0.1 * t}, window=40.0, tol=0.02).steady
False
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import stats

from ..time_mean import MIN_BLOCKS, blocking

TEST_NAME = ("TOST equivalence on the linear drift of block means (alpha=0.05); window and blocks from "
             "the measured correlation time, limit max(tol |mean|, k x stationary half-width)")
#: Blocks at least this many correlation times long (block means then nearly independent).
BLOCK_TAU = 5.0
#: Equivalence limit >= K_FLOOR x the expected 90 % half-width of a stationary series' drift.
#: With K_FLOOR = 3.0 a stationary AR(1) series passes in >= 95 % of seeds (tests/test_steady.py).
K_FLOOR = 3.0
#: The noise floor may raise the limit to at most MAX_RELAX x tol |mean|: a window whose noise
#: (or an unresolved transient, which looks like a long correlation) is above that is not steady.
MAX_RELAX = 4.0
#: Degree of the polynomial removed before tau and the noise floor are measured: a quadratic
#: also removes the curvature of a flow still approaching its steady state, which would otherwise
#: pass for a long correlation time (and so raise the noise floor).
TREND_DEGREE = 2
@dataclass
class Verdict:
    steady: bool
    reason: str
    window: float
    tol: float
    test: str = TEST_NAME
    series: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


def _t_quantile(n_blocks: int, alpha: float) -> float:
    return float(stats.t.ppf(1.0 - alpha, n_blocks - 2))


def _slope_factor(n_blocks: int) -> float:
    """SE(D) / SE(mean) for D = (OLS slope of n_blocks independent block means) x window."""
    return float(np.sqrt(12.0 * n_blocks**2 / (n_blocks**2 - 1.0)))


def drift_interval(t: np.ndarray, y: np.ndarray, n_blocks: int = 8, alpha: float = 0.05):
    """Mean, drift over the span of ``t`` and the half-width of its (1 − 2α) interval, from block means."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if len(t) < 2 * n_blocks:
        raise ValueError(f"need at least {2 * n_blocks} samples for {n_blocks} blocks; got {len(t)}")
    idx = np.array_split(np.arange(len(t)), n_blocks)
    tb = np.array([t[i].mean() for i in idx])
    yb = np.array([y[i].mean() for i in idx])
    A = np.column_stack([np.ones_like(tb), tb - tb.mean()])
    coef, *_ = np.linalg.lstsq(A, yb, rcond=None)
    resid = yb - A @ coef
    dof = n_blocks - 2
    s2 = float(resid @ resid) / dof
    se_b = np.sqrt(s2 / float(((tb - tb.mean()) ** 2).sum()))
    span = float(t[-1] - t[0])
    return float(yb.mean()), float(coef[1] * span), float(_t_quantile(n_blocks, alpha) * se_b * span)


def _detrended(t: np.ndarray, y: np.ndarray, degree: int = TREND_DEGREE) -> np.ndarray:
    """Residuals of a least-squares polynomial of ``degree`` in t."""
    x = (t - t.mean()) / max(float(np.ptp(t)), 1e-300)
    A = np.vander(x, degree + 1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return y - A @ coef


def correlation_time(t, y, min_blocks: int = MIN_BLOCKS) -> float:
    """Integrated correlation time of ``y`` (in the units of ``t``, equally spaced samples) after
    removing its linear trend, so that a drift does not pass for a long correlation."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    dt = float(t[-1] - t[0]) / (len(t) - 1)
    return float(blocking(_detrended(t, y), min_blocks, trend_dof=TREND_DEGREE).tau) * dt


def _one_series(t, y, window, max_window, tol, n_blocks, alpha, block_tau, k_floor, max_relax) -> dict:
    """The drift test of one series over its own trailing window (see the module docstring)."""
    span = float(t[-1] - t[0])
    w_cap = min(max_window, span)
    w = window
    for _ in range(6):  # tau on the minimum window, then on the window it asks for, until consistent
        sel = t >= t[-1] - w * (1 + 1e-12)
        tau = correlation_time(t[sel], y[sel])
        w_need = min(max(window, n_blocks * block_tau * tau), w_cap)
        if w_need <= w * (1 + 1e-6):
            break
        w = w_need
    sel = t >= t[-1] - w * (1 + 1e-12)
    ts, ys = t[sel], y[sel]
    mean, drift, half_blocks = drift_interval(ts, ys, n_blocks, alpha)
    # Half-width a stationary series of this variance and tau would give (blocking error of the
    # detrended window); the measured one from block means is used when it is wider.
    se_mean = float(blocking(_detrended(ts, ys), trend_dof=TREND_DEGREE).se)
    half_stat = _t_quantile(n_blocks, alpha) * _slope_factor(n_blocks) * se_mean
    half = max(half_blocks, half_stat)
    lim_tol = tol * abs(mean)
    lim = min(max(lim_tol, k_floor * half_stat), max_relax * lim_tol)
    w_used = float(ts[-1] - ts[0])
    return {"mean": mean, "drift": drift, "ci_half": half, "limit": lim, "stationary": bool(abs(drift) + half < lim),
            "window": w_used, "n_blocks": n_blocks, "tau": tau, "se_mean": se_mean, "ci_half_blocks": half_blocks,
            "stationary_half": half_stat, "limit_tol": lim_tol,
            "resolution": lim / abs(mean) if mean else float("inf"), "noise_limited": bool(lim > lim_tol),
            "noise_floor": k_floor * half_stat / abs(mean) if mean else float("inf"),
            "blocks_over_tau": w_used / n_blocks / tau if tau > 0 else float("inf")}


def steady_verdict(t, series: dict[str, np.ndarray], window: float, tol: float, n_blocks: int = 8,
                   alpha: float = 0.05, block_tau: float = BLOCK_TAU, k_floor: float = K_FLOOR,
                   max_window: float | None = None, max_relax: float = MAX_RELAX) -> Verdict:
    """Is every series stationary over its trailing window? (see the module docstring).

    ``window``: the shortest window (d/g)^½; a series with a long correlation time τ asks for
    up to ``max_window`` (default ``window`` itself) so that blocks hold ``block_tau`` τ. ``tol``:
    the relative drift the test aims to rule out; the limit is raised to the series' noise floor
    where that is larger, up to ``max_relax`` × ``tol`` (recorded per series as ``resolution``)."""
    t = np.asarray(t, float)
    if not window > 0 or not 0 < tol < 1:
        raise ValueError(f"window must be > 0 and tol in (0, 1); got window={window!r}, tol={tol!r}")
    if n_blocks < 3:
        raise ValueError(f"n_blocks must be >= 3; got {n_blocks}")
    max_window = window if max_window is None else max(max_window, window)
    if len(t) == 0 or t[-1] - t[0] < window * (1 - 1e-9):
        have = 0.0 if len(t) == 0 else float(t[-1] - t[0])
        return Verdict(False, f"only {have:.3g} of the {window:g} (d/g)^1/2 window recorded", window, tol)
    n_min = int((t >= t[-1] - window).sum())
    if n_min < max(2 * n_blocks, 4 * MIN_BLOCKS):
        return Verdict(False, f"too few samples ({n_min}) in the {window:g} (d/g)^1/2 window", window, tol)
    out, reasons = {}, []
    for name, y in series.items():
        y = np.asarray(y, float)
        if not np.all(np.isfinite(y[t >= t[-1] - max_window])):
            return Verdict(False, f"{name} has non-finite values", window, tol, series=out)
        rec = out[name] = _one_series(t, y, window, max_window, tol, n_blocks, alpha, block_tau, k_floor, max_relax)
        if not rec["stationary"]:
            reasons.append(f"{name}: drift {rec['drift']:.3g} +- {rec['ci_half']:.3g} over {rec['window']:.3g} "
                           f"(d/g)^1/2 exceeds +-{rec['limit']:.3g} (resolution {rec['resolution']:.2%})")
    steady = not reasons
    if steady:
        res = ", ".join(f"{k} {v['resolution']:.2%}" for k, v in out.items())
        reason = f"all series stationary (resolution {res})"
    else:
        reason = "; ".join(reasons)
    return Verdict(steady, reason, window, tol, series=out)


#: Classes of an averaging window (`window_verdict`).
WINDOW_VERDICTS = ("steady", "drifting", "open")


def window_verdict(t, series: dict[str, np.ndarray], tol: float, n_blocks: int = 8, alpha: float = 0.05,
                   alpha_drift: float = 0.01) -> dict:
    """Is a whole averaging window stationary? The steady-state test passed on the trailing window
    *before* averaging; a flow still relaxing slowly passes it and then drifts through its average,
    so the window [t[0], t[-1]] is tested again, as one window (`steady_verdict` with the window
    equal to its span). Each series gets its drift D over the window with the (1 − 2α) half-width
    H, both relative to its mean; the window is

    - ``steady``: `steady_verdict` over the span passes (a drift larger than its resolution is ruled out);
    - ``drifting``: some series' drift is shown to exceed ``tol``: |D| − H_d > tol, with H_d the
      half-width at the stricter one-sided level ``alpha_drift`` (a drift merely detected, |D| > H,
      but possibly below the level's tolerance does not count; the stricter level because a
      drifting window restarts a run's averaging, and the 8 block means of a window holding only
      ~25 correlation times give a noisy H: at α a flat window that noisy is called drifting in
      ~10 % of cases, at 0.01 in ~1 %, tests/test_steady.py);
    - ``open``: neither (the window is too noisy to tell).

    Returns {"verdict", "reason", "tol", "span", "series": {name: {"drift", "ci_half", "resolution", "tau"}}}
    (drift, ci_half relative to the series' mean; tau its correlation time, (d/g)^½); ``verdict`` None when the window is too short
    to test (the reason says why).

    >>> import numpy as np
    >>> t = np.linspace(0, 500, 2501)
    >>> window_verdict(t, {"KE": 100 + 0.1 * np.sin(3 * t)}, tol=0.01)["verdict"]
    'steady'
    >>> window_verdict(t, {"KE": 100 + 0.01 * t}, tol=0.01)["verdict"]
    'drifting'
    """
    t = np.asarray(t, float)
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    out = {"verdict": None, "reason": "", "tol": tol, "span": span, "series": {}}
    if not span > 0:
        out["reason"] = "no averaging window recorded"
        return out
    v = steady_verdict(t, series, span, tol, n_blocks=n_blocks, alpha=alpha)
    if not v.series:
        out["reason"] = v.reason
        return out
    drifts = []
    strict = _t_quantile(n_blocks, alpha_drift) / _t_quantile(n_blocks, alpha)
    for name, rec in v.series.items():
        m = abs(rec["mean"]) or float("inf")
        d, h = rec["drift"] / m, rec["ci_half"] / m
        out["series"][name] = {"drift": d, "ci_half": h, "resolution": rec["resolution"], "tau": rec["tau"]}
        if abs(d) - strict * h > tol:
            drifts.append(f"{name} drifts {d:+.2%} +- {h:.2%} over {span:.4g} (d/g)^1/2")
    if drifts:
        out.update(verdict="drifting", reason="; ".join(drifts) + f" (90 % half-widths; beyond the tolerance {tol:.2%} "
                   f"at one-sided level {alpha_drift:g})")
    elif v.steady:
        out.update(verdict="steady", reason="window " + v.reason)
    else:
        out.update(verdict="open", reason="no drift beyond the tolerance detected, none ruled out: " + v.reason)
    return out
