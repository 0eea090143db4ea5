"""The steady-state test (harness/dem/steady.py) at its edges: closed forms of the drift
regression, the documented formulas of the record (limit, resolution, noise floor, window rule),
the thresholds of the verdicts and the texts a user reads. The statistical behaviour on AR(1)
series is tested in tests/test_steady.py; here the expectations are exact or follow from the
definitions in the module docstring (and time_mean's Var(mean) = Var(x) tau / n).

Units d = rho_p = g = 1, time in (d/g)^1/2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats
from scipy.signal import lfilter

from harness.dem import steady
from harness.time_mean import blocking

PAT = np.array([1.0, -1.0, -1.0, 1.0, 1.0, -1.0, -1.0, 1.0])  # orthogonal to 1 and to the block index


def ar1(n, tau_samples, sd, seed):
    """Stationary AR(1) with integrated correlation time tau_samples and marginal sd (burn-in 1000)."""
    phi = (tau_samples - 1.0) / (tau_samples + 1.0)
    e = np.random.default_rng(seed).normal(0.0, sd * math.sqrt(1.0 - phi**2), n + 1000)
    return lfilter([1.0], [1.0, -phi], e)[1000:]


T = np.linspace(0.0, 100.0, 501)  # dt = 0.2, the fidelity ladder's log_dt; 60 is a multiple of it
KE = 100.0 + ar1(501, 1.0, 0.2, 1)  # white noise, 0.2 % of the mean: quiet against a 2 % tolerance


# ---------------------------------------------------------------- the drift regression (closed form)
def test_drift_interval_of_a_line_plus_an_orthogonal_block_pattern():
    # 96 samples, 8 blocks of 12: block means a + b t_i + c PAT_i. PAT is orthogonal to 1 and to the
    # block centres, so OLS returns the slope b exactly and the residuals c PAT: s² = 8c²/(8 − 2),
    # Σ(t_i − t̄)² = 12² · 42, half-width = t_{0.95, 6} (s²/Σ)^½ × span (defaults n_blocks = 8,
    # alpha = 0.05); the mean is the mean of the block means, a + b 47.5. Rounding only.
    t = np.arange(96.0)
    y = 3.0 + 0.5 * t + 0.25 * np.repeat(PAT, 12)
    mean, drift, half = steady.drift_interval(t, y)
    se_b = math.sqrt(8 * 0.25**2 / 6 / (144 * 42))
    assert mean == pytest.approx(3.0 + 0.5 * 47.5, rel=1e-14)
    assert drift == pytest.approx(0.5 * 95.0, rel=1e-12)
    assert half == pytest.approx(stats.t.ppf(0.95, 6) * se_b * 95.0, rel=1e-10)
    # another level, alpha = 0.1: t_{0.90, 6}
    assert steady.drift_interval(t, y, alpha=0.1)[2] == pytest.approx(stats.t.ppf(0.90, 6) * se_b * 95.0, rel=1e-10)


def test_drift_interval_needs_two_samples_per_block():
    t = np.arange(16.0)
    assert steady.drift_interval(t, 1.0 + 0.0 * t)[1] == pytest.approx(0.0, abs=1e-12)  # 16 = 2 x 8: enough
    with pytest.raises(ValueError) as e:
        steady.drift_interval(t[:15], np.ones(15))
    assert str(e.value) == "need at least 16 samples for 8 blocks; got 15"


# ---------------------------------------------------------------- the record: the documented formulas
def _record(t=T, y=KE, window=60.0, tol=0.02, **kw):
    v = steady.steady_verdict(t, {"KE": y}, window, tol, **kw)
    return v, v.series["KE"]


def _detrended_var(ts, ys):
    """Variance of the residuals of a quadratic fit, 3 parameters removed (ddof = 3)."""
    r = ys - np.polyval(np.polyfit(ts, ys, 2), ts)
    return float(np.var(r, ddof=3))


@pytest.mark.parametrize("sd,regime", [(0.05, "quiet"), (3.0, "noise"), (30.0, "capped")])
def test_limit_resolution_and_noise_floor_follow_the_docstring(sd, regime):
    # L = min(max(tol |mean|, k H_s), max_relax tol |mean|), H_s = t_{0.95, n-2} sqrt(12 n²/(n² − 1)) se
    # (the half-width of the drift D = slope x W of n independent block means, from SE(mean));
    # resolution = L/|mean|, noise floor = k H_s/|mean|, blocks/tau = W/(n tau). White noise of
    # sd 0.05, 3 and 30 around 100 against tol = 2 % puts L in each of its three regimes.
    y = 100.0 + ar1(501, 1.0, sd, 2)
    v, r = _record(y=y)
    n = 8
    assert r["n_blocks"] == n  # the default
    H_s = stats.t.ppf(0.95, n - 2) * math.sqrt(12.0 * n**2 / (n**2 - 1.0)) * r["se_mean"]
    assert r["stationary_half"] == pytest.approx(H_s, rel=1e-12)
    lim_tol = 0.02 * abs(r["mean"])
    assert r["limit_tol"] == pytest.approx(lim_tol, rel=1e-14)
    lim = min(max(lim_tol, steady.K_FLOOR * H_s), steady.MAX_RELAX * lim_tol)
    assert r["limit"] == pytest.approx(lim, rel=1e-12)
    assert r["ci_half"] == max(r["ci_half_blocks"], r["stationary_half"])
    assert r["resolution"] == pytest.approx(lim / abs(r["mean"]), rel=1e-12)
    assert r["noise_floor"] == pytest.approx(steady.K_FLOOR * H_s / abs(r["mean"]), rel=1e-12)
    assert r["blocks_over_tau"] == pytest.approx(r["window"] / n / r["tau"], rel=1e-12)
    assert r["stationary"] == (abs(r["drift"]) + r["ci_half"] < r["limit"])
    assert r["noise_limited"] == (regime != "quiet")
    if regime == "quiet":
        assert r["limit"] == r["limit_tol"]
    elif regime == "noise":
        assert lim_tol < r["limit"] < steady.MAX_RELAX * lim_tol
    else:
        assert r["limit"] == pytest.approx(steady.MAX_RELAX * lim_tol, rel=1e-14) and not v.steady
    # the drift half-width of the block means is drift_interval's on the window
    ts, ys = T[T >= T[-1] - r["window"] * (1 + 1e-12)], y[T >= T[-1] - r["window"] * (1 + 1e-12)]
    assert r["ci_half_blocks"] == steady.drift_interval(ts, ys, n, 0.05)[2]


def test_tau_and_se_mean_obey_the_definition_of_tau():
    # tau (in time units) and the error of the window's mean come from one blocking level, with
    # Var(mean) = Var(x) tau/n (time_mean's definition of tau, in samples) and tau_t = tau dt,
    # dt = span/(n − 1); Var(x) of the quadratically detrended window with 3 parameters removed.
    y = 50.0 + ar1(501, 5.0, 1.0, 3)
    _, r = _record(y=y)
    sel = T >= T[-1] - r["window"] * (1 + 1e-12)
    ts, ys = T[sel], y[sel]
    n = len(ts)
    dt = (ts[-1] - ts[0]) / (n - 1)
    assert r["window"] == 60.0 and n == 301
    assert r["tau"] == pytest.approx(n * r["se_mean"] ** 2 / _detrended_var(ts, ys) * dt, rel=1e-9)
    # and tau is the correlation time of that window
    assert r["tau"] == steady.correlation_time(ts, ys)


def test_alpha_reaches_the_drift_regression():
    y = 100.0 + ar1(501, 1.0, 2.0, 4)
    _, r = _record(y=y, alpha=0.1)
    ts, ys = T[T >= 40.0 - 1e-9], y[T >= 40.0 - 1e-9]
    assert r["ci_half_blocks"] == pytest.approx(steady.drift_interval(ts, ys, 8, 0.1)[2], rel=1e-14)
    H_s = stats.t.ppf(0.90, 6) * math.sqrt(12.0 * 64 / 63.0) * r["se_mean"]
    assert r["stationary_half"] == pytest.approx(H_s, rel=1e-12)


def test_the_window_grows_to_what_its_tau_asks_for_up_to_max_window():
    # AR(1) with tau = 4 (d/g)^1/2 (20 samples): 8 blocks of 5 tau ask for ~160 > the 100 minimum, so
    # with max_window = 300 the window grows (monotonically, to at most 300); at the end the rule
    # W >= max(window, n_blocks block_tau tau) holds with tau measured on W (or W is the cap).
    t = np.arange(0.0, 400.0, 0.2)
    y = 1000.0 + ar1(len(t), 20.0, 10.0, 5)
    _, r = _record(t=t, y=y, window=100.0, tol=0.01, max_window=300.0)
    assert 100.0 < r["window"] <= 300.0
    need = max(100.0, 8 * steady.BLOCK_TAU * r["tau"])
    assert need <= r["window"] * (1 + 1e-6) + 0.2 or r["window"] == pytest.approx(300.0, abs=0.2)
    # without max_window (default: the window itself) it stays at 100; a max_window below the
    # window is the window
    for mw in (None, 50.0):
        assert _record(t=t, y=y, window=100.0, tol=0.01, max_window=mw)[1]["window"] == pytest.approx(100.0, abs=1e-9)


def test_the_window_and_its_cap_on_a_short_record():
    # max_window far beyond the record: the window is the whole record (span 400 − 0.2·... exactly t[-1] − t[0])
    t = np.arange(0.0, 200.0, 0.2)
    y = 1000.0 + ar1(len(t), 20.0, 10.0, 6)
    _, r = _record(t=t, y=y, window=100.0, tol=0.01, max_window=1e6)
    assert r["window"] == pytest.approx(t[-1] - t[0], rel=1e-14)


@pytest.mark.parametrize("shift", [-1000.0, 1.0e5])
def test_the_verdict_does_not_depend_on_the_time_origin(shift):
    # a restarted run's clock can start anywhere (or count back from now): shifting t changes
    # nothing but rounding (~1e-16 relative of 1e5 in a 1e-12 slack)
    t = np.arange(0.0, 400.0, 0.2)
    y = 1000.0 + ar1(len(t), 20.0, 10.0, 7)
    _, a = _record(t=t, y=y, window=100.0, tol=0.01, max_window=300.0)
    _, b = _record(t=t + shift, y=y, window=100.0, tol=0.01, max_window=300.0)
    for key in ("window", "tau", "drift", "ci_half", "limit", "se_mean", "mean"):
        assert b[key] == pytest.approx(a[key], rel=1e-8), key
    ws = [steady.window_verdict(tt, {"KE": y}, 0.01) for tt in (t, t + shift)]
    assert ws[1]["span"] == pytest.approx(t[-1] - t[0], rel=1e-12)
    assert ws[1]["series"]["KE"]["drift"] == pytest.approx(ws[0]["series"]["KE"]["drift"], rel=1e-8)


# ---------------------------------------------------------------- correlation_time: a time in units of t
def test_correlation_time_is_invariant_under_a_quadratic_trend_and_scales_with_t():
    # The trend (degree 2) is fitted out before tau is measured; least squares is linear, so adding
    # any quadratic changes the residuals by rounding only. tau carries the units of t: with t in
    # units 1e-9 or 1e3 times as large, tau scales by the same factor (to rounding), also when the
    # clock does not start at 0; white noise has tau ≈ dt (1 sample; blocking's scatter ~20 %).
    t = np.arange(0.0, 400.0, 0.2)
    noise = ar1(len(t), 1.0, 1.0, 8)
    tau = steady.correlation_time(t, noise)
    assert 0.6 * 0.2 < tau < 1.6 * 0.2
    trend = 5.0 + 0.3 * t - 0.002 * t**2  # 50 sd over the record
    assert steady.correlation_time(t, noise + trend) == pytest.approx(tau, rel=1e-6)
    for s, t0 in ((1e-9, 0.0), (1e3, 0.0), (1.0, 1e5), (1.0, -400.0)):
        assert steady.correlation_time(t0 + s * t, noise + trend) == pytest.approx(s * tau, rel=1e-6), (s, t0)
    # a long record in large time units (t up to 4000): same invariance
    tl = np.arange(0.0, 4000.0, 0.5)
    nl = ar1(len(tl), 1.0, 1.0, 9)
    assert steady.correlation_time(tl, nl + 1e-3 * tl**2) == pytest.approx(steady.correlation_time(tl, nl), rel=1e-6)


def test_correlation_time_of_a_short_smooth_series_and_min_blocks():
    # 64 samples of a slow oscillation (period 40 samples): strongly correlated, tau >> 1 sample;
    # min_blocks bounds the block length, hence the measurable tau: with >= 32 blocks (blocks of
    # <= 2 samples) tau is at most ~2 samples, far below the default estimate.
    t = np.arange(64.0)
    y = np.sin(2 * math.pi * t / 40.0) + 0.05 * np.cos(2 * math.pi * t / 7.0)
    assert steady.correlation_time(t, y) > 3.0
    x = ar1(1024, 99.0, 1.0, 10)  # tau = 99 samples
    tt = np.arange(1024.0)
    assert steady.correlation_time(tt, x, min_blocks=128) < 20.0 < steady.correlation_time(tt, x)


# ---------------------------------------------------------------- steady_verdict: thresholds and texts
def test_steady_reason_lists_each_series_resolution():
    y = {"KE": KE, "h": 17.0 + ar1(501, 1.0, 0.01, 11)}
    v = steady.steady_verdict(T, y, 60.0, 0.02)
    assert v.steady is True and v.window == 60.0 and v.tol == 0.02 and v.test == steady.TEST_NAME
    assert v.reason == "all series stationary (resolution KE 2.00%, h 2.00%)"
    d = v.to_dict()
    assert d == {"steady": True, "reason": v.reason, "window": 60.0, "tol": 0.02, "test": steady.TEST_NAME,
                 "series": v.series} and set(d["series"]) == {"KE", "h"}


def test_not_steady_reasons_name_each_drifting_series():
    # two ramps of 10 % over the window against 2 %: both named, in order, with their numbers
    y = {"KE": 100.0 + 0.2 * T, "h": 20.0 - 0.05 * T}
    v = steady.steady_verdict(T, y, 60.0, 0.02)
    assert v.steady is False and v.window == 60.0 and v.tol == 0.02
    parts = []
    for name in ("KE", "h"):
        r = v.series[name]
        parts.append(f"{name}: drift {r['drift']:.3g} +- {r['ci_half']:.3g} over {r['window']:.3g} (d/g)^1/2 "
                     f"exceeds +-{r['limit']:.3g} (resolution {r['resolution']:.2%})")
    assert v.reason == "; ".join(parts)
    assert v.series["KE"]["drift"] == pytest.approx(0.2 * 60.0, rel=1e-9)  # noise-free ramp: exact slope
    assert v.series["KE"]["window"] == 60.0  # 60 is a multiple of dt: the window ends on samples


def test_an_all_zero_series_is_never_stationary():
    # KE = 0 (an arrested flow): the tolerance limit tol |mean| is 0, and no drift can be shown
    # smaller than 0, so "steady" (a positive finding) is not given; resolution and floor infinite
    v, r = _record(y=np.zeros(501))
    assert (r["mean"], r["drift"], r["ci_half"], r["limit"]) == (0.0, 0.0, 0.0, 0.0)
    assert not r["stationary"] and not v.steady
    assert r["resolution"] == math.inf and r["noise_floor"] == math.inf and not r["noise_limited"]
    w = steady.window_verdict(T, {"KE": np.zeros(501)}, 0.01)
    assert w["verdict"] == "open" and w["series"]["KE"]["drift"] == 0.0 and w["series"]["KE"]["ci_half"] == 0.0


@pytest.mark.parametrize("window,tol", [(0.0, 0.02), (-1.0, 0.02), (float("nan"), 0.02), (60.0, 0.0),
                                        (60.0, 1.0), (60.0, float("nan"))])
def test_bad_window_or_tolerance_is_rejected_with_the_message(window, tol):
    with pytest.raises(ValueError) as e:
        steady.steady_verdict(T, {"KE": KE}, window, tol)
    assert str(e.value) == f"window must be > 0 and tol in (0, 1); got window={window!r}, tol={tol!r}"


def test_small_window_and_three_blocks_are_allowed():
    t = np.linspace(0.0, 1.0, 201)
    v = steady.steady_verdict(t, {"KE": 5.0 + 0.001 * np.sin(40 * t)}, 0.5, 0.02)  # a window below 1
    assert v.series["KE"]["window"] == pytest.approx(0.5, rel=1e-12)
    v = steady.steady_verdict(T, {"KE": KE}, 60.0, 0.02, n_blocks=3)
    assert v.series["KE"]["n_blocks"] == 3
    with pytest.raises(ValueError) as e:
        steady.steady_verdict(T, {"KE": KE}, 60.0, 0.02, n_blocks=2)
    assert str(e.value) == "n_blocks must be >= 3; got 2"


def test_a_record_shorter_than_the_window():
    # the span must reach the window to within 1e-9 (relative): exactly that slack passes, 1e-8 does not
    w = 60.0
    ok = np.linspace(0.0, w * (1 - 1e-9), 301)
    assert "window recorded" not in steady.steady_verdict(ok, {"KE": np.full(301, 5.0)}, w, 0.02).reason
    short = np.linspace(0.0, w * (1 - 1e-8), 301)
    v = steady.steady_verdict(short, {"KE": np.full(301, 5.0)}, w, 0.02)
    assert v.steady is False and v.reason == "only 60 of the 60 (d/g)^1/2 window recorded"
    # the text gives what was recorded (t[-1] − t[0], whatever the clock's origin)
    t = np.arange(10.0, 40.05, 0.1)
    v = steady.steady_verdict(t, {"KE": np.ones(len(t))}, 60.0, 0.02)
    assert (v.steady, v.reason, v.window, v.tol, v.series) == (False, "only 30 of the 60 (d/g)^1/2 window recorded",
                                                               60.0, 0.02, {})
    v = steady.steady_verdict(np.array([]), {"KE": np.array([])}, 60.0, 0.02)
    assert v.steady is False and v.reason == "only 0 of the 60 (d/g)^1/2 window recorded"


@pytest.mark.parametrize("n_blocks,n_in,ok", [(8, 16, True), (8, 15, False), (3, 16, True), (3, 15, False),
                                              (12, 24, True), (12, 23, False)])
def test_too_few_samples_in_the_window(n_blocks, n_in, ok):
    # at least max(2 n_blocks, 4 MIN_BLOCKS = 16) samples in [t[-1] − window, t[-1]], both ends
    # included. A long record sampled every 60/(n_in − 1): exactly n_in samples in the last 60.
    dt = 60.0 / (n_in - 1)
    t = 1000.0 - dt * np.arange(200)[::-1]
    y = 5.0 + 0.01 * np.sin(3 * t)
    v = steady.steady_verdict(t, {"KE": y}, 60.0, 0.02, n_blocks=n_blocks)
    few = f"too few samples ({n_in}) in the 60 (d/g)^1/2 window"
    if ok:
        assert v.reason != few and set(v.series) == {"KE"}
    else:
        assert (v.steady, v.reason, v.window, v.tol, v.series) == (False, few, 60.0, 0.02, {})


def test_too_few_samples_counts_only_the_trailing_window():
    # 15 samples in the last 60 of a long record (spacing 4.2): too few, whatever came before
    t = 1000.0 - 4.2 * np.arange(300)[::-1]
    v = steady.steady_verdict(t, {"KE": np.ones(300)}, 60.0, 0.02)
    assert v.reason == "too few samples (15) in the 60 (d/g)^1/2 window"


def test_non_finite_values_only_count_inside_the_tested_span():
    y = KE.copy()
    y[T == 40.0] = np.nan  # the first sample of the 60 window (t = 40): inside
    v = steady.steady_verdict(T, {"h": KE, "KE": y}, 60.0, 0.02)
    assert (v.steady, v.reason, v.window, v.tol) == (False, "KE has non-finite values", 60.0, 0.02)
    assert set(v.series) == {"h"}  # the series tested before it are kept
    t = 0.25 * np.arange(401.0)  # exact in binary: the window's first sample is t = 40 exactly
    y = 100.0 + ar1(401, 1.0, 0.2, 13)
    y[t < 40.0] = np.inf  # everything before the window, up to the sample just before it (39.75): outside
    v = steady.steady_verdict(t, {"KE": y}, 60.0, 0.02)
    assert v.steady and "non-finite" not in v.reason
    # with max_window, the span checked for non-finite values is the longest window
    v = steady.steady_verdict(t, {"KE": y}, 60.0, 0.02, max_window=80.0)
    assert v.reason == "KE has non-finite values"


def test_single_precision_series_are_analysed_in_double_precision():
    # DEM series may be stored in float32; the test converts them to float64 first, so the result
    # is that of the same (float32-representable) values given as float64, exactly
    # (t from 0.1: the float32 difference t[-1] − t[0] would round, the float64 one of the same values not)
    t32 = (0.1 + 0.2 * np.arange(2000)).astype(np.float32)
    assert float(t32[-1] - t32[0]) != float(t32[-1]) - float(t32[0])
    y32 = (1000.0 + ar1(2000, 20.0, 10.0, 14)).astype(np.float32)
    t64, y64 = t32.astype(np.float64), y32.astype(np.float64)
    a = steady.steady_verdict(t32, {"KE": y32}, 100.0, 0.01, max_window=300.0)
    b = steady.steady_verdict(t64, {"KE": y64}, 100.0, 0.01, max_window=300.0)
    assert a.to_dict() == b.to_dict()
    assert steady.window_verdict(t32, {"KE": y32}, 0.01) == steady.window_verdict(t64, {"KE": y64}, 0.01)
    assert steady.correlation_time(t32, y32) == steady.correlation_time(t64, y64)
    assert steady.drift_interval(t32, y32) == steady.drift_interval(t64, y64)


# ---------------------------------------------------------------- window_verdict
def test_window_verdict_without_a_window():
    for t in (np.array([]), np.array([3.0])):
        out = steady.window_verdict(t, {"KE": np.ones(len(t))}, 0.01)
        assert out == {"verdict": None, "reason": "no averaging window recorded", "tol": 0.01, "span": 0.0,
                       "series": {}}
    # a span, but too short to test: steady_verdict's reason, verdict None
    for t in (np.array([0.0, 0.25, 0.5]), np.array([0.0, 2.0])):
        out = steady.window_verdict(t, {"KE": np.ones(len(t))}, 0.01)
        assert out["verdict"] is None and out["span"] == t[-1] - t[0] and out["series"] == {}
        assert out["reason"] == f"too few samples ({len(t)}) in the {t[-1]:g} (d/g)^1/2 window"


@pytest.mark.parametrize("n_blocks,alpha", [(8, 0.05), (6, 0.1)])
def test_window_verdict_is_the_steady_test_over_the_span(n_blocks, alpha):
    # the series records are steady_verdict's over the whole window, relative to the mean
    t = np.arange(0.0, 500.0, 0.2) + 7.0
    y = 45800.0 * (1.0 + ar1(len(t), 20.0, 0.01, 12))
    out = steady.window_verdict(t, {"KE": y}, 0.01, n_blocks=n_blocks, alpha=alpha)
    v = steady.steady_verdict(t, {"KE": y}, t[-1] - t[0], 0.01, n_blocks=n_blocks, alpha=alpha)
    r = v.series["KE"]
    assert out["span"] == t[-1] - t[0] and out["tol"] == 0.01
    assert out["series"]["KE"] == {"drift": r["drift"] / abs(r["mean"]), "ci_half": r["ci_half"] / abs(r["mean"]),
                                   "resolution": r["resolution"], "tau": r["tau"]}
    assert out["verdict"] == "steady" and out["reason"] == "window " + v.reason


def test_window_verdict_texts_of_drifting_and_open():
    t = 0.2 * np.arange(2400.0)  # 8 blocks of 300: the mean of the block means is the mean at span/2
    # drifting: two noise-free ramps of 5 % and -3 % per 500 (1 % tolerance); relative to the mean
    # the drift is 0.05 span/500 / (1 + 0.05 (span/2)/500)
    y = {"KE": 100.0 * (1 + 0.05 * t / 500.0), "h": 20.0 * (1 - 0.03 * t / 500.0)}
    out = steady.window_verdict(t, y, 0.01)
    s = out["series"]
    span = t[-1] - t[0]
    assert out["verdict"] == "drifting"
    assert s["KE"]["drift"] == pytest.approx(0.05 * span / 500.0 / (1 + 0.05 * span / 2 / 500.0), rel=1e-9)
    parts = [f"{k} drifts {s[k]['drift']:+.2%} +- {s[k]['ci_half']:.2%} over {span:.4g} (d/g)^1/2" for k in ("KE", "h")]
    assert out["reason"] == "; ".join(parts) + " (90 % half-widths; beyond the tolerance 1.00% at one-sided level 0.01)"
    # open: 5 % noise with tau = 20 (d/g)^1/2, flat (tests/test_steady.py: open in >= 30 of 40 seeds; this seed)
    t = np.arange(0.0, 500.0, 0.2)
    span = t[-1] - t[0]
    y = 45800.0 * (1.0 + ar1(len(t), 100.0, 0.05, 0))
    out = steady.window_verdict(t, {"KE": y}, 0.01)
    v = steady.steady_verdict(t, {"KE": y}, span, 0.01)
    assert out["verdict"] == "open"
    assert out["reason"] == "no drift beyond the tolerance detected, none ruled out: " + v.reason


def test_a_drift_exactly_at_the_tolerance_is_not_called_drifting():
    # "drifting" needs |D| − H_d > tol (strictly), H_d = H t_{0.99}/t_{0.95}: with tol set to
    # exactly |D| − H_d of this window (D, H do not depend on tol), the window is not drifting;
    # one ulp below that tol, it is.
    t = np.arange(0.0, 500.0, 0.2)
    y = 45800.0 * (1.0 + 0.04 * t / 500.0 + ar1(len(t), 20.0, 0.01, 15))
    r = steady.window_verdict(t, {"KE": y}, 0.01)["series"]["KE"]
    strict = float(stats.t.ppf(0.99, 6)) / float(stats.t.ppf(0.95, 6))
    edge = abs(r["drift"]) - strict * r["ci_half"]
    assert 0.01 < edge < 0.1
    assert steady.window_verdict(t, {"KE": y}, edge)["verdict"] != "drifting"
    assert steady.window_verdict(t, {"KE": y}, edge - math.ulp(edge))["verdict"] == "drifting"
