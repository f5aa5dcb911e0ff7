"""Steady-state statistics against series with known answers."""

import math

import numpy as np
import pytest

from compare import (block_sem, combine_runs, integrated_autocorr_time, mser_truncation,
                     steady_state)


def tau_ar1(a):
    """Integrated autocorrelation time of AR(1): 1/2 + sum a^k = (1 + a) / (2 (1 - a))."""
    return (1 + a) / (2 * (1 - a))


def test_tau_int_of_ar1(ar1_series):
    ar1 = ar1_series
    a, n = 0.8, 50_000
    tau, reliable = integrated_autocorr_time(ar1(np.random.default_rng(3), n, a))
    # Sokal: var(tau_hat) ~ 2 (2M + 1) / n tau^2 with M ~ 5 tau ~ 23, so the
    # relative sd is sqrt(2 * 47 / 5e4) = 0.043; 4 sd allowed.
    assert reliable
    assert tau == pytest.approx(tau_ar1(a), rel=4 * 0.043)


def test_error_bar_of_ar1_matches_theory(ar1_series):
    ar1 = ar1_series
    a, n = 0.8, 50_000
    s = steady_state(ar1(np.random.default_rng(4), n, a), transient=0)
    theory = math.sqrt(2 * tau_ar1(a) / n)  # unit variance
    # sem = std sqrt(2 tau / n): relative error is half that of tau (0.043 / 2), 4 sd.
    assert s.sem == pytest.approx(theory, rel=4 * 0.022)
    # Blocking: the plateau value carries the error of its level, ~ 1/sqrt(2 * 16).
    assert s.sem_block == pytest.approx(theory, rel=0.3)


def test_error_bar_covers_the_true_mean(ar1_series):
    """Over many AR(1) series the 2-sem interval holds the true mean ~95% of the time."""
    ar1 = ar1_series
    rng = np.random.default_rng(5)
    a, n, trials = 0.8, 2000, 400
    hits = naive = 0
    for _ in range(trials):
        s = steady_state(ar1(rng, n, a), transient=0)
        hits += abs(s.mean) < 2 * s.sem
        naive += abs(s.mean) < 2 * s.std / math.sqrt(s.n)
    # Binomial sd of the coverage at p = 0.954: sqrt(p (1 - p) / 400) = 0.0105; 3 sd.
    assert 0.954 - 3 * 0.0105 <= hits / trials <= 0.954 + 3 * 0.0105
    # The check has teeth: the uncorrelated error bar (3x too small here) fails it.
    assert naive / trials < 0.954 - 3 * 0.0105


def test_mser_drops_a_compaction_transient(ar1_series):
    ar1 = ar1_series
    rng = np.random.default_rng(6)
    k = np.arange(600)
    true = 0.82
    x = true - 0.03 * np.exp(-k / 15.0) + 0.003 * ar1(rng, len(k), 0.3)
    s = steady_state(x)
    # MSER minimises the error of the remaining mean, so what it must achieve is a
    # bias of that mean (the transient averaged over the kept taps) below its error bar.
    assert np.mean(0.03 * np.exp(-k[s.transient:] / 15.0)) < s.sem
    assert s.transient <= 300
    assert abs(s.mean - true) < 3 * s.sem
    # The cut matters: keeping every tap would carry several times the bias.
    bias = 0.03 * np.exp(-k / 15.0)
    assert bias.mean() > 5 * bias[s.transient:].mean()


def test_mser_respects_equilibration_and_override():
    x = np.r_[np.full(50, 10.0), np.random.default_rng(7).standard_normal(500)]
    assert steady_state(x, min_transient=50).transient >= 50
    assert steady_state(x, transient=12).transient == 12
    assert mser_truncation(np.ones(8)) == 0


def test_mser_never_cuts_more_than_half():
    rng = np.random.default_rng(8)
    for _ in range(20):
        assert mser_truncation(rng.standard_normal(200)) <= 100


def test_block_sem_of_white_noise():
    n = 4096
    # White noise: the naive error is right; blocking must not inflate it (level error ~ 1/sqrt(2 * 16)).
    assert block_sem(np.random.default_rng(9).standard_normal(n)) == pytest.approx(
        1 / math.sqrt(n), rel=0.3)


def test_combine_runs():
    rng = np.random.default_rng(10)
    runs = [steady_state(m + 0.01 * rng.standard_normal(400), transient=0)
            for m in (0.80, 0.81, 0.82)]
    ens = combine_runs(runs)
    assert ens.n_runs == 3
    assert ens.mean == pytest.approx(np.mean([r.mean for r in runs]))
    assert ens.spread == pytest.approx(np.std([r.mean for r in runs], ddof=1))
    # Runs that disagree far beyond their own error bars: the spread sets the error.
    assert ens.sem == pytest.approx(ens.spread / math.sqrt(3))
    assert ens.delta == pytest.approx(np.mean([r.std for r in runs]))
    single = combine_runs(runs[:1])
    assert single.sem == runs[0].sem and math.isnan(single.spread)


def test_short_series_has_no_block_error_but_a_steady_state():
    rng = np.random.default_rng(11)
    # 15 photos of a run, as in the bundled experiment: too short to block-average.
    x = 0.82 + 0.01 * rng.standard_normal(15)
    assert math.isnan(block_sem(x))
    s = steady_state(x)
    assert s.n > 0 and np.isfinite(s.mean) and np.isfinite(s.sem)


def test_combine_runs_with_a_single_tap_run():
    # One run has one tap (no std): means still combine, Delta uses the other run alone.
    rng = np.random.default_rng(12)
    runs = [steady_state(0.8 + 0.01 * rng.standard_normal(100), transient=0),
            steady_state([0.81], transient=0)]
    ens = combine_runs(runs)
    assert ens.n_runs == 2 and np.isfinite(ens.mean)
    assert ens.delta == pytest.approx(runs[0].std) and math.isnan(ens.delta_spread)


def test_drift_of_steady_series_is_a_unit_z_score(ar1_series):
    rng = np.random.default_rng(9)
    z = np.array([steady_state(ar1_series(rng, 100, 0.3), transient=0).drift
                  for _ in range(400)])
    # 400 series give the spread of z to 3.5%; tau_int estimated from 100 taps
    # runs low (Sokal's window), which widens z by a few percent more.
    assert 0.9 < z.std() < 1.2
    assert abs(z.mean()) < 3 * 1.2 / math.sqrt(400)
    # The report's threshold of 3 flags a steady run rarely (N(0, 1): 0.3%).
    assert np.mean(np.abs(z) > 3) < 0.03


def test_drift_finds_a_slow_trend(ar1_series):
    """A ramp of 2 sd over 100 taps: the half means differ by 2 * 50 / 99 sd."""
    rng = np.random.default_rng(10)
    a, n, ramp = 0.3, 100, 2.0
    z = [steady_state(ar1_series(rng, n, a) + ramp * np.arange(n) / (n - 1), transient=0).drift
         for _ in range(200)]
    # Error of the difference: unit variance, tau = (1 + a) / (2 (1 - a)), halves of 50 taps.
    expected = ramp * 50 / (n - 1) / math.sqrt(2 * 2 * tau_ar1(a) / 50)
    # The per-series error bar runs ~8% low (the spread of z above is ~1.08), so
    # the median may sit above the closed form; taking the error from the raw
    # series instead (the trend inflating both std and tau) would give ~2.2.
    assert 0.9 * expected < np.median(z) < 1.25 * expected


def test_drift_needs_thirty_taps():
    assert math.isnan(steady_state(np.linspace(0, 1, 29), transient=0).drift)
    # A noiseless ramp: the residuals about the line are round-off, so z is huge.
    assert steady_state(np.linspace(0, 1, 30), transient=0).drift > 1e6
    assert steady_state(np.full(30, 0.82), transient=0).drift == 0.0
