"""The light across the photo from the beads' gains, against a known light."""

import numpy as np
import pytest

from imaging._light import divide_light, fit_light, light_at


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def test_light_comes_back_the_same_at_any_binning(rng):
    # Gains sampled from a known smooth light come back as that light, scaled
    # to the median bead, and as the same light from a 2x2 binned copy.
    # Non-square so an x/y swap fails.
    h, w = 300, 200

    def light(x, y):
        u, v = (x + 0.5) / w - 0.5, (y + 0.5) / h - 0.5
        return 1.0 - 0.3 * u + 0.2 * v - 0.4 * u * u + 0.1 * u * v - 0.25 * v * v

    x, y = rng.uniform(0, w - 1, 400), rng.uniform(0, h - 1, 400)
    gain = light(x, y)
    coef = fit_light(x, y, gain, (h, w))
    # The light is a quadratic, which the cubic holds exactly: lstsq on exact
    # data leaves ~1e-14, the photo's float32 pixels ~1e-7 relative.
    rows, cols = np.mgrid[0:h, 0:w]
    expected = light(cols, rows) / np.median(gain)
    assert np.allclose(light_at(coef, cols, rows, (h, w)), expected, rtol=1e-9)
    flat = np.full((h, w), 0.5, dtype=np.float32)
    assert np.allclose(divide_light(flat, coef), 0.5 / expected, rtol=1e-6)
    # A binned copy puts the beads at the same fractions of the photo: the
    # same light, to rounding.
    xb, yb = (x + 0.5) / 2 - 0.5, (y + 0.5) / 2 - 0.5
    assert np.allclose(fit_light(xb, yb, gain, (h // 2, w // 2)), coef, rtol=0, atol=1e-9)


def test_a_light_that_runs_wild_falls_back_to_a_lower_degree(rng):
    # Beads in the bottom fifth only, their gains bent by a cubic in v: the
    # cubic through them dives far below a fifth of the median over the
    # empty top of the photo (1 + 50 (v - 0.4)^3 is -35 at the top), so the
    # fit falls back to a lower degree, which stays sane everywhere.
    h, w = 300, 200
    x, y = rng.uniform(0, w - 1, 300), rng.uniform(240, h - 1, 300)
    v = (y + 0.5) / h - 0.5
    gain = 1.0 + 50.0 * (v - 0.4) ** 3 + rng.normal(0, 0.01, x.size)
    coef = fit_light(x, y, gain, (h, w))
    assert len(coef) < 10
    rows, cols = np.mgrid[0:h, 0:w]
    assert light_at(coef, cols, rows, (h, w)).min() > 0.2
    # Too few beads for even a plane: no light.
    assert fit_light(x[:5], y[:5], gain[:5], (h, w)) is None
