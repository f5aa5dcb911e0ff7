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


@njit(cache=True)
def rebuild(p, c, width, skin):
    """Rebuild the neighbour list in place, carrying each contact's history over.

    Parameters
    ----------
    p : sim._bundles.Particles
        Disk centres ``x, y`` [d] and diameters ``d`` [d]; ``x_ref, y_ref``
        receive the centres at this build (for the skin criterion).
    c : sim._bundles.Contacts
        The list (``nb_j, nb_n, nb_zeta, nb_touch``), overwritten; its
        ``old_*`` scratch receives the previous list.
    width : float
        Box width, [d]; the cell grid spans ``0 <= x <= width``.
    skin : float
        Extra reach of the list beyond contact, [d].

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

    head = np.full(ncx * ncy, -1, dtype=np.int64)
    nxt = np.empty(n, dtype=np.int64)
    cell_x = np.empty(n, dtype=np.int64)
    cell_y = np.empty(n, dtype=np.int64)
    # Insert in reverse so each cell's chain lists disks in increasing index:
    # the list's order, and so the force summation order, depends only on positions.
    for i in range(n - 1, -1, -1):
        ix = min(max(int(x[i] / cx), 0), ncx - 1)
        iy = min(int((y[i] - y_lo) / cell), ncy - 1)
        cell_x[i] = ix
        cell_y[i] = iy
        c = iy * ncx + ix
        nxt[i] = head[c]
        head[c] = i

    for i in range(n):
        count = 0
        for iy in range(max(cell_y[i] - 1, 0), min(cell_y[i] + 2, ncy)):
            for ix in range(max(cell_x[i] - 1, 0), min(cell_x[i] + 2, ncx)):
                j = head[iy * ncx + ix]
                while j >= 0:
                    if j > i:
                        reach = 0.5 * (d[i] + d[j]) + skin
                        dx = x[i] - x[j]
                        dy = y[i] - y[j]
                        if dx * dx + dy * dy < reach * reach:
                            if count == cap:
                                return False
                            nb_j[i, count] = j
                            nb_zeta[i, count] = 0.0
                            nb_touch[i, count] = 0
                            for k in range(old_n[i]):
                                if old_j[i, k] == j:
                                    nb_zeta[i, count] = old_zeta[i, k]
                                    nb_touch[i, count] = old_touch[i, k]
                                    break
                            count += 1
                    j = nxt[j]
        nb_n[i] = count
        x_ref[i] = x[i]
        y_ref[i] = y[i]
    return True
