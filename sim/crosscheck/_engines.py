"""Setting up the same scene in our DEM and in pymunk.

What differs, and cannot be set up away: pymunk (Chipmunk) treats disks as
rigid bodies. It resolves a contact by impulses at the velocity level, with a
restitution coefficient applied at once instead of a spring-dashpot acting
over a contact time, and Coulomb friction as a cone on each step's impulse
instead of a tangential spring ``k_s`` with dashpot ``gamma_s``. So pymunk has
no overlap-dependent force, no contact duration, no attractive dashpot tail
and no tangential elasticity; overlaps up to ``collision_slop`` are left alone
and deeper ones are pushed apart by pseudo-velocities that do not enter the
dynamics. Its integrator is semi-implicit Euler.

The mapping: pymunk combines two shapes' ``elasticity`` and ``friction`` by
their product, so disks get ``sqrt(e_pair)`` and ``sqrt(mu)``, walls
``e_wall / sqrt(e_pair)`` and ``sqrt(mu)``, which gives disk-disk pairs the
pair restitution and disk-wall contacts the wall restitution of our
spring-dashpot (``m_eff = m / 2`` and ``m``) and both the friction ``mu``.

Fixed disks (the silo's rough floor) are disks of infinite mass: in the DEM
their inverse mass and moment are 0 (the kernels' kicks then leave them
still), in pymunk they are circles on the static body with the walls'
material, since the spring-dashpot against an immovable disk has ``m_eff =
m`` like a wall. Side walls that slide (the silo) are segments on a
kinematic body in pymunk, the box's own motion in the DEM.
"""

import math

import numpy as np
import pymunk

from sim import State
from sim.tap import ALL_WALLS, FLOOR, LEFT, RIGHT, integrate

from ._theory import restitution

__all__ = ["PYMUNK_SLOP", "PYMUNK_WALL_TILT", "add_disk", "add_fixed_disk", "dem_run",
           "dem_state", "pymunk_contacts", "pymunk_space"]

PYMUNK_SLOP = 1e-5
"""pymunk's ``collision_slop``, [d]: the overlap it leaves uncorrected. The DEM's
static overlap of one disk on the floor is ``m g / k_n = 1e-5 d`` under the paper's
law, so rest heights of the two engines are comparable at that level."""

_WALL_TYPE = 1  # collision types of floor, left, right wall: 1, 2, 3; disks 0
_WALL_REACH = 1e4  # length of pymunk's wall segments and height of its side walls, [d]

PYMUNK_WALL_TILT = 2.0 * _WALL_REACH * np.finfo(float).eps / 0.4
"""How far pymunk's wall normals may tilt from rounding, [rad]: it finds a
circle's contact on a segment ``2 * 1e4 d`` long through the closest point,
rounded to ``eps`` of that length, seen from a centre at least 0.4 d away."""


def dem_state(cfg, x, y, vx=None, vy=None, w=None, d=None, fixed=0):
    """A DEM state of disks at ``x, y`` [d].

    ``d`` [d] defaults to unit disks; masses go with area (``m = d^2``). The
    first ``fixed`` disks do not move (infinite mass and moment).
    """
    x = np.asarray(x, dtype=float)
    d = np.ones_like(x) if d is None else np.asarray(d, dtype=float)
    state = State.new(x, np.asarray(y, dtype=float), d, d ** 2, cfg.system.width,
                      cfg.integration.skin, cfg.integration.max_overlap, vx=vx, vy=vy)
    if w is not None:
        state.w[:] = w
    state.inv_m[:fixed] = 0.0
    state.inv_i[:fixed] = 0.0
    return state


def dem_run(state, cfg, duration, gravity=(0.0, -1.0), walls=ALL_WALLS, sample=None,
            settle=False, box=None):
    """Advance a DEM state by ``duration`` [sqrt(d/g)].

    With ``sample`` [sqrt(d/g)], returns the times and copies of ``x, y, vx,
    vy, w`` every ``sample``; with ``settle``, stops at mechanical equilibrium
    (`SimConfig.equilibrium`) and returns whether it was reached. ``box =
    (amp, nu)`` moves the box as a tap does (`sim._verlet.box_motion`),
    from the pulse's start.
    """
    dt = cfg.integration.dt
    steps = int(round(duration / dt))
    if box is not None:
        state.clock[0] = 0  # the pulse is timed from the tap's first step
        integrate(state, cfg, *box, steps, -1, gravity=gravity, walls=walls)
        return None
    if settle:
        hold = int(math.ceil(cfg.equilibrium.hold_time / dt))
        status, _ = integrate(state, cfg, 0.0, 1.0, steps, hold, gravity=gravity, walls=walls)
        return status == 1
    if sample is None:
        integrate(state, cfg, 0.0, 1.0, steps, -1, gravity=gravity, walls=walls)
        return None
    per = max(1, int(round(sample / dt)))
    rows = [(0.0, *(a.copy() for a in (state.x, state.y, state.vx, state.vy, state.w)))]
    done = 0
    while done < steps:
        n = min(per, steps - done)
        integrate(state, cfg, 0.0, 1.0, n, -1, gravity=gravity, walls=walls)
        done += n
        rows.append((done * dt, *(a.copy() for a in (state.x, state.y, state.vx, state.vy,
                                                      state.w))))
    t = np.array([r[0] for r in rows])
    return t, *(np.array([r[k] for r in rows]) for k in range(1, 6))


def pymunk_space(material, width, walls=ALL_WALLS, gravity=(0.0, -1.0), iterations=50,
                 sliding_sides=False):
    """A pymunk space with our box and the material mapped as the module says.

    With ``sliding_sides``, the side walls sit on a kinematic body (set its
    velocity to slide them) instead of the static one.

    Returns ``(space, disk_props, wall_props)``: the ``(elasticity,
    friction)`` to give each disk's shape (see `add_disk`) and each fixed
    disk's (see `add_fixed_disk`).
    """
    space = pymunk.Space()
    space.gravity = gravity
    # A resting stack needs the sequential-impulse solver to converge through
    # every layer of it; 50 passes cover the scenes here (at most ~10 layers).
    space.iterations = iterations
    space.collision_slop = PYMUNK_SLOP
    e_pair = restitution(material.k_n, material.gamma_n, 0.5)
    e_wall = restitution(material.k_n, material.gamma_n, 1.0)
    disk_e = math.sqrt(e_pair)
    friction = math.sqrt(material.mu)
    wall_props = (min(e_wall / disk_e, 1.0), friction)
    sides = space.static_body
    if sliding_sides:
        sides = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        space.add(sides)
    # Side walls reach below the floor so that a sliding wall never ends above it.
    segments = []
    if walls & FLOOR:
        segments.append((0, space.static_body, (-_WALL_REACH, 0.0), (_WALL_REACH, 0.0)))
    if walls & LEFT:
        segments.append((1, sides, (0.0, -_WALL_REACH), (0.0, _WALL_REACH)))
    if walls & RIGHT:
        segments.append((2, sides, (width, -_WALL_REACH), (width, _WALL_REACH)))
    for k, body, a, b in segments:
        seg = pymunk.Segment(body, a, b, 0.0)
        seg.collision_type = _WALL_TYPE + k  # tells floor, left and right wall apart
        seg.elasticity, seg.friction = wall_props
        space.add(seg)
    return space, (disk_e, friction), wall_props


def add_disk(space, disk_props, x, y, vx=0.0, vy=0.0, w=0.0, d=1.0):
    """A disk of diameter ``d`` [d] (``m = d^2``, ``I = m d^2 / 8``) in ``space``.

    Returns its body.
    """
    mass = float(d) ** 2
    body = pymunk.Body(mass, pymunk.moment_for_circle(mass, 0.0, 0.5 * d))
    body.position = (float(x), float(y))
    body.velocity = (float(vx), float(vy))
    body.angular_velocity = float(w)
    shape = pymunk.Circle(body, 0.5 * d)
    shape.elasticity, shape.friction = disk_props
    space.add(body, shape)
    return body


def add_fixed_disk(space, wall_props, x, y, d=1.0):
    """A disk of diameter ``d`` [d] that does not move, counted as floor by `pymunk_contacts`."""
    shape = pymunk.Circle(space.static_body, 0.5 * d, (float(x), float(y)))
    shape.collision_type = _WALL_TYPE
    shape.elasticity, shape.friction = wall_props
    space.add(shape)


def pymunk_contacts(bodies, dt):
    """Contacts with a normal impulse in the last step of ``dt`` [sqrt(d/g)].

    Returns
    -------
    pairs : int
        Disk-disk contacts.
    wall_fx, wall_fy : (N, 3) float
        Force of floor (fixed disks included), left and right wall on each
        disk, [m g] (as `sim.measure.contact_forces` gives them).
    net_fy : (N,) float
        Vertical force on each disk, contacts and gravity, [m g].
    """
    index = {id(b): k for k, b in enumerate(bodies)}
    wall_fx = np.zeros((len(bodies), 3))
    wall_fy = np.zeros((len(bodies), 3))
    net_fy = np.array([b.mass * b.space.gravity.y for b in bodies])
    pairs = set()
    for k, body in enumerate(bodies):
        def visit(arb, k=k, body=body):
            impulse = arb.total_impulse
            if impulse.length == 0.0:
                return
            first, second = arb.shapes
            mine = first.body is body
            other = second if mine else first
            # pymunk reports the impulse on the arbiter's first shape.
            sign = 1.0 if mine else -1.0
            net_fy[k] += sign * impulse.y / dt
            if other.body.body_type != pymunk.Body.DYNAMIC:
                wall = other.collision_type - _WALL_TYPE
                wall_fx[k, wall] += sign * impulse.x / dt
                wall_fy[k, wall] += sign * impulse.y / dt
            else:
                pairs.add(frozenset((k, index[id(other.body)])))
        body.each_arbiter(visit)
    return len(pairs), wall_fx, wall_fy, net_fy
