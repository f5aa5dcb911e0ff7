"""The dynamical state of a run: disks, neighbour list, contact history, clock.

The state is real and mutable, so it is a class; the compiled kernels work on
its arrays in place. A checkpoint is the state's persistent arrays in one
``.npz``: restoring it and continuing gives bit-identical results to never
having stopped.
"""

import os
import numpy as np

from acquisition import atomic_path

from ._bundles import Contacts, Particles
from ._neighbours import max_neighbours, rebuild

__all__ = ["State"]

# Arrays that define the state; the rest is scratch a rebuild overwrites.
_PERSISTENT = ("x", "y", "vx", "vy", "w", "fx", "fy", "tq", "d", "mass",
               "nb_j", "nb_n", "nb_zeta", "nb_touch", "wall_zeta", "wall_touch",
               "x_ref", "y_ref", "clock", "tag", "cell_order")


class State:
    """Disks in the box and everything needed to continue integrating them.

    Attributes
    ----------
    x, y : (N,) float
        Centres, [d]; the floor at rest is ``y = 0``, the walls ``x = 0, width``.
    vx, vy : (N,) float
        Velocities, [sqrt(g d)].
    w : (N,) float
        Angular velocities (counter-clockwise positive), [sqrt(g/d)].
    fx, fy, tq : (N,) float
        Forces [m g] and torques [m g d] of the last force evaluation.
    d, mass : (N,) float
        Diameters [d] and masses [m] (mass goes with area: ``(d / d_mean)^2``).
    nb_j, nb_n, nb_zeta, nb_touch
        Neighbour list with each contact's shear history [d] and flag.
    wall_zeta, wall_touch : (N, 3)
        The same for contacts with floor, left and right wall.
    clock : (3,) int64
        Step in the current tap, steps since the contact network changed,
        neighbour-list rebuilds.
    tag : (N,) int64
        Each disk's number when the state was made. A state made with
        ``cell_order`` renumbers its disks in cell order at every
        neighbour-list rebuild (memory locality for the force loop), so
        ``x[k]`` is disk ``tag[k]``; ``in_creation_order`` undoes it.
    cell_order : () bool
        Whether rebuilds renumber the disks.
    """

    def __init__(self, arrays):
        n = arrays["x"].size
        # States saved before disks were renumbered have neither: they kept their order.
        arrays = {"tag": np.arange(n, dtype=np.int64), "cell_order": np.array(False), **arrays}
        for name in _PERSISTENT:
            setattr(self, name, arrays[name])
        n, cap = self.nb_j.shape
        self.inv_m = 1.0 / self.mass
        self.inv_i = 8.0 / (self.mass * self.d ** 2)  # I = m d^2 / 8 for a uniform disk
        self.old_j = np.empty_like(self.nb_j)
        self.old_n = np.empty_like(self.nb_n)
        self.old_zeta = np.empty_like(self.nb_zeta)
        self.old_touch = np.empty_like(self.nb_touch)
        self.wall_f = np.empty((n, 3, 3))
        self.wall_hit = np.empty(n, dtype=np.uint8)
        self.wall_any = self.wall_touch.any(axis=1).astype(np.uint8)

    @classmethod
    def new(cls, x, y, d, mass, width, skin, max_overlap, vx=None, vy=None, cell_order=False):
        """A state at positions ``x, y`` [d] with diameters ``d`` [d], masses ``mass`` [m];
        with ``cell_order`` its disks are renumbered in cell order at every rebuild
        (see `tag`), else they keep the numbers given here."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        n = x.size
        zeros = np.zeros(n)
        cap = max_neighbours(float(d.min()), float(d.max()), skin, max_overlap)
        arrays = {
            "x": x.copy(), "y": np.array(y, dtype=np.float64),
            "vx": zeros.copy() if vx is None else np.array(vx, dtype=np.float64),
            "vy": zeros.copy() if vy is None else np.array(vy, dtype=np.float64),
            "w": zeros.copy(), "fx": zeros.copy(), "fy": zeros.copy(), "tq": zeros.copy(),
            "d": np.array(d, dtype=np.float64), "mass": np.array(mass, dtype=np.float64),
            "nb_j": np.zeros((n, cap), dtype=np.int32), "nb_n": np.zeros(n, dtype=np.int32),
            "nb_zeta": np.zeros((n, cap)), "nb_touch": np.zeros((n, cap), dtype=np.uint8),
            "wall_zeta": np.zeros((n, 3)), "wall_touch": np.zeros((n, 3), dtype=np.uint8),
            "x_ref": zeros.copy(), "y_ref": zeros.copy(), "clock": np.zeros(3, dtype=np.int64),
            "tag": np.arange(n, dtype=np.int64), "cell_order": np.array(bool(cell_order)),
        }
        state = cls(arrays)
        state.rebuild(width, skin)
        return state

    @property
    def n(self):
        """Number of disks."""
        return self.x.size

    def particles(self):
        """The disks' arrays as the kernels take them (`sim._bundles.Particles`), shared."""
        return Particles(*(getattr(self, name) for name in Particles._fields))

    def contacts(self):
        """The neighbour list and contact history as the kernels take them
        (`sim._bundles.Contacts`), shared."""
        return Contacts(*(getattr(self, name) for name in Contacts._fields))

    def rebuild(self, width, skin):
        """Rebuild the neighbour list now (the kernels also do it when needed)."""
        if not rebuild(self.particles(), self.contacts(), float(width), float(skin),
                       bool(self.cell_order)):
            raise RuntimeError("neighbour list overflow: more disks within reach than "
                               "geometrically possible; the state is broken")

    def in_creation_order(self, values):
        """``values`` (one entry or row per disk, as ``x``) reordered by `tag`."""
        out = np.empty_like(values)
        out[self.tag] = values
        return out

    def arrays(self):
        """The persistent arrays, by name."""
        return {name: getattr(self, name) for name in _PERSISTENT}

    def save(self, path, **extra):
        """Write the state (and ``extra`` arrays) atomically to ``path`` (.npz)."""
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **self.arrays(), **extra)
            fh.flush()
            os.fsync(fh.fileno())

    @classmethod
    def load(cls, path):
        """Read a state written by `save`; returns ``(state, extra)``."""
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k].copy() for k in data.files}
        extra = {k: v for k, v in arrays.items() if k not in _PERSISTENT}
        return cls(arrays), extra
