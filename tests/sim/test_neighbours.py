"""The neighbour list's renumbering of disks in cell order keeps every contact as it was."""

import numpy as np

from sim import SimConfig, State, System, deposit
from sim.measure import contact_forces
from sim.tap import integrate


def _forces_by_tag(state, cfg):
    # Each contact's force on the disk of lower tag, keyed by the pair of tags.
    c = contact_forces(state, cfg)
    out = {}
    for i, j, fx, fy in zip(state.tag[c["i"]], state.tag[c["j"]], c["fx"], c["fy"]):
        out[(i, j) if i < j else (j, i)] = (fx, fy) if i < j else (-fx, -fy)
    return out, state.in_creation_order(c["wall_fx"]), state.in_creation_order(c["wall_fy"])


def test_renumbering_keeps_each_contacts_history():
    cfg = SimConfig(seed=3, system=System(n_particles=60, width=6.39)).replace(
        equilibrium={"max_settle_time": 2.0})
    bed, _ = deposit(cfg)
    # The same packing numbered at random, kept in that order while it settles
    # under gravity: contacts form and slide, so their shear histories are not 0.
    order = np.random.default_rng(5).permutation(bed.n)
    state = State.new(bed.x[order], bed.y[order], bed.d[order], bed.mass[order],
                      cfg.system.width, cfg.integration.skin, cfg.integration.max_overlap,
                      vx=bed.vx[order], vy=bed.vy[order])
    integrate(state, cfg, 0.0, 1.0, 3000, -1)
    assert np.count_nonzero(state.nb_zeta) > 20 and np.count_nonzero(state.wall_zeta) > 3
    before = _forces_by_tag(state, cfg)

    state.cell_order = np.array(True)
    state.rebuild(cfg.system.width, cfg.integration.skin)
    assert not np.array_equal(state.tag, np.arange(state.n)), "the disks must be renumbered"
    after = _forces_by_tag(state, cfg)
    # The same numbers from the same operands: a renumbering must not change a bit.
    assert after[0] == before[0]
    np.testing.assert_array_equal(after[1], before[1])
    np.testing.assert_array_equal(after[2], before[2])
    # And the cell order is what it claims: rows of the grid bottom up.
    assert np.all(np.diff(np.floor((state.y - state.y.min()) / 1.3)) >= 0)
