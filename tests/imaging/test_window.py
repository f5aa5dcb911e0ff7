"""The window rule and phi, checked against brute-force integration."""

import numpy as np
import pytest

from acquisition import disk_rectangle_area
from imaging import measurement_window, packing_fraction
from imaging._window import free_surface_mm


def test_phi_matches_pixel_counting(rng):
    # Discs on a 1/400 mm grid: the area error of pixel counting is about the
    # perimeter x half a grid step, ~1e-5 of the window here.
    x = rng.uniform(0, 10, 60)
    y = rng.uniform(0, 8, 60)
    window = (2.0, 8.0, 1.5, 6.5)
    phi = packing_fraction(x, y, 1.0, window)
    step = 1 / 400
    gx, gy = np.meshgrid(np.arange(window[0], window[1], step) + step / 2,
                         np.arange(window[2], window[3], step) + step / 2)
    covered = sum(((gx - xi) ** 2 + (gy - yi) ** 2 <= 0.25).sum() for xi, yi in zip(x, y))
    assert phi == pytest.approx(covered * step * step / (6.0 * 5.0), abs=1e-4)


def test_limiting_cases_of_the_disc_area():
    r = 0.5
    inside, outside, half, quarter = disk_rectangle_area(
        [5.0, 20.0, 0.0, 0.0], [5.0, 20.0, 5.0, 0.0], r, 0.0, 10.0, 0.0, 10.0)
    assert inside == pytest.approx(np.pi * r * r)
    assert outside == 0.0
    assert half == pytest.approx(np.pi * r * r / 2)
    assert quarter == pytest.approx(np.pi * r * r / 4)


def test_window_sits_margin_inside_walls_floor_and_surface():
    # A flat bed of 10 rows of touching beads: the surface is the top row's top.
    x, y = np.meshgrid(np.arange(10) + 0.5, np.arange(10) + 0.5)
    x, y = x.ravel(), y.ravel()
    assert free_surface_mm(x, y, 1.0, 0.0, 10.0) == pytest.approx(10.0)
    assert measurement_window(x, y, 1.0, 10.0, 2.0) == pytest.approx((2.0, 8.0, 2.0, 8.0))
    # Take a bead off the top row: that column's top drops by one bead.
    drop = np.argmax((y == 9.5) & (x == 4.5))
    assert free_surface_mm(np.delete(x, drop), np.delete(y, drop), 1.0, 0.0, 10.0) == 10.0
    two = (y == 9.5) & ((x == 4.5) | (x == 5.5))
    assert free_surface_mm(x[~two], y[~two], 1.0, 0.0, 10.0) == pytest.approx(9.0)
    with pytest.raises(ValueError, match="no room"):
        measurement_window(x, y, 1.0, 10.0, 5.0)
