"""What is measured on a bed at mechanical equilibrium.

- ``phi``: packing fraction in a window centred on the packing's centre of
  mass, 90% of the bed height tall, 1.5 d in from each side wall (paper,
  Sec. 2), with the exact disk-rectangle areas of `acquisition.geometry`;
  the bed height ``H`` is the top of the highest disk above the floor, and
  the window spans ``y_cm +- 0.45 H``.
- ``V = sum of disk areas / phi`` (``N pi (d/2)^2 / phi`` for equal disks).
- ``Sigma_ab = sum over disk-disk contacts of r_ij^a f_ij^b``, the force
  moment tensor, with ``r_ij = r_i - r_j`` and ``f_ij`` the force on i by j;
  all four components, not symmetrised, [m g d]; ``sigma = Sigma / V`` the
  stress, [m g / d].
- contact counts, mean coordination ``z = 2 n_contacts / N`` (disk-disk
  contacts only, rattlers included), kinetic energy, and the total force each
  wall exerts on the bed.
"""

import math

import numpy as np

from acquisition import window_packing_fraction

from . import _bundles
from ._forces import ALL_WALLS, compute_forces

__all__ = ["WINDOW_SIDE_MARGIN", "WINDOW_HEIGHT_FRACTION", "contact_forces", "measure",
           "phi_window"]

WINDOW_SIDE_MARGIN = 1.5
"""Distance of the window from each side wall, [d] (paper)."""

WINDOW_HEIGHT_FRACTION = 0.9
"""Fraction of the bed height the window covers (paper)."""


def phi_window(x, y, d, width, y_floor=0.0):
    """The paper's measuring window ``(xmin, xmax, ymin, ymax)``, [d]."""
    height = float(np.max(y + 0.5 * d) - y_floor)
    y_cm = float(np.average(y, weights=d ** 2))
    half = 0.5 * WINDOW_HEIGHT_FRACTION * height
    return WINDOW_SIDE_MARGIN, width - WINDOW_SIDE_MARGIN, y_cm - half, y_cm + half


def contact_forces(state, cfg, walls=ALL_WALLS, gravity=(0.0, -1.0)):
    """Every contact of the current state and its force, box at rest.

    The forces are evaluated at the current positions and velocities, with
    the shear history as it stands (not advanced).

    Returns
    -------
    dict
        ``i, j`` (M,) int: disk-disk contacts; ``fx, fy`` (M,) float: force on
        i by j, [m g]; ``wall_fx, wall_fy`` (N, 3): force of floor, left and
        right wall on each disk, [m g]; ``net_fx, net_fy`` (N,): total force on
        each disk including gravity, [m g].
    """
    n, cap = state.nb_j.shape
    rec = _bundles.record(n, cap)
    p = state.particles()._replace(fx=state.mass * float(gravity[0]),
                                   fy=state.mass * float(gravity[1]), tq=np.zeros(n))
    # Work on copies of the history (and dt = 0) so that evaluating cannot disturb the run.
    c = state.contacts()
    c = c._replace(nb_zeta=c.nb_zeta.copy(), nb_touch=c.nb_touch.copy(),
                   wall_zeta=c.wall_zeta.copy(), wall_touch=c.wall_touch.copy(),
                   wall_any=c.wall_any.copy())
    step = _bundles.stepping(cfg.integration)._replace(dt=0.0, max_overlap=1.0)
    compute_forces(p, c, _bundles.law(cfg.material),
                   _bundles.box(cfg.system.width, walls, gravity), step, 0.0, 0.0, rec)
    fx, fy = p.fx, p.fy
    pair_fx, pair_fy, wall_fx, wall_fy = rec
    rows = np.repeat(np.arange(n), cap).reshape(n, cap)
    valid = np.arange(cap)[None, :] < state.nb_n[:, None]
    j = np.where(valid, state.nb_j, 0)
    dx = state.x[:, None] - state.x[j]
    dy = state.y[:, None] - state.y[j]
    reach = 0.5 * (state.d[:, None] + state.d[j])
    touching = valid & (dx * dx + dy * dy < reach * reach)
    return {"i": rows[touching], "j": j[touching], "fx": pair_fx[touching],
            "fy": pair_fy[touching], "wall_fx": wall_fx, "wall_fy": wall_fy,
            "net_fx": fx, "net_fy": fy}


def measure(state, cfg):
    """The per-tap measurements of a bed at rest (box at ``y = 0``).

    Returns
    -------
    dict
        ``phi``, ``Sigma_xx, Sigma_xy, Sigma_yx, Sigma_yy`` [m g d],
        ``sigma_*`` [m g / d], ``volume`` [d^2], ``n_contacts``,
        ``n_wall_contacts``, ``z``, ``kinetic_energy`` [m g d], ``height``
        [d], ``floor_fy``, ``left_fx``, ``left_fy``, ``right_fx``, ``right_fy``
        (force of each wall on the bed, [m g]), ``max_speed`` [sqrt(g d)].
    """
    x, y, d = state.x, state.y, state.d
    width = cfg.system.width
    xmin, xmax, ymin, ymax = phi_window(x, y, d, width)
    # A box narrower than twice the wall margin has no window: phi is undefined there.
    phi = (window_packing_fraction(x, y, 0.5 * d, xmin, xmax, ymin, ymax)
           if xmax > xmin and ymax > ymin else math.nan)
    c = contact_forces(state, cfg)
    rx = x[c["i"]] - x[c["j"]]
    ry = y[c["i"]] - y[c["j"]]
    sigma_big = {"Sigma_xx": float(np.sum(rx * c["fx"])), "Sigma_xy": float(np.sum(rx * c["fy"])),
                 "Sigma_yx": float(np.sum(ry * c["fx"])), "Sigma_yy": float(np.sum(ry * c["fy"]))}
    volume = float(np.sum(math.pi * 0.25 * d ** 2) / phi) if phi > 0 else math.nan
    out = {"phi": phi, **sigma_big}
    for key, value in sigma_big.items():
        out["s" + key[1:]] = value / volume
    wall_fx, wall_fy = c["wall_fx"], c["wall_fy"]
    n_contacts = int(c["i"].size)
    out.update({
        "volume": volume,
        "n_contacts": n_contacts,
        "n_wall_contacts": int(np.count_nonzero(np.hypot(wall_fx, wall_fy) > 0)),
        "z": 2.0 * n_contacts / state.n,
        "kinetic_energy": float(0.5 * np.sum(state.mass * (state.vx ** 2 + state.vy ** 2))
                                + 0.5 * np.sum(state.mass * d ** 2 / 8.0 * state.w ** 2)),
        "height": float(np.max(y + 0.5 * d)),
        "floor_fy": float(wall_fy[:, 0].sum()),
        "left_fx": float(wall_fx[:, 1].sum()), "left_fy": float(wall_fy[:, 1].sum()),
        "right_fx": float(wall_fx[:, 2].sum()), "right_fy": float(wall_fy[:, 2].sum()),
        "max_speed": float(np.sqrt(np.max(state.vx ** 2 + state.vy ** 2))),
    })
    return out
