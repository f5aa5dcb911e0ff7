"""Many replicas of one bed on a Warp device: their arrays, their protocols, their steps.

Each replica walks its own list of *legs*: the deposition (a leg with no
pulse) and then its taps, each a pulse of amplitude ``amp`` and frequency ``nu``
followed by settling, ended by mechanical equilibrium or by the leg's cap on
the steps. The device advances every replica through its legs by itself (see
`sim.replicas.kernels.control`); at the end of a leg it copies the replica's
state into one of the replica's ``ring_slots`` slots and goes on with the next
leg, or waits once its ring is full. The host reads the ring back every
``steps`` it asks for (`Replicas.collect`), which frees it.

The neighbour list on the device is full (every ``j != i`` within reach, in
increasing ``j``, each contact's shear history kept on both sides: the two
copies get bit-identical updates, since ``v_t`` is symmetric in ``i, j``); a
`sim.State` has the half list (``j > i``). `full_rows` and `half_rows` convert,
so states go in and come out as `sim.State`, checkpoint format and all.
"""

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from .. import State
from . import kernels as K

__all__ = ["ALL_WALLS", "Leg", "Replicas", "deposition_leg", "full_rows", "half_rows",
           "run_legs", "tap_leg"]

ALL_WALLS = 7
"""Floor, left and right wall: the bit mask of `sim.forces` (1, 2, 4)."""

DONE, FAILED = K.DONE, K.FAILED
ERRORS = {K.NOT_FINITE: "a non-finite position", K.OVERLAP: "an overlap above {max_overlap:g} d",
          K.OVERFLOW: "a neighbour-list overflow"}

_ROW = 5  # leg, steps, settled, steps since the contact network changed, rebuilds

GRAPH_STEPS = 50
"""Steps in one CUDA graph (200 launches): long enough that a replay's cost is the
kernels', short enough to capture in milliseconds."""


@dataclass(frozen=True)
class Leg:
    """One stretch of a replica's protocol.

    Attributes
    ----------
    amp : float
        Pulse amplitude, [d]; 0 for none (the deposition).
    nu : float
        Pulse frequency, [sqrt(g/d)].
    max_steps : int
        Cap on the leg's steps.
    """

    amp: float
    nu: float
    max_steps: int

    def __post_init__(self):
        if not (self.amp >= 0 and self.nu > 0 and self.max_steps >= 1):
            raise ValueError(f"a leg needs amp >= 0, nu > 0 and max_steps >= 1, got {self}")


def tap_leg(cfg, gamma, nu):
    """The leg of one tap of peak acceleration ``gamma`` [g] at ``nu`` [sqrt(g/d)], as
    `sim.run_tap` runs it (the same amplitude and cap, to the bit)."""
    amp = gamma / (2.0 * math.pi * nu) ** 2
    t_pulse = 0.5 / nu if amp > 0 else 0.0
    return Leg(amp, nu, int(math.ceil((t_pulse + cfg.equilibrium.max_settle_time)
                                      / cfg.integration.dt)))


def deposition_leg(cfg, y):
    """The deposition's leg from heights ``y`` [d], as `sim.deposit` runs it: free fall from
    the top row plus the time to come to rest."""
    fall = math.sqrt(2.0 * y.max()) + cfg.equilibrium.max_settle_time
    return Leg(0.0, 1.0, int(math.ceil(fall / cfg.integration.dt)))


def hold_steps(cfg):
    """The holding time of the equilibrium criterion in whole steps (as `sim.run_tap`)."""
    return int(math.ceil(cfg.equilibrium.hold_time / cfg.integration.dt))


def full_rows(nb_j, nb_n, nb_zeta, nb_touch, cap):
    """Half neighbour list (``j > i``) -> full list, rows in increasing ``j``.

    Returns
    -------
    j, n, zeta, touch : (N, cap), (N,), (N, cap), (N, cap) arrays
    """
    n_part = nb_n.size
    valid = np.arange(nb_j.shape[1])[None, :] < nb_n[:, None]
    rows = np.broadcast_to(np.arange(n_part)[:, None], nb_j.shape)[valid]
    cols = nb_j[valid].astype(np.int64)
    zeta, touch = nb_zeta[valid], nb_touch[valid]
    i = np.concatenate([rows, cols])
    j = np.concatenate([cols, rows])
    order = np.lexsort((j, i))
    i, j = i[order], j[order]
    counts = np.bincount(i, minlength=n_part)
    if counts.max(initial=0) > cap:
        raise ValueError(f"a disk has {counts.max()} neighbours, more than the row length {cap}")
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    k = np.arange(i.size) - start[i]
    out_j = np.zeros((n_part, cap), dtype=np.int32)
    out_z = np.zeros((n_part, cap))
    out_t = np.zeros((n_part, cap), dtype=np.int32)
    out_j[i, k] = j
    out_z[i, k] = np.concatenate([zeta, zeta])[order]
    out_t[i, k] = np.concatenate([touch, touch])[order]
    return out_j, counts.astype(np.int32), out_z, out_t


def half_rows(j, n, zeta, touch):
    """Full neighbour list -> the half list of `sim.State` (``j > i``, same order)."""
    n_part, cap = j.shape
    valid = (np.arange(cap)[None, :] < n[:, None]) & (j > np.arange(n_part)[:, None])
    # A stable sort moving the kept entries of each row to its front.
    order = np.argsort(~valid, axis=1, kind="stable")
    keep = np.take_along_axis(valid, order, axis=1)
    out_j = np.where(keep, np.take_along_axis(j, order, axis=1), 0).astype(np.int32)
    out_z = np.where(keep, np.take_along_axis(zeta, order, axis=1), 0.0)
    out_t = np.where(keep, np.take_along_axis(touch, order, axis=1), 0).astype(np.uint8)
    return out_j, valid.sum(axis=1).astype(np.int32), out_z, out_t


class Replicas:
    """``slots`` replicas of one bed on a Warp device, each on its own legs.

    The state is real (device arrays that the kernels update), so this is a class.

    Parameters
    ----------
    cfg : SimConfig
        The bed, contact law, time step and equilibrium criterion shared by all
        replicas (seed and protocol are each replica's, given to `load`).
    slots : int
        Replicas held at once.
    max_legs : int
        Most legs a replica may be given.
    cap : int
        Neighbour-row length (at least that of every state loaded).
    device : str
        Warp device, ``"cuda:0"`` or ``"cpu"``.
    gravity : (float, float)
        Gravity, [g].
    walls : int
        Wall bit mask (floor 1, left 2, right 4).
    hold : int, optional
        Steps the contact network must hold for equilibrium (default from
        ``cfg``); negative to run every leg to its cap.
    ring_slots : int
        Leg ends a replica can hold before the host reads them.
    n_particles : int, optional
        Disks per replica (default ``cfg.system.n_particles``; hand-placed
        scenes have their own).
    """

    def __init__(self, cfg, slots, max_legs, cap, device, gravity=(0.0, -1.0), walls=ALL_WALLS,
                 hold=None, ring_slots=4, n_particles=None):
        self.cfg, self.slots, self.max_legs, self.cap = cfg, int(slots), int(max_legs), int(cap)
        self.device, self.ring_slots = device, int(ring_slots)
        n = self.n = cfg.system.n_particles if n_particles is None else int(n_particles)
        total = self.slots * n
        self.hold = hold_steps(cfg) if hold is None else int(hold)
        self.d = [None] * self.slots
        self.mass = [None] * self.slots
        self.tag = [None] * self.slots
        self.cell_order = [None] * self.slots
        f64, i32, i64 = wp.float64, wp.int32, wp.int64

        def zeros(size, dtype):
            return wp.zeros(size, dtype=dtype, device=device)

        a = self.a = {}
        for name in ("x", "y", "vx", "vy", "w", "fx", "fy", "tq", "d", "mass", "inv_m", "inv_i",
                     "x_ref", "y_ref"):
            a[name] = zeros(total, f64)
        for name, size, dtype in (("nb_j", total * cap, i32), ("nb_n", total, i32),
                                  ("nb_zeta", total * cap, f64), ("nb_touch", total * cap, i32),
                                  ("old_j", total * cap, i32), ("old_zeta", total * cap, f64),
                                  ("old_touch", total * cap, i32),
                                  ("wall_zeta", total * 3, f64), ("wall_touch", total * 3, i32)):
            a[name] = zeros(size, dtype)
        ring = total * self.ring_slots
        for name, size, dtype in (("ring_f", ring * 10, f64), ("ring_n", ring, i32),
                                  ("ring_j", ring * cap, i32), ("ring_zeta", ring * cap, f64),
                                  ("ring_touch", ring * cap, i32),
                                  ("ring_wall_zeta", ring * 3, f64),
                                  ("ring_wall_touch", ring * 3, i32)):
            a[name] = zeros(size, dtype)
        for name in ("phase", "err", "who", "rebuild", "changed", "fast", "ended", "leg", "n_legs",
                     "n_rows"):
            a[name] = zeros(self.slots, i32)
        for name in ("step", "hold", "rebuilds"):
            a[name] = zeros(self.slots, i64)
        a["y_floor"], a["v_box"] = zeros(self.slots, f64), zeros(self.slots, f64)
        a["amps"], a["nus"] = zeros(self.slots * max_legs, f64), zeros(self.slots * max_legs, f64)
        a["caps"] = zeros(self.slots * max_legs, i64)
        a["rows"] = zeros(self.slots * self.ring_slots * _ROW, i64)
        a["phase"].fill_(DONE)  # an empty slot is a finished one
        self._commands = self._record(gravity, walls)
        self._graph = None

    def _record(self, gravity, walls):
        """The kernels' one argument, and the four launches of a step recorded once (a
        recorded launch is cheap to repeat)."""
        a, cfg = self.a, self.cfg
        m, it, eq = cfg.material, cfg.integration, cfg.equilibrium
        bed = self.bed = K.Bed()
        for name, arr in a.items():
            setattr(bed, name, arr)
        f64 = wp.float64
        bed.n, bed.cap, bed.total = self.n, self.cap, self.slots * self.n
        bed.ring_slots, bed.n_legs_max = self.ring_slots, self.max_legs
        bed.gx, bed.gy, bed.width, bed.walls = f64(gravity[0]), f64(gravity[1]), \
            f64(cfg.system.width), int(walls)
        bed.k_n, bed.gamma_n, bed.k_s = f64(m.k_n), f64(m.gamma_n), f64(m.k_s)
        bed.gamma_s, bed.mu = f64(m.gamma_s), f64(m.mu)
        bed.truncated = 1 if m.tangential == "truncated" else 0
        bed.dt, bed.skin, bed.max_overlap = f64(it.dt), f64(it.skin), f64(it.max_overlap)
        bed.trigger = f64((0.5 * it.skin) ** 2)
        bed.tol2 = f64(eq.speed_tol * eq.speed_tol)
        bed.rattler_contacts = int(eq.rattler_contacts)
        bed.rattler2 = f64(eq.rattler_speed * eq.rattler_speed)
        bed.hold_steps = wp.int64(self.hold)
        per_disk, per_bed = bed.total, self.slots
        return [wp.launch(kernel, dim, [bed], device=self.device, record_cmd=True)
                for kernel, dim in ((K.kick_drift, per_disk), (K.forces, per_disk),
                                    (K.kick, per_disk), (K.control, per_bed))]

    # -- host side ------------------------------------------------------------------------

    def _write(self, name, offset, values):
        src = wp.array(np.ascontiguousarray(values).reshape(-1), dtype=self.a[name].dtype,
                       device=self.device)
        wp.copy(self.a[name], src, dest_offset=offset, count=src.size)

    def _read(self, name, start, stop):
        start, stop = int(start), int(stop)
        src = self.a[name]
        out = wp.empty(stop - start, dtype=src.dtype, device=self.device)
        wp.copy(out, src, src_offset=start, count=stop - start)
        return out.numpy().copy()

    def _scalars(self, name):
        return self.a[name].numpy().copy()

    def _set_scalar(self, name, slot, value):
        self._write(name, slot, np.array([value]))

    def load(self, slot, state, legs):
        """Put ``state`` (a `sim.State` of this bed) into ``slot`` to walk ``legs``.

        The replica starts its first leg at step 0; the contact-network hold
        and the rebuild count go on from ``state.clock``.
        """
        n, cap, rs = self.n, self.cap, self.ring_slots
        if state.n != n:
            raise ValueError(f"the engine holds beds of {n} disks, got a state of {state.n}")
        if not 1 <= len(legs) <= self.max_legs:
            raise ValueError(f"a replica takes 1 to {self.max_legs} legs, got {len(legs)}")
        j, count, zeta, touch = full_rows(state.nb_j, state.nb_n, state.nb_zeta, state.nb_touch,
                                          cap)
        g = slot * rs * n
        f = np.stack([state.x, state.y, state.vx, state.vy, state.w, state.fx, state.fy,
                      state.tq, state.x_ref, state.y_ref], axis=1)
        self._write("ring_f", g * 10, f)
        self._write("ring_n", g, count)
        self._write("ring_j", g * cap, j)
        self._write("ring_zeta", g * cap, zeta)
        self._write("ring_touch", g * cap, touch)
        self._write("ring_wall_zeta", g * 3, state.wall_zeta)
        self._write("ring_wall_touch", g * 3, state.wall_touch.astype(np.int32))
        wp.launch(K.restore, n, [self.bed, slot], device=self.device)
        for name, values in (("d", state.d), ("mass", state.mass), ("inv_m", state.inv_m),
                             ("inv_i", state.inv_i)):
            self._write(name, slot * n, values)
        self.d[slot], self.mass[slot] = state.d.copy(), state.mass.copy()
        # The engine keeps a replica's numbering (a bed of a few hundred disks
        # fits a block's cache whatever its order): the state comes back with
        # the numbers it came in with, and a numba run continuing from it
        # renumbers as before.
        self.tag[slot], self.cell_order[slot] = state.tag.copy(), state.cell_order.copy()
        base = slot * self.max_legs
        self._write("amps", base, np.array([leg.amp for leg in legs], dtype=np.float64))
        self._write("nus", base, np.array([leg.nu for leg in legs], dtype=np.float64))
        self._write("caps", base, np.array([leg.max_steps for leg in legs], dtype=np.int64))
        for name, value in (("step", 0), ("hold", int(state.clock[1])),
                            ("rebuilds", int(state.clock[2])), ("leg", 0), ("n_legs", len(legs)),
                            ("n_rows", 0), ("err", 0), ("who", -1), ("rebuild", 0),
                            ("changed", 0), ("fast", 0), ("ended", 0), ("phase", K.RUN)):
            self._set_scalar(name, slot, value)
        wp.launch(K.prime, self.slots, [self.bed], device=self.device)

    def advance(self, steps):
        """Run ``steps`` steps of every replica (those done or waiting skip them)."""
        whole = 0
        if self.device.startswith("cuda"):
            # On a GPU, GRAPH_STEPS steps are one CUDA graph, replayed: the host queues
            # one launch per GRAPH_STEPS steps and reads nothing in between.
            if self._graph is None:
                with wp.ScopedCapture(device=self.device) as capture:
                    self._steps(GRAPH_STEPS)
                self._graph = capture.graph
            whole = steps // GRAPH_STEPS
            for _ in range(whole):
                wp.capture_launch(self._graph)
        self._steps(steps - whole * GRAPH_STEPS)
        wp.launch(K.snapshot, self.slots * self.n, [self.bed], device=self.device)

    def _steps(self, steps):
        for _ in range(steps):
            for cmd in self._commands:
                cmd.launch()

    def phases(self):
        """Each slot's phase (`sim.replicas.kernels` RUN, WAIT, DONE, FAILED)."""
        return self._scalars("phase")

    def error(self, slot):
        """``(what, leg, step, disk)`` of a failed slot: the message, the leg (its index in
        the slot's legs) and its step, the disk at fault or -1."""
        code = int(self._scalars("err")[slot])
        what = ERRORS[code].format(max_overlap=self.cfg.integration.max_overlap)
        return (what, int(self._scalars("leg")[slot]), int(self._scalars("step")[slot]),
                int(self._scalars("who")[slot]))

    def collect(self):
        """Read back every leg that ended since the last call, and free the rings.

        Returns
        -------
        dict
            slot -> list of ``(leg, steps, settled, state)``: the leg's index in
            the slot's legs, its steps, whether it reached equilibrium, and the
            `sim.State` at its end.
        """
        n, cap, rs = self.n, self.cap, self.ring_slots
        counts = self._scalars("n_rows")
        out = {}
        for slot in np.flatnonzero(counts):
            k = int(counts[slot])
            g0, g1 = slot * rs * n, (slot * rs + k) * n
            rows = self._read("rows", slot * rs * _ROW, (slot * rs + k) * _ROW).reshape(k, _ROW)
            f = self._read("ring_f", g0 * 10, g1 * 10).reshape(k, n, 10)
            count = self._read("ring_n", g0, g1).reshape(k, n)
            j = self._read("ring_j", g0 * cap, g1 * cap).reshape(k, n, cap)
            zeta = self._read("ring_zeta", g0 * cap, g1 * cap).reshape(k, n, cap)
            touch = self._read("ring_touch", g0 * cap, g1 * cap).reshape(k, n, cap)
            wz = self._read("ring_wall_zeta", g0 * 3, g1 * 3).reshape(k, n, 3)
            wt = self._read("ring_wall_touch", g0 * 3, g1 * 3).reshape(k, n, 3)
            legs = []
            for s in range(k):
                hj, hn, hz, ht = half_rows(j[s], count[s], zeta[s], touch[s])
                arrays = {name: np.ascontiguousarray(f[s, :, c]) for c, name in enumerate(
                    ("x", "y", "vx", "vy", "w", "fx", "fy", "tq", "x_ref", "y_ref"))}
                arrays.update(d=self.d[slot].copy(), mass=self.mass[slot].copy(),
                              tag=self.tag[slot].copy(),
                              cell_order=self.cell_order[slot].copy(), nb_j=hj,
                              nb_n=hn, nb_zeta=hz, nb_touch=ht, wall_zeta=wz[s].copy(),
                              wall_touch=wt[s].astype(np.uint8),
                              clock=np.array([rows[s, 1], rows[s, 3], rows[s, 4]], dtype=np.int64))
                legs.append((int(rows[s, 0]), int(rows[s, 1]), bool(rows[s, 2]), State(arrays)))
            out[int(slot)] = legs
        if out:
            counts[:] = 0
            phase = self._scalars("phase")
            phase[phase == K.WAIT] = K.RUN
            self._write("n_rows", 0, counts)
            self._write("ended", 0, counts)
            self._write("phase", 0, phase)
        return out

    def free(self, slot):
        """Mark ``slot`` empty (its replica is finished with or given up)."""
        self._set_scalar("phase", slot, DONE)


def run_legs(states, cfg, legs, device="cpu", gravity=(0.0, -1.0), walls=ALL_WALLS, hold=None,
             steps=2000, ring_slots=4):
    """Walk each state through its legs on the device, all at once; for tests and scripts.

    Parameters
    ----------
    states : list of sim.State
        The replicas' starting states (not modified).
    cfg : SimConfig
        Shared bed, law and criterion.
    legs : list of list of Leg
        Each replica's legs.
    device, gravity, walls, hold, ring_slots
        As `Replicas`.
    steps : int
        Steps between reads of the results.

    Returns
    -------
    list of list of (int, bool, sim.State)
        Per replica, per leg: steps, settled, state at its end.

    Raises
    ------
    RuntimeError
        A replica broke down (the message names it, its leg, step and disk).
    """
    cap = max(s.nb_j.shape[1] for s in states)
    eng = Replicas(cfg, len(states), max(len(x) for x in legs), cap, device, gravity=gravity,
                   walls=walls, hold=hold, ring_slots=ring_slots, n_particles=states[0].n)
    for slot, (state, own) in enumerate(zip(states, legs)):
        eng.load(slot, state, own)
    out = [[] for _ in states]
    while True:
        eng.advance(steps)
        for slot, ended in eng.collect().items():
            out[slot].extend((steps_, settled, state) for _, steps_, settled, state in ended)
        phase = eng.phases()
        for slot in np.flatnonzero(phase == FAILED):
            what, leg, step, who = eng.error(slot)
            raise RuntimeError(f"replica {slot}, leg {leg}, step {step}, particle {who}: {what}")
        if np.all(phase == DONE):
            return out
