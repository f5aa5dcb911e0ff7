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

from numba import njit

from .contact import contact_force

__all__ = ["FLOOR", "LEFT", "RIGHT", "ALL_WALLS", "compute_forces"]

FLOOR, LEFT, RIGHT = 1, 2, 4
ALL_WALLS = FLOOR | LEFT | RIGHT


@njit(cache=True, inline="always")
def _wall(k, i, xi, v_n, v_t, nx, ny, half_d, wall_zeta, wall_touch, dt, update,
          k_n, gamma_n, k_s, gamma_s, mu, truncated):
    # One wall contact of disk i; returns the force on i and whether a contact formed.
    f_n, f_t, z = contact_force(xi, v_n, v_t, wall_zeta[i, k], dt,
                                k_n, gamma_n, k_s, gamma_s, mu, truncated)
    formed = False
    if update:
        wall_zeta[i, k] = z
        if wall_touch[i, k] == 0:
            wall_touch[i, k] = 1
            formed = True
    return f_n * nx + f_t * ny, f_n * ny - f_t * nx, half_d * f_t, formed


@njit(cache=True)
def compute_forces(x, y, vx, vy, w, fx, fy, tq, d, mass, gx, gy,
                   nb_j, nb_n, nb_zeta, nb_touch, wall_zeta, wall_touch,
                   width, walls, y_floor, v_box,
                   k_n, gamma_n, k_s, gamma_s, mu, truncated,
                   dt, update, max_overlap, record, pair_fx, pair_fy, wall_fx, wall_fy):
    """Gravity plus every contact force, written into ``fx, fy, tq``.

    Parameters
    ----------
    x, y, vx, vy, w : (N,) float
        Positions [d], velocities [sqrt(g d)] and angular velocities
        [sqrt(g/d)] at which the forces are evaluated.
    fx, fy, tq : (N,) float
        Output: force [m g] and torque [m g d] on each disk.
    d, mass : (N,) float
        Diameters [d] and masses [m].
    gx, gy : float
        Gravity, [g]; ``(0, -1)`` for the upright box.
    nb_j, nb_n, nb_zeta, nb_touch : arrays
        Neighbour list with per-contact shear history (see `sim.neighbours`).
    wall_zeta, wall_touch : (N, 3) arrays
        Shear history and contact flag of each disk with floor, left, right wall.
    width : float
        Box width, [d].
    walls : int
        Bit mask of the walls present (`FLOOR`, `LEFT`, `RIGHT`).
    y_floor, v_box : float
        Floor height [d] and box velocity [sqrt(g d)].
    k_n, gamma_n, k_s, gamma_s, mu, truncated
        The contact law (see `sim.contact.contact_force`).
    dt : float
        Step over which the shear history advances, [sqrt(d/g)].
    update : bool
        Advance the contact history (False to only evaluate the forces).
    max_overlap : float
        Overlap, as a fraction of ``d_ij``, beyond which the state is broken.
    record : bool
        Also write per-contact forces on i: ``pair_fx, pair_fy`` (shape of
        ``nb_j``) and ``wall_fx, wall_fy`` (N, 3).

    Returns
    -------
    changed : bool
        A contact formed or opened (only tracked when ``update``).
    bad : int
        Index of a disk overlapping beyond ``max_overlap``, or -1.
    """
    n = x.shape[0]
    changed = False
    for i in range(n):
        fx[i] = mass[i] * gx
        fy[i] = mass[i] * gy
        tq[i] = 0.0
    for i in range(n):
        half_d = 0.5 * d[i]
        # Most disks touch no wall and had none: skip the wall checks for them.
        near = (y[i] - y_floor < half_d or x[i] < half_d or width - x[i] < half_d
                or wall_touch[i, 0] | wall_touch[i, 1] | wall_touch[i, 2])
        for k in range(3 if near else 0):
            if not walls & (1 << k):
                continue
            if k == 0:
                xi = half_d - (y[i] - y_floor)
            elif k == 1:
                xi = half_d - x[i]
            else:
                xi = half_d - (width - x[i])
            if xi <= 0.0:
                if wall_touch[i, k] != 0 and update:
                    wall_touch[i, k] = 0
                    wall_zeta[i, k] = 0.0
                    changed = True
                continue
            if xi > max_overlap * d[i]:
                return changed, i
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
            ffx, ffy, torque, formed = _wall(
                k, i, xi, v_n, v_t, nx, ny, half_d, wall_zeta, wall_touch, dt, update,
                k_n, gamma_n, k_s, gamma_s, mu, truncated)
            changed = changed or formed
            fx[i] += ffx
            fy[i] += ffy
            tq[i] += torque
            if record:
                wall_fx[i, k] = ffx
                wall_fy[i, k] = ffy

        xi_, yi_, vxi, vyi, wi, di = x[i], y[i], vx[i], vy[i], w[i], d[i]
        for k in range(nb_n[i]):
            j = nb_j[i, k]
            dx = xi_ - x[j]
            dy = yi_ - y[j]
            r2 = dx * dx + dy * dy
            dij = 0.5 * (di + d[j])
            if r2 < dij * dij:
                r = math.sqrt(r2)
                xi = dij - r
                if xi > max_overlap * dij:
                    return changed, i
                inv_r = 1.0 / r
                nx = dx * inv_r
                ny = dy * inv_r
                dvx = vxi - vx[j]
                dvy = vyi - vy[j]
                v_n = dvx * nx + dvy * ny
                v_t = dvx * ny - dvy * nx + 0.5 * (di * wi + d[j] * w[j])
                f_n, f_t, z = contact_force(xi, v_n, v_t, nb_zeta[i, k], dt,
                                            k_n, gamma_n, k_s, gamma_s, mu, truncated)
                if update:
                    nb_zeta[i, k] = z
                    if nb_touch[i, k] == 0:
                        nb_touch[i, k] = 1
                        changed = True
                ffx = f_n * nx + f_t * ny
                ffy = f_n * ny - f_t * nx
                fx[i] += ffx
                fy[i] += ffy
                fx[j] -= ffx
                fy[j] -= ffy
                tq[i] += 0.5 * di * f_t
                tq[j] += 0.5 * d[j] * f_t
                if record:
                    pair_fx[i, k] = ffx
                    pair_fy[i, k] = ffy
            elif nb_touch[i, k] != 0 and update:
                nb_touch[i, k] = 0
                nb_zeta[i, k] = 0.0
                changed = True
    return changed, -1
