"""Exact disk-rectangle area against numerical integration and limiting cases."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from acquisition import disk_rectangle_area, window_packing_fraction


def integrated_area(cx, cy, r, xmin, xmax, ymin, ymax):
    """Area by integrating, over x, the chord of the disk that lies inside [ymin, ymax]."""
    lo, hi = max(xmin, cx - r), min(xmax, cx + r)
    if lo >= hi:
        return 0.0

    def chord(x):
        h = math.sqrt(max(r * r - (x - cx) ** 2, 0.0))
        return max(0.0, min(cy + h, ymax) - max(cy - h, ymin))

    # The integrand has kinks where the circle crosses y = ymin or y = ymax.
    kinks = [cx + s * math.sqrt(r * r - (y - cy) ** 2)
             for y in (ymin, ymax) if abs(y - cy) < r for s in (-1, 1)]
    kinks = [k for k in kinks if lo < k < hi]
    return quad(chord, lo, hi, points=kinks or None, epsabs=1e-13, epsrel=1e-12, limit=200)[0]


def test_against_numerical_integration():
    rng = np.random.default_rng(21)
    n = 300
    x, y = rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n)
    r = rng.uniform(0.05, 1.0, n)
    # A non-square rectangle, so a swap of x and y fails.
    xmin, xmax, ymin, ymax = -0.7, 0.9, -0.3, 0.45
    exact = disk_rectangle_area(x, y, r, xmin, xmax, ymin, ymax)
    ref = np.array([integrated_area(*p, xmin, xmax, ymin, ymax) for p in zip(x, y, r)])
    # quad reaches ~1e-12 of r^2 on this smooth piecewise integrand; 1e-9 leaves room.
    np.testing.assert_allclose(exact, ref, rtol=0, atol=1e-9)
    assert np.count_nonzero((ref > 0) & (ref < math.pi * r * r - 1e-9)) > 50


def test_reference_integration_can_fail():
    # The helper is not compared with itself: a shifted disk must disagree.
    assert abs(integrated_area(0.1, 0.0, 0.5, 0, 1, 0, 1)
               - disk_rectangle_area([0.0], [0.0], 0.5, 0, 1, 0, 1)[0]) > 1e-3


@pytest.mark.parametrize(("cx", "cy", "rect", "area"), [
    (0.0, 0.0, (-2, 2, -2, 2), math.pi),            # fully inside
    (5.0, 0.0, (-2, 2, -2, 2), 0.0),                # fully outside
    (0.0, 0.0, (0, 3, -3, 3), math.pi / 2),         # edge through the centre
    (0.0, 0.0, (0, 3, 0, 3), math.pi / 4),          # corner at the centre
    (0.0, 0.0, (-3, 0, -3, 0), math.pi / 4),        # the opposite corner
    (0.0, 0.0, (-0.2, 0.3, -0.1, 0.4), 0.5 * 0.5),  # rectangle inside the disk
    (0.0, 1.0, (-2, 2, -2, 0), 0.0),                # tangent from above
    (0.0, 0.0, (-1, 1, -1, 1), math.pi),            # the disk's bounding square
])
def test_limiting_cases(cx, cy, rect, area):
    assert disk_rectangle_area([cx], [cy], 1.0, *rect)[0] == pytest.approx(area, abs=1e-12)


def test_circular_segment():
    # Edge at distance h from the centre: a segment of r^2 acos(h/r) - h sqrt(r^2 - h^2).
    r, h = 0.5, 0.2
    seg = r * r * math.acos(h / r) - h * math.sqrt(r * r - h * h)
    assert disk_rectangle_area([0.0], [0.0], r, h, 10, -10, 10)[0] == pytest.approx(seg, rel=1e-12)


def test_additive_over_a_split_rectangle():
    rng = np.random.default_rng(22)
    x, y, r = rng.uniform(0, 4, 100), rng.uniform(0, 3, 100), 0.5
    whole = disk_rectangle_area(x, y, r, 0.5, 3.5, 0.2, 2.7)
    left = disk_rectangle_area(x, y, r, 0.5, 1.9, 0.2, 2.7)
    right = disk_rectangle_area(x, y, r, 1.9, 3.5, 0.2, 2.7)
    np.testing.assert_allclose(left + right, whole, atol=1e-12)


def test_zero_radius_and_bad_input():
    assert disk_rectangle_area([0.0], [0.0], 0.0, -1, 1, -1, 1)[0] == 0.0
    with pytest.raises(ValueError, match="same length"):
        disk_rectangle_area([0.0, 1.0], [0.0], 1.0, -1, 1, -1, 1)
    with pytest.raises(ValueError, match="xmin <= xmax"):
        disk_rectangle_area([0.0], [0.0], 1.0, 1, -1, -1, 1)
    with pytest.raises(ValueError, match="positive area"):
        window_packing_fraction([0.0], [0.0], 1.0, 0, 0, -1, 1)


def test_packing_fraction_of_a_hexagonal_lattice():
    # Touching unit disks on a triangular lattice fill pi / (2 sqrt 3) of the
    # plane; a window of whole unit cells (1 x sqrt 3) holds exactly that.
    d = 1.0
    i, j = np.meshgrid(np.arange(-10, 11), np.arange(-10, 11))
    x = (i + 0.5 * (j % 2)) * d
    y = j * d * math.sqrt(3) / 2
    phi = window_packing_fraction(x.ravel(), y.ravel(), d / 2, 0.0, 4 * d, 0.0,
                                  2 * math.sqrt(3) * d)
    assert phi == pytest.approx(math.pi / (2 * math.sqrt(3)), rel=1e-12)
