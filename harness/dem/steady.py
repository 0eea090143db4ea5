"""Steady-state test and block-averaged standard errors for DEM time series.

Units d = ρ_p = g = 1 (time in (d/g)^½). Pure functions on arrays; no I/O.

**Steady-state test** (`steady_verdict`): over the trailing window of length W, the series
(kinetic energy and flow height) is split into ``n_blocks`` consecutive blocks; the block means
are regressed linearly on the block centre times (blocks much longer than the correlation time
make block means nearly independent, which is what the t-distribution assumes). The drift over
the window is D = b W. The series is *stationary* when an equivalence test (two one-sided
t-tests, TOST, at level α = 0.05 each) shows |D| < tol · |mean|: i.e. the whole two-sided
90 % confidence interval of D lies inside ±tol·|mean|. A flow that still accelerates fails
(D itself is too large); a window too noisy to tell also fails (its interval is too wide),
so "steady" is always a positive finding, never a default.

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

TEST_NAME = "TOST equivalence on the linear drift of block means (alpha=0.05)"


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
    tq = stats.t.ppf(1.0 - alpha, dof)
    return float(yb.mean()), float(coef[1] * span), float(tq * se_b * span)


def steady_verdict(t, series: dict[str, np.ndarray], window: float, tol: float, n_blocks: int = 8,
                   alpha: float = 0.05) -> Verdict:
    """Is every series stationary over the trailing ``window``? (see the module docstring)."""
    t = np.asarray(t, float)
    if len(t) == 0 or t[-1] - t[0] < window * (1 - 1e-9):
        have = 0.0 if len(t) == 0 else float(t[-1] - t[0])
        return Verdict(False, f"only {have:.3g} of the {window:g} (d/g)^1/2 window recorded", window, tol)
    sel = t >= t[-1] - window
    if sel.sum() < 2 * n_blocks:
        return Verdict(False, f"too few samples ({int(sel.sum())}) in the window", window, tol)
    out, reasons = {}, []
    for name, y in series.items():
        y = np.asarray(y, float)[sel]
        if not np.all(np.isfinite(y)):
            return Verdict(False, f"{name} has non-finite values", window, tol, series=out)
        mean, drift, half = drift_interval(t[sel], y, n_blocks, alpha)
        lim = tol * abs(mean)
        ok = abs(drift) + half < lim
        out[name] = {"mean": mean, "drift": drift, "ci_half": half, "limit": lim, "stationary": bool(ok)}
        if not ok:
            reasons.append(f"{name}: drift {drift:.3g} +- {half:.3g} over the window exceeds +-{lim:.3g}")
    steady = not reasons
    reason = "all series stationary" if steady else "; ".join(reasons)
    return Verdict(steady, reason, window, tol, series=out)


def block_standard_error(x: np.ndarray, n_blocks: int = 8) -> np.ndarray:
    """Standard error of the time mean of ``x`` (samples along axis 0) by block averaging."""
    x = np.asarray(x, float)
    n = x.shape[0]
    nb = min(n_blocks, n // 2)
    if nb < 2:
        return np.full(x.shape[1:], np.inf)
    blocks = np.array([b.mean(axis=0) for b in np.array_split(x, nb, axis=0)])
    return blocks.std(axis=0, ddof=1) / np.sqrt(nb)
