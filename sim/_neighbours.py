"""Verlet neighbour list with a skin, built from a cell list, keeping contact history.

Each disk ``i`` lists the disks ``j > i`` closer than ``d_ij + skin`` (ELL
layout: row ``i`` of ``nb_j`` holds ``nb_n[i]`` entries). The list is rebuilt
when some disk has moved more than ``skin / 2`` since the last build, which
guarantees no contact is missed in between. The shear history ``zeta`` and the
in-contact flag belong to the contact, not to the list: a rebuild carries them
over to the new list, and only an opening contact clears them (in `sim._forces`).
"""

import math

import numpy as np
from numba import njit

__all__ = ["max_neighbours", "rebuild"]


def max_neighbours(d_min, d_max, skin, max_overlap):
    """Row length of the neighbour list: an upper bound on disks within reach.

    Disks whose centres lie within ``R = d_max + skin`` of a centre, and are at
    least ``s = d_min (1 - max_overlap)`` apart, cannot cover more than the
    densest packing fraction ``pi / (2 sqrt 3)`` of the disk of radius
    ``R + s / 2``; that bounds their number.
    """
    reach = d_max + skin
    s = d_min * (1.0 - max_overlap)
    return int(math.ceil(((reach + 0.5 * s) / (0.5 * s)) ** 2 * math.pi / (2.0 * math.sqrt(3.0)))) + 1


@njit(cache=True, inline="always")
def _permute(a, order, tmp):
    # a[:] = a[order] for an (N,) or (N, 3) array, through the scratch tmp of a's shape.
    for i in range(order.shape[0]):
        tmp[i] = a[order[i]]
    a[:] = tmp


@njit(cache=True, error_model="numpy")
def rebuild(p, c, width, skin, sort):
    """Rebuild the neighbour list in place, carrying each contact's history over.

    With ``sort``, the disks are first renumbered in cell order (row by row
    of the cell grid, in their previous order within a cell; ``p.tag`` follows
    them), so that disks that touch sit close together in memory: the force
    loop then reads its neighbours from cache lines it has just used. Without
    it the numbering is kept, as a scene placed by hand needs.

    Parameters
    ----------
    p : sim._bundles.Particles
        Disk centres ``x, y`` [d] and diameters ``d`` [d]; ``x_ref, y_ref``
        receive the centres at this build (for the skin criterion). With
        ``sort`` every per-disk array is permuted.
    c : sim._bundles.Contacts
        The list (``nb_j, nb_n, nb_zeta, nb_touch``), overwritten; its
        ``old_*`` scratch receives the previous list. With ``sort`` the wall
        contacts' rows are permuted with the disks.
    width : float
        Box width, [d]; the cell grid spans ``0 <= x <= width``.
    skin : float
        Extra reach of the list beyond contact, [d].
    sort : bool
        Renumber the disks in cell order.

    Returns
    -------
    ok : bool
        False if a row overflowed (more neighbours than ``nb_j.shape[1]``).
    """
    x, y, d, x_ref, y_ref = p.x, p.y, p.d, p.x_ref, p.y_ref
    nb_j, nb_n, nb_zeta, nb_touch = c.nb_j, c.nb_n, c.nb_zeta, c.nb_touch
    old_j, old_n, old_zeta, old_touch = c.old_j, c.old_n, c.old_zeta, c.old_touch
    n = x.shape[0]
    cap = nb_j.shape[1]
    old_j[:, :] = nb_j
    old_n[:] = nb_n
    old_zeta[:, :] = nb_zeta
    old_touch[:, :] = nb_touch

    d_max = 0.0
    y_lo = y[0]
    y_hi = y[0]
    for i in range(n):
        d_max = max(d_max, d[i])
        y_lo = min(y_lo, y[i])
        y_hi = max(y_hi, y[i])
    cell = d_max + skin
    # A disk thrown far away must not make the grid huge: cap the row count.
    cell = max(cell, (y_hi - y_lo) / (4.0 * n + 16.0))
    ncx = max(1, int(width / cell))
    cx = width / ncx
    ncy = int((y_hi - y_lo) / cell) + 1

    # Counting sort by cell, stable: ``member[start[k]:start[k + 1]]`` are the
    # disks of cell k in increasing index, so the list's order, and with it the
    # force summation order, depends only on positions and the numbering.
    cell_of = np.empty(n, dtype=np.int64)
    start = np.zeros(ncx * ncy + 1, dtype=np.int64)
    for i in range(n):
        ix = min(max(int(x[i] / cx), 0), ncx - 1)
        iy = min(int((y[i] - y_lo) / cell), ncy - 1)
        cell_of[i] = iy * ncx + ix
        start[cell_of[i] + 1] += 1
    for k in range(ncx * ncy):
        start[k + 1] += start[k]
    member = np.empty(n, dtype=np.int64)
    fill = start[:-1].copy()
    for i in range(n):
        member[fill[cell_of[i]]] = i
        fill[cell_of[i]] += 1

    # prev[i]: the number disk i had in the previous list.
    if sort:
        prev = member.copy()
        tmp = np.empty(n)
        for a in (p.x, p.y, p.vx, p.vy, p.w, p.fx, p.fy, p.tq, p.d, p.mass, p.inv_m, p.inv_i):
            _permute(a, prev, tmp)
        _permute(p.tag, prev, np.empty(n, dtype=p.tag.dtype))
        _permute(c.wall_zeta, prev, np.empty_like(c.wall_zeta))
        _permute(c.wall_touch, prev, np.empty_like(c.wall_touch))
        _permute(c.wall_any, prev, np.empty_like(c.wall_any))
        _permute(cell_of, prev, np.empty(n, dtype=np.int64))
        for i in range(n):
            member[i] = i
    else:
        prev = np.arange(n)

    for i in range(n):
        count = 0
        cy = cell_of[i] // ncx
        cxi = cell_of[i] - cy * ncx
        for iy in range(max(cy - 1, 0), min(cy + 2, ncy)):
            for ix in range(max(cxi - 1, 0), min(cxi + 2, ncx)):
                k0 = iy * ncx + ix
                for m in range(start[k0], start[k0 + 1]):
                    j = member[m]
                    if j <= i:
                        continue
                    reach = 0.5 * (d[i] + d[j]) + skin
                    dx = x[i] - x[j]
                    dy = y[i] - y[j]
                    if dx * dx + dy * dy < reach * reach:
                        if count == cap:
                            return False
                        nb_j[i, count] = j
                        nb_zeta[i, count] = 0.0
                        nb_touch[i, count] = 0
                        # The pair's history sits in the row of its lower old number.
                        lo, hi = min(prev[i], prev[j]), max(prev[i], prev[j])
                        for k in range(old_n[lo]):
                            if old_j[lo, k] == hi:
                                nb_zeta[i, count] = old_zeta[lo, k]
                                nb_touch[i, count] = old_touch[lo, k]
                                break
                        count += 1
        nb_n[i] = count
        x_ref[i] = x[i]
        y_ref[i] = y[i]
    return True
