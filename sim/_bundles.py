"""The typed bundles the compiled kernels take: state, contact history, law, box, stepping.

Each bundle is a named tuple: numba hands a named tuple to a compiled function
as a struct of its fields (its arrays by reference), so
``p.x[i]`` in a kernel costs what ``x[i]`` did, and the kernels stay cacheable
(``cache=True``). Measured with numba 0.68 on one core of a loaded machine, in
one process, the flat-argument kernels and these in turns on copies of one
512-disk bed being tapped (60 runs of 2000 steps, identical trajectories):
33.8 M particle-steps/s at best and 23.8 in the median with flat arguments,
34.5 and 23.4 with named tuples, the same within the machine's noise. A
``numba.experimental.jitclass`` ran a pair loop 15-25% slower than flat
arguments in a micro-benchmark and cannot be cached, which adds 2-3 s of
compilation to every process (every sweep worker). Structured arrays would
interleave the fields the loops stream through into one record per disk, a
change of memory layout rather than a bundling.

The builders (`law`, `box`, `stepping`) coerce every field to the one type
the kernels were compiled for, so an ``int`` where a ``float`` is meant does
not compile (and cache) a second copy of them.
"""

from collections import namedtuple

import numpy as np

from .contact import TANGENTIAL_MODELS

__all__ = ["Box", "Contacts", "Law", "Particles", "Record", "Stepping", "box", "law",
           "record", "stepping"]

Particles = namedtuple("Particles", ["x", "y", "vx", "vy", "w", "fx", "fy", "tq", "d", "mass",
                                     "inv_m", "inv_i", "x_ref", "y_ref", "tag"])
"""Per-disk arrays, (N,) float: centres [d], velocities [sqrt(g d)], angular velocities
[sqrt(g/d)], forces [m g] and torques [m g d] of the last evaluation, diameters [d],
masses [m], inverse masses [1/m] and moments of inertia [1/(m d^2)], the centres
at the last neighbour-list build [d]; ``tag`` (N,) int64 is each disk's number at
creation, which a renumbering in cell order carries along."""

Contacts = namedtuple("Contacts", ["nb_j", "nb_n", "nb_zeta", "nb_touch", "wall_zeta",
                                   "wall_touch", "old_j", "old_n", "old_zeta", "old_touch",
                                   "wall_f", "wall_hit", "wall_any"])
"""The neighbour list (ELL rows: ``nb_j`` (N, K) int32, ``nb_n`` (N,) int32) with each
pair's shear history ``nb_zeta`` [d] and in-contact flag ``nb_touch`` (N, K) uint8; the
same for the floor, left and right wall (``wall_zeta``, ``wall_touch``, (N, 3)); and
scratch of the list's shapes (``old_*``) a rebuild copies the previous list into, and
the scratch of a force evaluation's wall forces (``wall_f`` (N, 3, 3) [m g], [m g d],
``wall_hit`` (N,) uint8; see `sim._forces._walls`); ``wall_any`` (N,) uint8, whether
disk i touches any wall, is ``wall_touch``'s rows or-ed, kept beside it because a
pass over all disks vectorises on it and not on ``wall_touch``'s rows of three."""

Law = namedtuple("Law", ["k_n", "gamma_n", "k_s", "gamma_s", "mu", "truncated"])
"""The contact law (see `sim.contact.contact_force`): stiffnesses [m g / d], dampings
[m sqrt(g/d)], friction coefficient, and 0 (paper) or 1 (truncated)."""

Box = namedtuple("Box", ["width", "walls", "gx", "gy", "amp", "nu"])
"""The box and its motion: width [d], bit mask of the walls present, gravity [g], and
the pulse of the current tap, amplitude [d] (0 for none) and frequency [sqrt(g/d)]."""

Stepping = namedtuple("Stepping", ["dt", "skin", "max_overlap", "hold_steps", "speed_tol",
                                   "rattler_contacts", "rattler_speed", "sort"])
"""Integration and equilibrium: time step [sqrt(d/g)], neighbour-list skin [d], the
overlap (fraction of ``d_ij``) that counts as blown up, the steps the contact network
must hold (negative: never stop at equilibrium), the speed below which every disk
must be [sqrt(g d)], except those with fewer than ``rattler_contacts`` contacts,
which must be below ``rattler_speed`` [sqrt(g d)], and whether rebuilds renumber the
disks in cell order."""

Record = namedtuple("Record", ["pair_fx", "pair_fy", "wall_fx", "wall_fy"])
"""Where a force evaluation writes each contact's force on i, [m g]: ``pair_*`` of the
neighbour list's shape, ``wall_*`` (N, 3)."""


def law(material):
    """The `Law` of a `sim.config.Material`."""
    return Law(float(material.k_n), float(material.gamma_n), float(material.k_s),
               float(material.gamma_s), float(material.mu),
               int(TANGENTIAL_MODELS[material.tangential]))


def box(width, walls, gravity, amp=0.0, nu=1.0):
    """A `Box` of width ``width`` [d] with walls ``walls``, gravity ``(gx, gy)`` [g] and
    the pulse ``amp`` [d], ``nu`` [sqrt(g/d)]."""
    return Box(float(width), int(walls), float(gravity[0]), float(gravity[1]), float(amp),
               float(nu))


def stepping(integration, equilibrium=None, hold_steps=-1, sort=False):
    """The `Stepping` of a `sim.config.Integration` (and `Equilibrium`, whose speed
    tolerances count only when ``hold_steps >= 0``)."""
    e = equilibrium
    speed_tol, rattlers, rattler_speed = ((0.0, 0, 0.0) if e is None else
                                          (e.speed_tol, e.rattler_contacts, e.rattler_speed))
    return Stepping(float(integration.dt), float(integration.skin),
                    float(integration.max_overlap), int(hold_steps), float(speed_tol),
                    int(rattlers), float(rattler_speed), bool(sort))


def record(n, cap):
    """A zeroed `Record` for ``n`` disks and neighbour rows of ``cap``."""
    return Record(np.zeros((n, cap)), np.zeros((n, cap)), np.zeros((n, 3)), np.zeros((n, 3)))
