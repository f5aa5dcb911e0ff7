"""Contact forces on all disks: the pair loop and the three walls, one law for both.

Geometry of a contact between disk i and disk j (or a wall, a disk of infinite
radius): ``n`` is the unit vector from j to i, ``s = (n_y, -n_x)`` the unit
vector normal to it, chosen so that the tangential velocity of paper Eq. 5 is
``v_t = (v_i - v_j) . s + (d_i omega_i + d_j omega_j) / 2``. The force on i is
``f_n n + f_t s`` and its torque ``(d_i / 2) f_t`` (the same sign for j, which
feels ``-(f_n n + f_t s)``).

Walls: the floor ``y = y_floor`` (``n = +y``), the left wall ``x = 0``
(``n = +x``) and the right wall ``x = width`` (``n = -x``); all move
vertically with the box at ``v_box`` and do not rotate.
"""

import math

import numpy as np
from numba import njit

from .contact import contact_force

__all__ = ["FLOOR", "LEFT", "RIGHT", "ALL_WALLS", "compute_forces"]

FLOOR, LEFT, RIGHT = 1, 2, 4
ALL_WALLS = FLOOR | LEFT | RIGHT


# Bits of `Contacts.wall_hit`: the walls disk i touches (`FLOOR`, `LEFT`, `RIGHT`), and
# whether one of them overlaps it beyond the blow-up overlap.
_WALL_BAD = 8


@njit(cache=True, error_model="numpy")
def _walls(p, c, law, box, step, y_floor, v_box, record):
    """Every disk's wall forces into ``c.wall_f`` (``[i, wall] = fx, fy, torque``) with
    the walls it touches in ``c.wall_hit``; returns whether a wall contact formed or
    opened. `compute_forces` adds them to each disk in its pass over the pairs.

    A pass of their own keeps the pair loop small: interleaved with it, the wall
    checks cost as much as a third of all the pair forces.
    """
    x, y, vx, vy, w, d = p.x, p.y, p.vx, p.vy, p.w, p.d
    wall_zeta, wall_touch, wall_f, wall_hit = c.wall_zeta, c.wall_touch, c.wall_f, c.wall_hit
    wall_any = c.wall_any
    width, walls = box.width, box.walls
    dt, max_overlap = step.dt, step.max_overlap
    changed = False
    n = x.shape[0]
    # Most disks touch no wall and had none: a first pass, vectorised, marks the
    # others, and only those are looked at.
    for i in range(n):
        half_d = 0.5 * d[i]
        wall_hit[i] = ((y[i] - y_floor < half_d) | (x[i] < half_d) | (width - x[i] < half_d)
                       | (wall_any[i] != 0))
    for i in range(n):
        if wall_hit[i] == 0:
            continue
        half_d = 0.5 * d[i]
        hit = 0
        for k in range(3):
            if not walls & (1 << k):
                continue
            if k == 0:
                xi = half_d - (y[i] - y_floor)
            elif k == 1:
                xi = half_d - x[i]
            else:
                xi = half_d - (width - x[i])
            if xi <= 0.0:
                if wall_touch[i, k] != 0:
                    wall_touch[i, k] = 0
                    wall_zeta[i, k] = 0.0
                    changed = True
                continue
            if xi > max_overlap * d[i]:
                hit |= _WALL_BAD
                break
            if k == 0:
                nx, ny = 0.0, 1.0
                v_n = vy[i] - v_box
                v_t = vx[i] + half_d * w[i]
            elif k == 1:
                nx, ny = 1.0, 0.0
                v_n = vx[i]
                v_t = -(vy[i] - v_box) + half_d * w[i]
            else:
                nx, ny = -1.0, 0.0
                v_n = -vx[i]
                v_t = (vy[i] - v_box) + half_d * w[i]
            f_n, f_t, z = contact_force(xi, v_n, v_t, wall_zeta[i, k], dt, law)
            wall_zeta[i, k] = z
            if wall_touch[i, k] == 0:
                wall_touch[i, k] = 1
                changed = True
            hit |= 1 << k
            wall_f[i, k, 0] = f_n * nx + f_t * ny
            wall_f[i, k, 1] = f_n * ny - f_t * nx
            wall_f[i, k, 2] = half_d * f_t
            if record is not None:
                record.wall_fx[i, k] = wall_f[i, k, 0]
                record.wall_fy[i, k] = wall_f[i, k, 1]
        wall_hit[i] = hit
        wall_any[i] = wall_touch[i, 0] | wall_touch[i, 1] | wall_touch[i, 2]
    return changed


@njit(cache=True, error_model="numpy")
def compute_forces(p, c, law, box, step, y_floor, v_box, record):
    """Every contact force, added to ``p.fx, p.fy, p.tq``.

    The caller starts those from gravity, ``mass * (gx, gy)`` and no torque:
    `sim._verlet.advance` does it in its pass over the disks, which saves
    this function a pass of its own.

    The contact history in ``c`` advances over ``step.dt``: a contact that
    forms is flagged, one that opens is cleared. To evaluate forces without
    disturbing a run, pass a copy of the history and ``dt = 0``.

    The wall forces are computed first (`_walls`) and each disk's are added
    as its row of the list starts, so the sums run in one order: forces from
    the rows above, the walls, then the disk's own row.

    Parameters
    ----------
    p : sim._bundles.Particles
        Positions, velocities and angular velocities at which the forces are
        evaluated; the contact forces [m g] and torques [m g d] on each disk
        are added to ``fx, fy, tq``.
    c : sim._bundles.Contacts
        Neighbour list and contact history (see `sim._neighbours`), updated.
    law : sim._bundles.Law
        The contact law (see `sim.contact.contact_force`).
    box : sim._bundles.Box
        Width [d] and walls present (`FLOOR`, `LEFT`, `RIGHT`).
    step : sim._bundles.Stepping
        ``dt``, the step over which the shear history advances [sqrt(d/g)],
        and ``max_overlap``, the overlap as a fraction of ``d_ij`` beyond
        which the state is broken.
    y_floor, v_box : float
        Floor height [d] and box velocity [sqrt(g d)] now.
    record : sim._bundles.Record or None
        Where to also write each contact's force on i.

    Returns
    -------
    changed : bool
        A contact formed or opened.
    bad : int
        Index of a disk overlapping beyond ``step.max_overlap``, or -1.
    """
    changed = _walls(p, c, law, box, step, y_floor, v_box, record)
    x, y, vx, vy, w, fx, fy, tq, d = p.x, p.y, p.vx, p.vy, p.w, p.fx, p.fy, p.tq, p.d
    nb_j, nb_n, nb_zeta, nb_touch = c.nb_j, c.nb_n, c.nb_zeta, c.nb_touch
    wall_f, wall_hit = c.wall_f, c.wall_hit
    dt, max_overlap = step.dt, step.max_overlap
    n = x.shape[0]
    for i in range(n):
        hit = wall_hit[i]
        if hit:
            if hit & _WALL_BAD:
                return changed, i
            for k in range(3):
                if hit & (1 << k):
                    fx[i] += wall_f[i, k, 0]
                    fy[i] += wall_f[i, k, 1]
                    tq[i] += wall_f[i, k, 2]

        xi_, yi_, vxi, vyi, wi, di = x[i], y[i], vx[i], vy[i], w[i], d[i]
        # Disk i's sums in registers: its row lists only j > i, so nothing else writes
        # them meanwhile, and the additions are the same, in the same order.
        fxi, fyi, tqi = fx[i], fy[i], tq[i]
        for k in range(nb_n[i]):
            # Unsigned: an index known >= 0 needs no negative-index wraparound.
            j = np.uintp(nb_j[i, k])
            dx = xi_ - x[j]
            dy = yi_ - y[j]
            r2 = dx * dx + dy * dy
            dij = 0.5 * (di + d[j])
            if r2 < dij * dij:
                # 1 / r as r / r2 with the division beside the square root, not after it,
                # and the relative velocity projected on dx, dy rather than on n: the force
                # waits on the slower of the two alone. A contact's work is one chain of
                # dependent operations, so its length, not their count, sets the pace.
                inv_r2 = 1.0 / r2
                r = math.sqrt(r2)
                xi = dij - r
                if xi > max_overlap * dij:
                    return changed, i
                dvx = vxi - vx[j]
                dvy = vyi - vy[j]
                inv_r = r * inv_r2
                nx = dx * inv_r
                ny = dy * inv_r
                v_n = (dvx * dx + dvy * dy) * inv_r
                v_t = (dvx * dy - dvy * dx) * inv_r + 0.5 * (di * wi + d[j] * w[j])
                f_n, f_t, z = contact_force(xi, v_n, v_t, nb_zeta[i, k], dt, law)
                nb_zeta[i, k] = z
                if nb_touch[i, k] == 0:
                    nb_touch[i, k] = 1
                    changed = True
                ffx = f_n * nx + f_t * ny
                ffy = f_n * ny - f_t * nx
                fxi += ffx
                fyi += ffy
                fx[j] -= ffx
                fy[j] -= ffy
                tqi += 0.5 * di * f_t
                tq[j] += 0.5 * d[j] * f_t
                if record is not None:
                    record.pair_fx[i, k] = ffx
                    record.pair_fy[i, k] = ffy
            elif nb_touch[i, k] != 0:
                nb_touch[i, k] = 0
                nb_zeta[i, k] = 0.0
                changed = True
        fx[i] = fxi
        fy[i] = fyi
        tq[i] = tqi
    return changed, -1
