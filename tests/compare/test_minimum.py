"""phi_min and Gamma_min from a local quadratic in ln Gamma, with bootstrap errors."""

import math

import numpy as np
import pytest

from compare import count_minima, fit_minimum, zero_crossing

GAMMA = np.geomspace(2.0, 100.0, 11)
G_MIN, PHI_MIN, CURV, NOISE = 17.0, 0.80, 0.01, 0.0008


def parabola(rng):
    x = np.log(GAMMA / G_MIN)
    return PHI_MIN + CURV * x ** 2 + NOISE * rng.standard_normal(len(x))


def test_parabola_minimum_within_bootstrap_error():
    fit = fit_minimum(GAMMA, parabola(np.random.default_rng(1)), np.full(11, NOISE), seed=1)
    assert fit.found and fit.resolved, fit.message
    # 3 bootstrap sd: a Gaussian estimate misses this 0.3% of the time.
    assert abs(math.log(fit.gamma_min / G_MIN)) < 3 * fit.log_gamma_min_err
    assert abs(fit.value_min - PHI_MIN) < 3 * fit.value_min_err


def test_bootstrap_error_matches_the_scatter_of_estimates():
    """The bootstrap error of ln Gamma_min is the actual scatter over noise realisations."""
    rng = np.random.default_rng(2)
    estimates, errors = [], []
    for seed in range(60):
        fit = fit_minimum(GAMMA, parabola(rng), np.full(11, NOISE), seed=seed)
        estimates.append(math.log(fit.gamma_min))
        errors.append(fit.log_gamma_min_err)
    # The sd of 60 estimates is known to ~ 1/sqrt(2 * 59) = 9%; allow 35% for the
    # bootstrap's own spread and the clipping of the vertex to the bracket.
    assert np.std(estimates, ddof=1) == pytest.approx(np.mean(errors), rel=0.35)


def test_no_interior_minimum_says_so():
    rising = 0.80 + 0.01 * np.log(GAMMA)
    fit = fit_minimum(GAMMA, rising, np.full(11, 1e-4))
    assert not fit.found and not fit.resolved
    assert "no interior minimum" in fit.message and "smallest Gamma" in fit.message
    assert "extend the sweep below" in fit.message
    falling = fit_minimum(GAMMA, -rising, np.full(11, 1e-4))
    assert "largest Gamma" in falling.message
    few = fit_minimum(GAMMA[:2], rising[:2])
    assert not few.found and "at least 3" in few.message


def test_pure_noise_is_rarely_a_resolved_minimum():
    rng = np.random.default_rng(3)
    resolved = sum(fit_minimum(GAMMA, NOISE * rng.standard_normal(11), np.full(11, NOISE),
                               seed=i).resolved for i in range(100))
    # Both end points 2 error bars above the lowest of 11 points: measured ~1.5% on
    # 200 draws; 10% is far outside the binomial spread of that rate.
    assert resolved <= 10


def test_search_range_picks_the_local_minimum():
    y = np.cos(2.2 * np.log(GAMMA))  # minima at Gamma = exp(pi / 2.2) = 4.2 and 72.6
    low = fit_minimum(GAMMA, y, np.full(11, 1e-3), search=(3.0, 10.0))
    high = fit_minimum(GAMMA, y, np.full(11, 1e-3), search=(30.0, 90.0))
    assert low.found and 3.0 <= low.gamma_min <= 10.0
    assert high.found and 30.0 <= high.gamma_min <= 100.0
    nothing = fit_minimum(GAMMA, y, np.full(11, 1e-3), search=(10.0, 40.0))
    assert not nothing.found and "no local minimum" in nothing.message


def test_zero_crossing():
    y = 0.05 * (np.log(34.0) - np.log(GAMMA))
    zc = zero_crossing(GAMMA, y, np.full(11, 1e-3))
    assert zc.found and zc.direction == -1
    assert zc.gamma_zero == pytest.approx(34.0, rel=1e-6)  # linear in ln Gamma: exact
    none = zero_crossing(GAMMA, np.full(11, 1e-4), np.full(11, 1e-3))
    assert not none.found and "every Gamma" in none.message


def test_zero_crossing_of_one_direction():
    # Negative at the lowest Gamma, positive, then negative above Gamma = 34.
    y = 0.05 * (np.log(34.0) - np.log(GAMMA))
    y[0] = -0.1
    first = zero_crossing(GAMMA, y, np.full(11, 1e-3))
    assert first.direction == 1 and first.gamma_zero < GAMMA[1]
    down = zero_crossing(GAMMA, y, np.full(11, 1e-3), direction=-1)
    assert down.direction == -1 and down.gamma_zero == pytest.approx(34.0, rel=1e-6)
    rising = np.abs(y) * np.sign(np.log(GAMMA / 34.0))
    up = zero_crossing(GAMMA, rising, np.full(11, 1e-3), direction=1)
    assert up.direction == 1 and up.gamma_zero == pytest.approx(34.0, rel=1e-6)
    assert "no sign change from + to -" in zero_crossing(GAMMA, rising, np.full(11, 1e-3),
                                                         direction=-1).message


def test_count_minima():
    e = np.full(11, 0.01)
    assert count_minima(np.log(GAMMA / 17.0) ** 2, e) == 1
    assert count_minima(np.cos(2.2 * np.log(GAMMA)), e) >= 2
    assert count_minima(np.linspace(0, 1, 11), e) == 0
    assert count_minima(0.001 * np.random.default_rng(4).standard_normal(11), e) == 0
