"""The error of a time mean (blocking) and the steady-state test, on synthetic series whose
answer is known: stationary AR(1) processes (known variance of the mean) and drifting ones."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import lfilter

from harness import time_mean
from harness.dem import steady

DT = 0.2  # the fidelity ladder's log_dt: energy samples every 0.2 (d/g)^1/2


def ar1(n: int, phi: float, sd: float, rng) -> np.ndarray:
    """Stationary AR(1) with marginal standard deviation ``sd`` (1000 samples of burn-in)."""
    e = rng.normal(0.0, sd * math.sqrt(1.0 - phi**2), n + 1000)
    return lfilter([1.0], [1.0, -phi], e)[1000:]


def var_mean_ar1(n: int, phi: float, sd: float) -> float:
    """Exact variance of the mean of n samples of a stationary AR(1): sd²/n (1 + 2 Σ (1 − k/n) φ^k)."""
    k = np.arange(1, n)
    return sd**2 / n * (1.0 + 2.0 * float(np.sum((1.0 - k / n) * phi**k)))


def phi_for_tau(tau_samples: float) -> float:
    return (tau_samples - 1.0) / (tau_samples + 1.0)


# ---------------------------------------------------------------- the estimator
@pytest.mark.parametrize("phi", [0.0, 0.5, 0.9])
def test_blocking_error_of_ar1_mean(phi):
    n, seeds = 8192, 100
    exact = math.sqrt(var_mean_ar1(n, phi, 1.0))
    ses, means = [], []
    for s in range(seeds):
        x = ar1(n, phi, 1.0, np.random.default_rng(s))
        ses.append(float(time_mean.blocking(x).se))
        means.append(float(x.mean()))
    ses, means = np.array(ses), np.array(means)
    # The median estimate is within 10 % of the exact value: blocks >= 5 tau leave a bias
    # of about -tau/(2 B) <= -10 % in the variance, i.e. <= 5 % in the SE, plus the scatter of
    # the median of 100 estimates (each ~10-15 % at the chosen level): ~2 %.
    assert np.median(ses) == pytest.approx(exact, rel=0.10)
    # Coverage of mean +- 1.645 SE is 90 % for a correct SE; 100 seeds scatter by 3 % (binomial),
    # so [0.80, 0.97] fails for an SE 25 % too small (coverage 79 %) or 35 % too large (97.6 %).
    cover = np.mean(np.abs(means) < 1.645 * ses)
    assert 0.80 <= cover <= 0.97
    # tau = n Var(mean) / Var(x): (1 + phi)/(1 - phi) for an AR(1)
    tau = time_mean.blocking(ar1(n, phi, 1.0, np.random.default_rng(99))).tau
    assert float(tau) == pytest.approx((1 + phi) / (1 - phi), rel=0.35)


def test_naive_error_would_be_far_too_small_for_correlated_data():
    # The estimator must account for the correlation: for phi = 0.9 the naive SE is 4.4 x too small.
    x = ar1(8192, 0.9, 1.0, np.random.default_rng(7))
    naive = x.std(ddof=1) / math.sqrt(len(x))
    assert float(time_mean.mean_standard_error(x)) > 3.0 * naive


def test_blocking_columns_constant_and_short_series():
    rng = np.random.default_rng(3)
    x = np.column_stack([ar1(2048, 0.0, 1.0, rng), ar1(2048, 0.8, 2.0, rng), np.full(2048, 5.0)])
    b = time_mean.blocking(x)
    assert b.se.shape == (3,) and b.tau.shape == (3,)
    assert b.se[2] == 0.0  # a constant has no error
    assert b.se[1] > b.se[0]  # larger and more correlated noise: larger error
    assert time_mean.mean_standard_error(x.reshape(2048, 3, 1)).shape == (3, 1)
    assert np.all(np.isinf(time_mean.mean_standard_error(np.ones((3, 2)))))  # too short: no estimate
    assert not time_mean.blocking(np.arange(6.0)).converged  # one level only: no plateau to find
    with pytest.raises(ValueError, match="at least 4 samples"):
        time_mean.blocking(np.ones(3))


@settings(max_examples=30, deadline=None)
@given(scale=st.floats(1e-3, 1e4), shift=st.floats(-1e4, 1e4), seed=st.integers(0, 2**31 - 1))
def test_blocking_is_affine_equivariant(scale, shift, seed):
    x = ar1(1024, 0.7, 1.0, np.random.default_rng(seed))
    a, b = time_mean.blocking(x), time_mean.blocking(scale * x + shift)
    assert float(b.se) == pytest.approx(scale * float(a.se), rel=1e-6)
    assert float(b.tau) == pytest.approx(float(a.tau), rel=1e-6)


# ---------------------------------------------------------------- the steady-state test
def _pass_rate(T, window, tol, mean, sd, tau_t, drift_per_window=0.0, seeds=100, **kw):
    t = np.arange(0.0, T, DT)
    phi = phi_for_tau(tau_t / DT)
    verdicts = []
    for s in range(seeds):
        y = mean * (1.0 + drift_per_window * (t - t[-1]) / window) + ar1(len(t), phi, sd, np.random.default_rng(s))
        verdicts.append(steady.steady_verdict(t, {"KE": y}, window, tol, **kw))
    return np.mean([v.steady for v in verdicts]), verdicts


def test_stationary_series_at_its_noise_floor_passes():
    # The paper-level case: KE ~ 45.8k, 1 % tolerance, noise that puts the drift's
    # half-width near the tolerance (1 % fluctuation, tau = 4 (d/g)^1/2, 100 (d/g)^1/2 window).
    rate, vs = _pass_rate(400.0, 100.0, 0.01, 45800.0, 458.0, 4.0)
    # K_FLOOR = 3 puts the limit ~2 half-widths beyond the noise: >= 95 % of seeds pass (measured 97-98 %)
    assert rate >= 0.95
    rec = vs[0].series["KE"]
    assert rec["noise_limited"] and 0.01 < rec["resolution"] <= steady.MAX_RELAX * 0.01
    assert rec["window"] >= 100.0 and rec["tau"] > 0
    # Without the noise floor (the limit at tol |mean| alone) the same flat series mostly fails:
    rate_old, _ = _pass_rate(400.0, 100.0, 0.01, 45800.0, 458.0, 4.0, max_relax=1.0)
    assert rate_old < 0.5


def test_quiet_stationary_series_passes_at_the_requested_tolerance():
    rate, vs = _pass_rate(300.0, 100.0, 0.01, 45800.0, 100.0, 2.0)
    assert rate >= 0.98  # noise far below the 1 % band: nearly always accepted
    # the noise floor (~0.6 % here) stays below the tolerance, so the test resolves the requested
    # 1 % in nearly every seed (the floor's own estimate scatters by ~30 % with this window)
    at_tol = np.mean([v.series["KE"]["resolution"] == pytest.approx(0.01) for v in vs])
    assert at_tol >= 0.9


@pytest.mark.parametrize("drift", [0.06, 0.10])
def test_slowly_drifting_series_fails(drift):
    # 6 % per 100 (d/g)^1/2 is >= 2 x the resolution (~2.6 %) of these windows: never accepted.
    rate, vs = _pass_rate(400.0, 100.0, 0.01, 45800.0, 458.0, 4.0, drift_per_window=drift)
    assert rate <= 0.02
    assert "KE: drift" in vs[0].reason


def test_drift_fails_even_when_quiet():
    rate, _ = _pass_rate(300.0, 100.0, 0.01, 45800.0, 100.0, 2.0, drift_per_window=0.03)
    assert rate == 0.0  # 3 % per window against a 1 % limit with a 0.2 % noise floor


def test_an_approach_to_steady_state_is_not_steady_too_early():
    # KE 30 % below its plateau at tilt, relaxing with time scale 60: over the last 100 of 200
    # (d/g)^1/2 it still rises by 4.6 %, ~2 x the test's resolution at this noise. Never steady.
    t = np.arange(0.0, 200.0, DT)
    n_steady = 0
    for s in range(30):
        noise = ar1(len(t), phi_for_tau(20.0), 458.0, np.random.default_rng(s))
        ke = 45800.0 * (1.0 - 0.3 * np.exp(-t / 60.0)) + noise
        n_steady += steady.steady_verdict(t, {"KE": ke}, 100.0, 0.01).steady
    assert n_steady == 0


def test_verdict_records_and_reasons():
    t = np.arange(0.0, 100.0, 0.1)
    rng = np.random.default_rng(4)
    ke = 100 + 0.1 * t + ar1(len(t), 0.9, 0.5, rng)  # 6 % rise over a 60 window: outside a 3 % band
    v = steady.steady_verdict(t, {"KE": ke, "h": 17 + 0 * t}, 60.0, 0.03)
    assert not v.steady and "KE" in v.reason and v.series["h"]["stationary"]
    for k in ("mean", "drift", "ci_half", "limit", "window", "tau", "resolution", "noise_limited"):
        assert k in v.series["KE"]
    short = steady.steady_verdict(t[:100], {"KE": ke[:100]}, 60.0, 0.03)
    assert not short.steady and "window" in short.reason
    nan = steady.steady_verdict(t, {"KE": np.where(t > 90, np.nan, 1.0)}, 60.0, 0.03)
    assert not nan.steady and "non-finite" in nan.reason
    with pytest.raises(ValueError, match="tol"):
        steady.steady_verdict(t, {"KE": ke}, 60.0, 1.5)


def test_correlated_noise_within_a_wide_band_passes():
    rng = np.random.default_rng(3)
    t = np.arange(0, 100, 0.1)
    ok = sum(steady.steady_verdict(t, {"KE": 100 + ar1(len(t), 0.9, 0.5 / math.sqrt(1 - 0.81), rng)}, 60.0,
                                   0.03).steady for _ in range(20))
    assert ok >= 18  # noise (sd 1.1 %) small against the 3 % band: nearly always accepted



# ---------------------------------------------------------------- the averaging window as a whole
def _window_classes(ramp: float, sd: float, tau_t: float, seeds: int = 100, span: float = 500.0):
    """Counts of `steady.window_verdict` classes over seeds: a paper-level averaging window (mean KE
    45.8k, energy every DT) of AR(1) noise of relative ``sd`` and correlation time ``tau_t`` on a
    linear ramp of ``ramp`` (relative) over the window, at the paper tolerance of 1 %."""
    t = np.arange(0.0, span, DT)
    phi = phi_for_tau(tau_t / DT)
    out = {k: 0 for k in steady.WINDOW_VERDICTS}
    for s in range(seeds):
        y = 45800.0 * (1.0 + ramp * (t - t.mean()) / span + ar1(len(t), phi, sd, np.random.default_rng(s)))
        out[steady.window_verdict(t, {"KE": y}, 0.01)["verdict"]] += 1
    return out


def test_a_stationary_window_is_steady_and_almost_never_called_drifting():
    # "drifting" needs the drift beyond the 1 % tolerance at one-sided level 0.01 (a 1 % test even for
    # a drift of exactly 1 %); a flat window gets there far more rarely (measured: 0 of 100)
    c = _window_classes(0.0, 0.01, 4.0)
    assert c["drifting"] <= 2 and c["steady"] >= 90


def test_a_drift_below_the_tolerance_is_not_called_drifting():
    # half the tolerance: the drift is real but harmless at this level (never shown to exceed 1 %
    # with less than 5 % probability even at exactly the tolerance)
    assert _window_classes(0.005, 0.01, 4.0)["drifting"] <= 2


def test_a_drift_beyond_the_tolerance_is_detected():
    # 5 % over the window, 5 x the tolerance, with the noise of the case above: always detected
    assert _window_classes(0.05, 0.01, 4.0)["drifting"] == 100


def test_a_window_too_noisy_to_tell_is_open_not_drifting():
    # 5 % noise with tau = 20 (d/g)^1/2 (the paper's 24-degree windows): neither steady nor drifting;
    # the 8 block means of ~25 correlation times give a noisy half-width, which the stricter level of
    # "drifting" absorbs (measured 1 of 100 at 0.01; it would be 4 of 40 at the 5 % of the steady test)
    c = _window_classes(0.0, 0.05, 20.0, seeds=40)
    assert c["open"] >= 30 and c["drifting"] <= 2
    rec = steady.window_verdict(np.arange(0.0, 500.0, DT), {"KE": np.full(2500, 1.0)}, 0.01)
    assert rec["verdict"] == "steady" and rec["series"]["KE"]["drift"] == pytest.approx(0.0, abs=1e-12)
    assert steady.window_verdict(np.array([1.0]), {"KE": np.ones(1)}, 0.01)["verdict"] is None


def test_wandering_mean_error_covers_a_fixed_small_case():
    """The slowly-wandering-mean estimator on 300 AR(1) series sampled like a paper window
    (250 samples, τ_c = 30 (d/g)^½ at spacing 2: τ_int = 30 samples): its 90 % intervals cover
    the true mean at least 85 % of the time (binomial sd of a 0.90 coverage over 300: 0.017; the
    benchmark's 2000 series give 0.93), where blocking's cover fewer than 82 % (0.76 there)."""
    from harness.time_mean import blocking, wandering_mean_error

    rng = np.random.default_rng(7)
    phi = np.exp(-2.0 / 30.0)
    x = np.empty((300, 250))
    x[:, 0] = rng.normal(size=300)
    for k in range(1, 250):
        x[:, k] = phi * x[:, k - 1] + np.sqrt(1 - phi ** 2) * rng.normal(size=300)
    cov_w = np.mean([abs(s.mean()) <= wandering_mean_error(s).half90 for s in x])
    cov_b = np.mean([abs(s.mean()) <= 1.6449 * float(blocking(s).se) for s in x])
    assert cov_w >= 0.85 and cov_b < 0.82, (cov_w, cov_b)
