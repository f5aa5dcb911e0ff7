"""Exact area of disks inside an axis-aligned rectangle, shared by `sim` and `imaging`.

Both stages measure the packing fraction the same way: the sum over disks of
the exact area of each disk that lies inside the measuring window, divided by
the window's area. Beads overlapping each other are counted twice, as the
paper does for its photos.
"""

import math

import numpy as np
from numba import njit

__all__ = ["disk_rectangle_area", "window_packing_fraction"]


@njit(cache=True)
def _half_plane(x, r):
    # Area of the disk (centre 0, radius r) with u <= x, for -r <= x <= r.
    return r * r * math.acos(-x / r) + x * math.sqrt(r * r - x * x)


@njit(cache=True)
def _quadrant(x, y, r):
    # Area of the disk (centre 0, radius r) with u <= x and v <= y, by
    # inclusion-exclusion: A = disk - {u > x} - {v > y} + {u > x, v > y}.
    if x <= -r or y <= -r:
        return 0.0
    x = min(x, r)
    y = min(y, r)
    hx = _half_plane(x, r)
    hy = _half_plane(y, r)
    disk = math.pi * r * r
    if x * x + y * y >= r * r:
        # Corner outside the disk: {u > x, v > y} and one of the half planes
        # cannot both meet the disk, depending on the corner's quadrant.
        if x >= 0.0 and y >= 0.0:
            return hx + hy - disk
        if x >= 0.0:
            return hy
        if y >= 0.0:
            return hx
        return 0.0
    sx = math.sqrt(r * r - x * x)
    sy = math.sqrt(r * r - y * y)
    # {u > x, v > y} inside the disk: integrate the arc height above v = y
    # from u = x to where the arc meets v = y.
    upper = 0.5 * (sy * abs(y) + r * r * math.asin(sy / r))
    lower = 0.5 * (x * sx + r * r * math.asin(x / r))
    corner = upper - lower - y * (sy - x)
    if y < 0.0:
        # Below the centre the line v = y cuts the lower arc too: for u from
        # the arc's crossing sy to r, the whole chord (2 sqrt(r^2 - u^2)) lies
        # above v = y, which the upper-arc integral above leaves out.
        corner += 2.0 * (0.25 * math.pi * r * r - upper)
    return hx + hy - disk + corner


@njit(cache=True)
def _areas(x, y, r, xmin, xmax, ymin, ymax, out):
    for k in range(x.shape[0]):
        rk = r[k]
        if rk <= 0.0:
            out[k] = 0.0
            continue
        x1 = xmin - x[k]
        x2 = xmax - x[k]
        y1 = ymin - y[k]
        y2 = ymax - y[k]
        out[k] = (_quadrant(x2, y2, rk) - _quadrant(x1, y2, rk)
                  - _quadrant(x2, y1, rk) + _quadrant(x1, y1, rk))


def disk_rectangle_area(x, y, r, xmin, xmax, ymin, ymax):
    """Exact area of each disk that lies inside a rectangle.

    Parameters
    ----------
    x, y : (N,) array_like of float
        Disk centres, in any length unit (``d`` in `sim`, ``mm`` or ``px`` in
        `imaging`).
    r : float or (N,) array_like of float
        Disk radii, same unit.
    xmin, xmax, ymin, ymax : float
        The rectangle, same unit; ``xmin <= xmax`` and ``ymin <= ymax``.

    Returns
    -------
    area : (N,) ndarray of float
        Area of each disk inside the rectangle, in the unit squared.
    """
    x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
    y = np.ascontiguousarray(y, dtype=np.float64).reshape(-1)
    r = np.ascontiguousarray(np.broadcast_to(np.asarray(r, dtype=np.float64), x.shape))
    if y.shape != x.shape:
        raise ValueError(f"x and y must have the same length, got {x.size} and {y.size}")
    if not (xmin <= xmax and ymin <= ymax):
        raise ValueError(
            f"rectangle must have xmin <= xmax and ymin <= ymax, got "
            f"x [{xmin}, {xmax}], y [{ymin}, {ymax}]")
    out = np.empty_like(x)
    _areas(x, y, r, float(xmin), float(xmax), float(ymin), float(ymax), out)
    return out


def window_packing_fraction(x, y, r, xmin, xmax, ymin, ymax):
    """Packing fraction in a rectangular window.

    ``phi = sum_k area(disk_k inside window) / window area``; overlapping
    disks are counted twice.

    Parameters
    ----------
    x, y, r : array_like of float
        Disk centres and radii (see `disk_rectangle_area`).
    xmin, xmax, ymin, ymax : float
        The window; it must have a positive area.

    Returns
    -------
    phi : float
        The packing fraction in the window, dimensionless.
    """
    area = (xmax - xmin) * (ymax - ymin)
    if not area > 0.0:
        raise ValueError(
            f"window must have a positive area, got x [{xmin}, {xmax}], y [{ymin}, {ymax}]")
    return float(disk_rectangle_area(x, y, r, xmin, xmax, ymin, ymax).sum() / area)
