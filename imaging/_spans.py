"""The pixels each bead owns, as runs of columns, row by row.

A pixel belongs to the bead whose centre is nearest, within the footprint
radius ``rt``, unless it lies inside another bead's disc grown by the blur
(``r_excl``): pixels where two beads meet belong to neither, so a
neighbour's edge never enters a bead's template or its fit. Along one row
each part of that rule is an interval of columns (the footprint's chord, a
half-line per neighbour for "nearer than it", the complement of a chord per
neighbour for its grown disc), so a bead's pixels are a few runs per row,
found from its neighbours alone, without visiting a pixel or holding an
image-sized map.
"""

import math

import numpy as np
from numba import njit

from ._raster import disc_row, pixel_range

__all__ = ["neighbour_lists", "owned_spans"]


def owned_spans(x, y, rt, r_excl, bounds, shape):
    """The runs of pixels each bead owns.

    Parameters
    ----------
    x, y : (N,) float ndarray, [px]
        Bead centres (x = column, y = row; pixel centres at integers).
    rt : float, [px]
        Footprint radius: a bead owns pixels within it only.
    r_excl : float, [px]
        Radius of the grown disc (the bead and its blurred edge) a pixel
        must lie outside of for every bead but its owner; ``< rt``.
    bounds : sequence of 4 float, [px]
        ``(left, right, top, bottom)``: pixels whose centres lie outside
        belong to no bead.
    shape : tuple of int
        ``(H, W)`` of the photo.

    Returns
    -------
    start : (N + 1,) int64 ndarray
        Bead ``i`` owns the runs ``start[i]`` to ``start[i + 1] - 1``.
    row, first, last : (M,) int32 ndarray
        Run ``k`` is the pixels ``first[k] .. last[k]`` (inclusive) of row
        ``row[k]``.
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    y = np.ascontiguousarray(y, dtype=np.float64)
    n = x.size
    # A neighbour's bisector cuts the footprint only within 2 rt, its grown
    # disc within rt + r_excl < 2 rt.
    nstart, neighbours = neighbour_lists(x, y, 2.0 * rt)
    degree = int(np.diff(nstart).max()) if n else 0
    bnd = np.asarray(bounds, dtype=np.float64)
    start = np.zeros(n + 1, dtype=np.int64)
    # Room for a run per footprint row and bead to begin with; most rows
    # have one run, a few two or three where a neighbour's grown disc
    # pokes in.
    capacity = max(16, 2 * n * (2 * int(rt) + 3))
    while True:
        row = np.empty(capacity, dtype=np.int32)
        first = np.empty(capacity, dtype=np.int32)
        last = np.empty(capacity, dtype=np.int32)
        count = _runs(x, y, rt, r_excl, bnd, shape[0], shape[1], nstart, neighbours, degree,
                      start, row, first, last)
        if count >= 0:
            return start, row[:count], first[:count], last[:count]
        capacity *= 2


def neighbour_lists(x, y, reach):
    """Every point's neighbours closer than ``reach``.

    Parameters
    ----------
    x, y : (N,) float64 ndarray, [px]
        Points.
    reach : float, [px]
        Neighbours lie closer than this (> 0).

    Returns
    -------
    start : (N + 1,) int64 ndarray
        Point ``i``'s neighbours are ``neighbours[start[i]:start[i + 1]]``.
    neighbours : (M,) int64 ndarray
    """
    start = np.zeros(x.size + 1, dtype=np.int64)
    if x.size == 0:
        return start, np.zeros(0, dtype=np.int64)
    # The points filed in square cells of side reach, in order of cell:
    # each looks at its own and the 8 cells around it.
    x0, y0 = x.min(), y.min()
    nx = int((x.max() - x0) / reach) + 1
    cell = (np.floor((y - y0) / reach).astype(np.int64) * nx
            + np.floor((x - x0) / reach).astype(np.int64))
    order = np.argsort(cell, kind="stable")
    ny = int(cell.max() // nx) + 1
    cell_start = np.searchsorted(cell[order], np.arange(nx * ny + 1))
    count = np.zeros(x.size, dtype=np.int64)
    _scan(x, y, reach, cell, order, cell_start, nx, ny, start, count, count, False)
    np.cumsum(count, out=start[1:])
    neighbours = np.empty(start[-1], dtype=np.int64)
    _scan(x, y, reach, cell, order, cell_start, nx, ny, start, count, neighbours, True)
    return start, neighbours


@njit(cache=True)
def _scan(x, y, reach, cell, order, cell_start, nx, ny, start, count, neighbours, fill):
    # Counts each point's neighbours into count, or (fill) lists them in
    # neighbours from start on.
    r2 = reach * reach
    for i in range(x.shape[0]):
        cx = cell[i] % nx
        cy = cell[i] // nx
        k = start[i]
        n = 0
        for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
            for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                g = gy * nx + gx
                for q in range(cell_start[g], cell_start[g + 1]):
                    j = order[q]
                    if j == i:
                        continue
                    dx = x[j] - x[i]
                    dy = y[j] - y[i]
                    if dx * dx + dy * dy < r2:
                        if fill:
                            neighbours[k + n] = j
                        n += 1
        if not fill:
            count[i] = n


@njit(cache=True)
def _runs(xs, ys, rt, r_excl, bounds, h, w, nstart, neighbours, degree, start, row_of,
          first_of, last_of):
    # Fills start and the runs; returns the number of runs, or -1 when the
    # run arrays are too short.
    capacity = row_of.shape[0]
    c_lo, c_hi = pixel_range(bounds[0], bounds[1], w)
    r2 = r_excl * r_excl
    size = max(degree, 1)
    # Per neighbour of the bead at hand: its centre, and the bisector's
    # terms (pixel col is nearer the bead than the neighbour where
    # 2 col dx < (xj + xi) dx + vy^2 - uy^2, vy and uy the row's offsets
    # from the two centres).
    nx = np.empty(size)
    ny = np.empty(size)
    ndx = np.empty(size)
    nsum = np.empty(size)
    cut_lo = np.empty(size, dtype=np.int64)
    cut_hi = np.empty(size, dtype=np.int64)
    k = 0
    for i in range(xs.shape[0]):
        start[i] = k
        xi = xs[i]
        yi = ys[i]
        m_n = nstart[i + 1] - nstart[i]
        for q in range(m_n):
            j = neighbours[nstart[i] + q]
            nx[q] = xs[j]
            ny[q] = ys[j]
            ndx[q] = xs[j] - xi
            nsum[q] = (xs[j] + xi) * (xs[j] - xi)
        y0, y1 = pixel_range(max(yi - rt, bounds[2]), min(yi + rt, bounds[3]), h)
        for row in range(y0, y1 + 1):
            uy = row - yi
            a, b = disc_row(xi, uy, rt, w)
            if a < c_lo:
                a = c_lo
            if b > c_hi:
                b = c_hi
            m = 0
            for q in range(m_n):
                vy = row - ny[q]
                rhs = nsum[q] + vy * vy - uy * uy
                dx = ndx[q]
                # The bisector's column, rounded only where it falls inside
                # the run (a nearly vertical pair puts it far off).
                if dx > 0.0:
                    if rhs <= 2.0 * dx * b:
                        b = int(math.ceil(rhs / (2.0 * dx))) - 1
                elif dx < 0.0:
                    if rhs <= 2.0 * dx * a:
                        a = int(math.floor(rhs / (2.0 * dx))) + 1
                elif rhs <= 0.0:
                    b = a - 1
                if a > b:
                    break
                # Outside the neighbour's grown disc: the open chord it cuts
                # from the row, filed by its first column.
                if vy * vy < r2:
                    half = math.sqrt(r2 - vy * vy)
                    lo = int(math.floor(nx[q] - half)) + 1
                    hi = int(math.ceil(nx[q] + half)) - 1
                    p = m
                    while p > 0 and cut_lo[p - 1] > lo:
                        cut_lo[p] = cut_lo[p - 1]
                        cut_hi[p] = cut_hi[p - 1]
                        p -= 1
                    cut_lo[p] = lo
                    cut_hi[p] = hi
                    m += 1
            if a > b:
                continue
            # The interval a .. b less the chords, left to right.
            col = a
            for p in range(m):
                if cut_lo[p] > b:
                    break
                if cut_lo[p] > col:
                    if k == capacity:
                        return -1
                    row_of[k] = row
                    first_of[k] = col
                    last_of[k] = cut_lo[p] - 1
                    k += 1
                if cut_hi[p] + 1 > col:
                    col = cut_hi[p] + 1
            if col <= b:
                if k == capacity:
                    return -1
                row_of[k] = row
                first_of[k] = col
                last_of[k] = b
                k += 1
    start[xs.shape[0]] = k
    return k
