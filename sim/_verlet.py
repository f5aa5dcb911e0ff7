"""The time loop: velocity Verlet with the tapping box, in one compiled function.

One step (paper: velocity Verlet): half kick with the old forces, drift,
forces evaluated at the new positions with the half-step velocities (the
damping terms see those), second half kick. The whole box follows
``y_box(t) = A sin(2 pi nu t)`` for ``0 <= t <= 1 / (2 nu)`` and rests at 0
otherwise; its velocity, sampled at the middle of each step, jumps from 0 to
``A 2 pi nu`` as the pulse starts and from ``-A 2 pi nu`` back to 0 as it ends,
the kinks of the trajectory.

Mechanical equilibrium ends a call: once the pulse is over, the contact
network (which disk-disk and disk-wall contacts exist) has not changed for
``hold_steps`` steps and every disk's speed is below ``speed_tol``, or, for a
rattler (fewer than ``rattler_contacts`` contacts), below ``rattler_speed``
(see `sim.config.Equilibrium`).
"""

import math

import numpy as np
from numba import njit

from ._forces import compute_forces
from ._neighbours import rebuild

__all__ = ["RUNNING", "SETTLED", "NOT_FINITE", "OVERLAP", "OVERFLOW", "advance", "box_motion"]

RUNNING, SETTLED, NOT_FINITE, OVERLAP, OVERFLOW = 0, 1, 2, 3, 4

# The speed criterion is checked every this many steps once the contact network
# has held long enough: a speed scan costs as much as a drift.
_SPEED_CHECK_EVERY = 16


@njit(cache=True, error_model="numpy")
def box_motion(t, amp, nu):
    """Height [d] and velocity [sqrt(g d)] of the box at time ``t`` [sqrt(d/g)] into a tap."""
    if amp > 0.0 and 0.0 <= t <= 0.5 / nu:
        omega = 2.0 * math.pi * nu
        return amp * math.sin(omega * t), amp * omega * math.cos(omega * t)
    return 0.0, 0.0


@njit(cache=True, error_model="numpy")
def advance(p, c, law, box, step, clock, max_steps):
    """Advance the state by at most ``max_steps`` steps, stopping at equilibrium.

    All state is in the arrays passed in, so consecutive calls continue
    exactly where the last stopped: splitting a run into calls does not change
    its result. No fast-math: contracting or reassociating floating-point
    operations would depend on how LLVM inlines the force loop, so a freshly
    compiled kernel and a cached one could disagree in the last bit, and a
    tapped bed is chaotic.

    Parameters
    ----------
    p : sim._bundles.Particles
        Disks, updated in place; ``fx, fy, tq`` hold the forces of the last
        evaluation (the next half kick needs them).
    c : sim._bundles.Contacts
        Neighbour list and contact history (see `sim._neighbours`), updated.
    law : sim._bundles.Law
        The contact law (see `sim.contact`).
    box : sim._bundles.Box
        Width, walls and gravity, and this tap's pulse: amplitude ``amp`` [d]
        (0 for none) and frequency ``nu`` [sqrt(g/d)].
    step : sim._bundles.Stepping
        Time step, skin, blow-up overlap, the equilibrium criterion (the
        steps the contact network must hold, negative to run all
        ``max_steps``, and the largest disk speed at equilibrium), and
        whether rebuilds renumber the disks in cell order.
    clock : (3,) int64
        ``[step in this tap, steps since the contact network last changed,
        neighbour-list rebuilds]``, updated.
    max_steps : int
        Steps to run at most in this call.

    Returns
    -------
    status : int
        `RUNNING` (steps used up), `SETTLED`, or an error: `NOT_FINITE`,
        `OVERLAP`, `OVERFLOW` (neighbour row full).
    steps : int
        Steps done in this call.
    bad : int
        The disk at fault for an error, else -1.
    """
    x, y, vx, vy, w, fx, fy, tq = p.x, p.y, p.vx, p.vy, p.w, p.fx, p.fy, p.tq
    mass, inv_m, inv_i, x_ref, y_ref = p.mass, p.inv_m, p.inv_i, p.x_ref, p.y_ref
    dt, skin, hold_steps, speed_tol = step.dt, step.skin, step.hold_steps, step.speed_tol
    amp, nu, width, gx, gy = box.amp, box.nu, box.width, box.gx, box.gy
    n = x.shape[0]
    half = 0.5 * dt
    trigger = (0.5 * skin) ** 2
    t_end = 0.5 / nu if amp > 0.0 else 0.0
    # The second half kick of a step is deferred into the next step's pass over
    # the disks, which then kicks twice, in the same order as two passes would:
    # one pass over the arrays a step instead of two. It is done in its own pass
    # where the speeds are checked and at the end of a call.
    pending = False
    for done in range(max_steps):
        # The pass is written so that LLVM runs it four disks at a time: it has no
        # exit, and its reductions are "any"s (a running maximum would not
        # vectorise without fast-math). A non-finite position is looked up after it.
        stale = False
        finite = True
        for i in range(n):
            vxi, vyi, wi = vx[i], vy[i], w[i]
            if pending:
                vxi += half * fx[i] * inv_m[i]
                vyi += half * fy[i] * inv_m[i]
                wi += half * tq[i] * inv_i[i]
            vxi += half * fx[i] * inv_m[i]
            vyi += half * fy[i] * inv_m[i]
            wi += half * tq[i] * inv_i[i]
            vx[i], vy[i], w[i] = vxi, vyi, wi
            x_new = x[i] + dt * vxi
            y_new = y[i] + dt * vyi
            x[i], y[i] = x_new, y_new
            # The old forces are spent: start the new ones from gravity (see compute_forces).
            fx[i] = mass[i] * gx
            fy[i] = mass[i] * gy
            tq[i] = 0.0
            # v - v is 0 for a finite v and NaN for an infinite or NaN one.
            finite &= (x_new - x_new == 0.0) & (y_new - y_new == 0.0)
            ddx = x_new - x_ref[i]
            ddy = y_new - y_ref[i]
            stale |= ddx * ddx + ddy * ddy > trigger
        if not finite:
            for i in range(n):
                if not (math.isfinite(x[i]) and math.isfinite(y[i])):
                    return NOT_FINITE, done + 1, i
        clock[0] += 1
        t = clock[0] * dt
        y_floor, _ = box_motion(t, amp, nu)
        _, v_box = box_motion(t - half, amp, nu)
        if stale:
            if not rebuild(p, c, width, skin, step.sort):
                return OVERFLOW, done + 1, -1
            clock[2] += 1
        changed, bad = compute_forces(p, c, law, box, step, y_floor, v_box, None)
        if bad >= 0:
            return OVERLAP, done + 1, bad
        if changed:
            clock[1] = 0
        else:
            clock[1] += 1
        check = (hold_steps >= 0 and t > t_end and clock[1] >= hold_steps
                 and clock[0] % _SPEED_CHECK_EVERY == 0)
        pending = not check and done < max_steps - 1
        if not pending:
            for i in range(n):
                vx[i] += half * fx[i] * inv_m[i]
                vy[i] += half * fy[i] * inv_m[i]
                w[i] += half * tq[i] * inv_i[i]
        if check:
            fastest = 0.0
            for i in range(n):
                fastest = max(fastest, vx[i] * vx[i] + vy[i] * vy[i])
            if fastest < speed_tol * speed_tol:
                return SETTLED, done + 1, -1
            if (step.rattler_contacts > 0 and fastest < step.rattler_speed ** 2
                    and _only_rattlers_move(p, c, speed_tol, step.rattler_contacts)):
                return SETTLED, done + 1, -1
    return RUNNING, max_steps, -1


@njit(cache=True, error_model="numpy")
def _only_rattlers_move(p, c, speed_tol, rattler_contacts):
    """Whether every disk of at least ``rattler_contacts`` contacts is below ``speed_tol``.

    Called only when some disk is faster, so the contact count (the list
    holds each pair once) costs nothing on the taps the plain rule ends.
    """
    n = p.x.shape[0]
    contacts = np.zeros(n, np.int64)
    for i in range(n):
        for k in range(c.nb_n[i]):
            if c.nb_touch[i, k]:
                contacts[i] += 1
                contacts[c.nb_j[i, k]] += 1
        for wall in range(3):
            contacts[i] += c.wall_touch[i, wall]
    tol2 = speed_tol * speed_tol
    for i in range(n):
        if contacts[i] >= rattler_contacts and p.vx[i] ** 2 + p.vy[i] ** 2 >= tol2:
            return False
    return True
