"""Warp kernels of the batched engine: one step of every replica, in five launches.

Index conventions. ``R`` replicas of ``N`` disks share every array; disk ``i``
of replica ``r`` is particle ``p = r N + i`` of ``P = R N``. Per-particle
arrays are flat ``(P,)``; the neighbour list is k-major, ``nb[k P + p]``, so
that the threads of a warp, consecutive particles, read consecutive words.
The snapshot ring (what the host reads back) is per replica and per slot,
``ring[((r B + s) N + i) cap + k]``, so that one slot of one replica is one
contiguous block.

The physics is `sim.contact`'s law and `sim._forces`'s geometry, written again
in Warp's Python dialect (a kernel cannot call numba), with the same
floating-point expressions in the same order, so that both engines agree to
rounding. Every literal is a float64 constant: Warp types a bare ``0.5`` as
float32.

One step, as `sim._verlet.advance` does it, is four launches: `kick_drift`
(half kick, drift, skin criterion), `forces` (the disk's own neighbour row
rebuilt where its replica's skin was crossed, then gravity, walls and pairs),
`kick` (second half kick, speed criterion) and `control` (per replica: clock,
contact-network hold, equilibrium or cap, next leg of the protocol, the box's
motion for the next step). The state of a replica whose leg just ended is
copied to its ring slot at the start of the next `kick_drift`, or by
`snapshot` after a batch's last step.

Designed for a GPU: a thread per disk, every replica in the same launches, a
block's threads in one replica (so the branches on a replica's phase agree),
no atomics (a flag raised by many threads is written with the same value by
all), and the k-major neighbour list. The neighbour rebuild scans the
replica's N disks instead of a cell list: at N = 512 a rebuild costs 512
distance checks a disk every ~100 or more steps (the skin is 0.3 d), a few a
disk-step, below the pair forces; a cell list would pay only for much larger
beds. A disk-step moves ~0.5 kB through memory (its state, its neighbour
row with histories, its walls; the neighbours' states come from cache), so
an H100's ~3 TB/s bounds the engine near 5e9 disk-steps/s with thousands of
replicas; with few replicas the four launches a step (~10 us in a CUDA
graph) bound it instead.
"""

import math

import warp as wp

# Replica phases.
RUN, WAIT, DONE, FAILED = 0, 1, 2, 3
# Errors, with the codes of `sim._verlet`.
NOT_FINITE, OVERLAP, OVERFLOW = 2, 3, 4
# The speed criterion is looked at every this many steps, as in `sim._verlet`.
SPEED_CHECK_EVERY = 16

ZERO = wp.constant(wp.float64(0.0))
ONE = wp.constant(wp.float64(1.0))
HALF = wp.constant(wp.float64(0.5))
TWO = wp.constant(wp.float64(2.0))
PI = wp.constant(wp.float64(math.pi))
CHECK = wp.constant(wp.int64(SPEED_CHECK_EVERY))

f64 = wp.float64
i32 = wp.int32
i64 = wp.int64
A64 = wp.array(dtype=wp.float64)
A32 = wp.array(dtype=wp.int32)
AI64 = wp.array(dtype=wp.int64)


@wp.func
def contact_force(xi: f64, v_n: f64, v_t: f64, zeta: f64, dt: f64, k_n: f64, gamma_n: f64,
                  k_s: f64, gamma_s: f64, mu: f64, truncated: i32):
    """`sim.contact.contact_force`: (f_n, f_t, updated zeta)."""
    f_n = k_n * xi - gamma_n * v_n
    z = zeta + v_t * dt
    f_s = -k_s * z - gamma_s * v_t
    f_max = mu * wp.abs(f_n)
    f_t = f_s
    if truncated != 0:
        if wp.abs(f_s) > f_max:
            f_t = f_max
            if f_s < ZERO:
                f_t = -f_max
            z = -(f_t + gamma_s * v_t) / k_s
    else:
        sign = ZERO
        if z > ZERO:
            sign = ONE
        elif z < ZERO:
            sign = -ONE
        f_t = -wp.min(f_max, wp.abs(f_s)) * sign
    return f_n, f_t, z


@wp.func
def box_motion(t: f64, amp: f64, nu: f64):
    """`sim._verlet.box_motion`: height and velocity of the box at ``t`` into a leg."""
    y = ZERO
    v = ZERO
    if amp > ZERO and t >= ZERO and t <= HALF / nu:
        omega = TWO * PI * nu
        y = amp * wp.sin(omega * t)
        v = amp * omega * wp.cos(omega * t)
    return y, v


@wp.struct
class Bed:
    """Every array and parameter of the replicas, passed to each kernel as one argument
    (one argument is cheaper to launch than fifty, which matters on the CPU device)."""

    n: i32
    cap: i32
    total: i32
    ring_slots: i32
    n_legs_max: i32
    x: A64
    y: A64
    vx: A64
    vy: A64
    w: A64
    fx: A64
    fy: A64
    tq: A64
    d: A64
    mass: A64
    inv_m: A64
    inv_i: A64
    x_ref: A64
    y_ref: A64
    nb_j: A32
    nb_n: A32
    nb_zeta: A64
    nb_touch: A32
    old_j: A32
    old_zeta: A64
    old_touch: A32
    wall_zeta: A64
    wall_touch: A32
    ring_f: A64
    ring_n: A32
    ring_j: A32
    ring_zeta: A64
    ring_touch: A32
    ring_wall_zeta: A64
    ring_wall_touch: A32
    phase: A32
    err: A32
    who: A32
    rebuild: A32
    changed: A32
    fast: A32
    ended: A32
    leg: A32
    n_legs: A32
    n_rows: A32
    step: AI64
    hold: AI64
    rebuilds: AI64
    y_floor: A64
    v_box: A64
    amps: A64
    nus: A64
    caps: AI64
    rows: AI64
    gx: f64
    gy: f64
    width: f64
    walls: i32
    k_n: f64
    gamma_n: f64
    k_s: f64
    gamma_s: f64
    mu: f64
    truncated: i32
    dt: f64
    skin: f64
    trigger: f64
    max_overlap: f64
    tol2: f64
    rattler_contacts: i32
    rattler2: f64
    hold_steps: i64


@wp.func
def copy_to_ring(b: Bed, p: i32, r: i32):
    """Particle p's part of its replica's state into the ring slot of the leg that ended."""
    i = p - r * b.n
    g = (r * b.ring_slots + b.n_rows[r] - 1) * b.n + i
    o = g * 10
    b.ring_f[o] = b.x[p]
    b.ring_f[o + 1] = b.y[p]
    b.ring_f[o + 2] = b.vx[p]
    b.ring_f[o + 3] = b.vy[p]
    b.ring_f[o + 4] = b.w[p]
    b.ring_f[o + 5] = b.fx[p]
    b.ring_f[o + 6] = b.fy[p]
    b.ring_f[o + 7] = b.tq[p]
    b.ring_f[o + 8] = b.x_ref[p]
    b.ring_f[o + 9] = b.y_ref[p]
    m = b.nb_n[p]
    b.ring_n[g] = m
    for k in range(m):
        b.ring_j[g * b.cap + k] = b.nb_j[k * b.total + p]
        b.ring_zeta[g * b.cap + k] = b.nb_zeta[k * b.total + p]
        b.ring_touch[g * b.cap + k] = b.nb_touch[k * b.total + p]
    for k in range(3):
        b.ring_wall_zeta[g * 3 + k] = b.wall_zeta[p * 3 + k]
        b.ring_wall_touch[g * 3 + k] = b.wall_touch[p * 3 + k]


@wp.func
def half_kick(b: Bed, p: i32):
    """Half a step of velocity Verlet's kick with the last forces, as `sim._verlet`."""
    half = HALF * b.dt
    b.vx[p] = b.vx[p] + half * b.fx[p] * b.inv_m[p]
    b.vy[p] = b.vy[p] + half * b.fy[p] * b.inv_m[p]
    b.w[p] = b.w[p] + half * b.tq[p] * b.inv_i[p]


@wp.kernel
def kick_drift(b: Bed):
    p = wp.tid()
    r = p // b.n
    # The state at the end of the last step's leg, if one ended, goes to the ring
    # before this step moves it; every value copied is this thread's own.
    if b.ended[r] != 0:
        copy_to_ring(b, p, r)
    if b.phase[r] != RUN:
        return
    half_kick(b, p)
    b.x[p] = b.x[p] + b.dt * b.vx[p]
    b.y[p] = b.y[p] + b.dt * b.vy[p]
    if not (wp.isfinite(b.x[p]) and wp.isfinite(b.y[p])):
        b.err[r] = NOT_FINITE
        b.who[r] = p - r * b.n
    ddx = b.x[p] - b.x_ref[p]
    ddy = b.y[p] - b.y_ref[p]
    if ddx * ddx + ddy * ddy > b.trigger:
        b.rebuild[r] = 1


@wp.kernel
def snapshot(b: Bed):
    # The ring copy of `kick_drift` alone: after the last step of a batch, so the
    # host reads the legs that ended in it.
    p = wp.tid()
    r = p // b.n
    if b.ended[r] != 0:
        copy_to_ring(b, p, r)


@wp.func
def wall_forces(b: Bed, p: i32, r: i32, x: f64, y: f64, vx: f64, vy: f64, w: f64, d: f64):
    """Force and torque of the walls on disk p, updating their history (`sim._forces`).

    Returns ``(fx, fy, torque, bad)``, ``bad`` true for an overlap beyond ``max_overlap``.
    """
    half_d = HALF * d
    y_floor = b.y_floor[r]
    v_box = b.v_box[r]
    sx = f64(0.0)
    sy = f64(0.0)
    st = f64(0.0)
    bad = bool(False)
    for k in range(3):
        if (b.walls & (1 << k)) != 0 and not bad:
            xi = half_d - (y - y_floor)
            nx = ZERO
            ny = ONE
            v_n = vy - v_box
            v_t = vx + half_d * w
            if k == 1:
                xi = half_d - x
                nx = ONE
                ny = ZERO
                v_n = vx
                v_t = -(vy - v_box) + half_d * w
            elif k == 2:
                xi = half_d - (b.width - x)
                nx = -ONE
                ny = ZERO
                v_n = -vx
                v_t = (vy - v_box) + half_d * w
            q = p * 3 + k
            if xi <= ZERO:
                if b.wall_touch[q] != 0:
                    b.wall_touch[q] = 0
                    b.wall_zeta[q] = ZERO
                    b.changed[r] = 1
            elif xi > b.max_overlap * d:
                bad = True
            else:
                f_n, f_t, z = contact_force(xi, v_n, v_t, b.wall_zeta[q], b.dt, b.k_n,
                                            b.gamma_n, b.k_s, b.gamma_s, b.mu, b.truncated)
                b.wall_zeta[q] = z
                if b.wall_touch[q] == 0:
                    b.wall_touch[q] = 1
                    b.changed[r] = 1
                sx = sx + (f_n * nx + f_t * ny)
                sy = sy + (f_n * ny - f_t * nx)
                st = st + half_d * f_t
    return sx, sy, st, bad


@wp.func
def rebuild_row(b: Bed, p: i32, r: i32):
    """Rebuild row p of the neighbour list; False if it overflowed.

    Only this thread touches row p, and no position changes in this launch: the
    row is a scan of the replica's disks in increasing index (so a row's order,
    and the force sums, depend only on positions), each contact's history
    carried over by a merge with the old row, sorted the same way.
    """
    n = b.n
    total = b.total
    i = p - r * n
    base = r * n
    m = b.nb_n[p]
    for k in range(m):
        b.old_j[k * total + p] = b.nb_j[k * total + p]
        b.old_zeta[k * total + p] = b.nb_zeta[k * total + p]
        b.old_touch[k * total + p] = b.nb_touch[k * total + p]
    count = int(0)
    kk = int(0)
    ok = bool(True)
    for j in range(n):
        if j != i and ok:
            q = base + j
            reach = HALF * (b.d[p] + b.d[q]) + b.skin
            dx = b.x[p] - b.x[q]
            dy = b.y[p] - b.y[q]
            if dx * dx + dy * dy < reach * reach:
                if count == b.cap:
                    ok = False
                else:
                    while kk < m and b.old_j[kk * total + p] < j:
                        kk += 1
                    z = f64(0.0)
                    t = int(0)
                    if kk < m and b.old_j[kk * total + p] == j:
                        z = b.old_zeta[kk * total + p]
                        t = b.old_touch[kk * total + p]
                    b.nb_j[count * total + p] = j
                    b.nb_zeta[count * total + p] = z
                    b.nb_touch[count * total + p] = t
                    count += 1
    b.nb_n[p] = count
    b.x_ref[p] = b.x[p]
    b.y_ref[p] = b.y[p]
    return ok


@wp.kernel
def forces(b: Bed):
    p = wp.tid()
    r = p // b.n
    if b.phase[r] != RUN or b.err[r] != 0:
        return
    if b.rebuild[r] != 0:
        if not rebuild_row(b, p, r):
            b.err[r] = OVERFLOW
            return
    total = b.total
    i = p - r * b.n
    base = r * b.n
    xi_ = b.x[p]
    yi_ = b.y[p]
    vxi = b.vx[p]
    vyi = b.vy[p]
    wi = b.w[p]
    di = b.d[p]
    sfx = b.mass[p] * b.gx
    sfy = b.mass[p] * b.gy
    stq = f64(0.0)
    # The order of the sums is the numba core's for the disks before i (their
    # rows come first there) and for the walls: gravity, j < i, walls, j > i.
    walls_done = bool(False)
    for k in range(b.nb_n[p] + 1):
        j = b.n
        if k < b.nb_n[p]:
            j = b.nb_j[k * total + p]
        if j > i and not walls_done:
            wfx, wfy, wtq, bad = wall_forces(b, p, r, xi_, yi_, vxi, vyi, wi, di)
            if bad:
                b.err[r] = OVERLAP
                b.who[r] = i
                return
            sfx = sfx + wfx
            sfy = sfy + wfy
            stq = stq + wtq
            walls_done = True
        if j < b.n:
            q = base + j
            dx = xi_ - b.x[q]
            dy = yi_ - b.y[q]
            r2 = dx * dx + dy * dy
            dij = HALF * (di + b.d[q])
            e = k * total + p
            if r2 < dij * dij:
                rr = wp.sqrt(r2)
                xi = dij - rr
                if xi > b.max_overlap * dij:
                    b.err[r] = OVERLAP
                    b.who[r] = i
                    return
                inv_r = ONE / rr
                nx = dx * inv_r
                ny = dy * inv_r
                dvx = vxi - b.vx[q]
                dvy = vyi - b.vy[q]
                v_n = dvx * nx + dvy * ny
                v_t = dvx * ny - dvy * nx + HALF * (di * wi + b.d[q] * b.w[q])
                f_n, f_t, z = contact_force(xi, v_n, v_t, b.nb_zeta[e], b.dt, b.k_n,
                                            b.gamma_n, b.k_s, b.gamma_s, b.mu, b.truncated)
                b.nb_zeta[e] = z
                if b.nb_touch[e] == 0:
                    b.nb_touch[e] = 1
                    b.changed[r] = 1
                sfx = sfx + (f_n * nx + f_t * ny)
                sfy = sfy + (f_n * ny - f_t * nx)
                stq = stq + HALF * di * f_t
            elif b.nb_touch[e] != 0:
                b.nb_touch[e] = 0
                b.nb_zeta[e] = ZERO
                b.changed[r] = 1
    b.fx[p] = sfx
    b.fy[p] = sfy
    b.tq[p] = stq


@wp.func
def contact_count(b: Bed, p: i32):
    """Disk p's contacts, walls included (its row lists every neighbour)."""
    count = i32(0)
    for k in range(b.nb_n[p]):
        if b.nb_touch[k * b.total + p] != 0:
            count = count + 1
    for k in range(3):
        if b.wall_touch[p * 3 + k] != 0:
            count = count + 1
    return count


@wp.kernel
def kick(b: Bed):
    p = wp.tid()
    r = p // b.n
    if b.phase[r] != RUN or b.err[r] != 0:
        return
    half_kick(b, p)
    v2 = b.vx[p] * b.vx[p] + b.vy[p] * b.vy[p]
    # As `sim._verlet`: a rattler (fewer than rattler_contacts contacts) need only be
    # slower than the rattler speed.
    if v2 >= b.tol2:
        if (b.rattler_contacts == 0 or v2 >= b.rattler2
                or contact_count(b, p) >= b.rattler_contacts):
            b.fast[r] = 1


@wp.func
def prime_box(b: Bed, r: i32):
    """The box's height and velocity for the replica's next step, as `advance` takes them:
    the height at the step's end, the velocity at its middle."""
    c = r * b.n_legs_max + b.leg[r]
    t = f64(b.step[r] + i64(1)) * b.dt
    yb, v0 = box_motion(t, b.amps[c], b.nus[c])
    y1, vb = box_motion(t - HALF * b.dt, b.amps[c], b.nus[c])
    b.y_floor[r] = yb
    b.v_box[r] = vb


@wp.kernel
def prime(b: Bed):
    prime_box(b, wp.tid())


@wp.kernel
def control(b: Bed):
    r = wp.tid()
    b.ended[r] = 0
    if b.phase[r] != RUN:
        return
    b.step[r] = b.step[r] + i64(1)
    if b.err[r] != 0:
        b.phase[r] = FAILED
        return
    if b.rebuild[r] != 0:
        b.rebuilds[r] = b.rebuilds[r] + i64(1)
    if b.changed[r] != 0:
        b.hold[r] = i64(0)
    else:
        b.hold[r] = b.hold[r] + i64(1)
    c = r * b.n_legs_max + b.leg[r]
    t = f64(b.step[r]) * b.dt
    t_end = ZERO
    if b.amps[c] > ZERO:
        t_end = HALF / b.nus[c]
    settled = (b.hold_steps >= i64(0) and t > t_end and b.hold[r] >= b.hold_steps
               and b.step[r] % CHECK == i64(0) and b.fast[r] == 0)
    b.rebuild[r] = 0
    b.changed[r] = 0
    b.fast[r] = 0
    if settled or b.step[r] >= b.caps[c]:
        s = b.n_rows[r]
        o = (r * b.ring_slots + s) * 5
        b.rows[o] = i64(b.leg[r])
        b.rows[o + 1] = b.step[r]
        b.rows[o + 2] = i64(0)
        if settled:
            b.rows[o + 2] = i64(1)
        b.rows[o + 3] = b.hold[r]
        b.rows[o + 4] = b.rebuilds[r]
        b.ended[r] = 1
        b.n_rows[r] = s + 1
        b.leg[r] = b.leg[r] + 1
        if b.leg[r] >= b.n_legs[r]:
            b.phase[r] = DONE
        else:
            b.step[r] = i64(0)
            if s + 1 >= b.ring_slots:
                b.phase[r] = WAIT
    prime_box(b, r)


@wp.kernel
def restore(b: Bed, slot: i32):
    # The inverse of `copy_to_ring` for ring slot 0 of replica ``slot``: how a
    # state the host wrote into the ring enters the live arrays.
    i = wp.tid()
    total = b.total
    p = slot * b.n + i
    g = (slot * b.ring_slots) * b.n + i
    o = g * 10
    b.x[p] = b.ring_f[o]
    b.y[p] = b.ring_f[o + 1]
    b.vx[p] = b.ring_f[o + 2]
    b.vy[p] = b.ring_f[o + 3]
    b.w[p] = b.ring_f[o + 4]
    b.fx[p] = b.ring_f[o + 5]
    b.fy[p] = b.ring_f[o + 6]
    b.tq[p] = b.ring_f[o + 7]
    b.x_ref[p] = b.ring_f[o + 8]
    b.y_ref[p] = b.ring_f[o + 9]
    m = b.ring_n[g]
    b.nb_n[p] = m
    for k in range(m):
        b.nb_j[k * total + p] = b.ring_j[g * b.cap + k]
        b.nb_zeta[k * total + p] = b.ring_zeta[g * b.cap + k]
        b.nb_touch[k * total + p] = b.ring_touch[g * b.cap + k]
    for k in range(3):
        b.wall_zeta[p * 3 + k] = b.ring_wall_zeta[g * 3 + k]
        b.wall_touch[p * 3 + k] = b.ring_wall_touch[g * 3 + k]
