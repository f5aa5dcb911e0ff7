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
    # The walls pass finds the disks leaving a wall by a byte per disk that must
    # follow the renumbering, or a contact that opened would keep its history.
    np.testing.assert_array_equal(state.wall_any, state.wall_touch.any(axis=1))
    integrate(state, cfg, 0.0, 1.0, 500, -1)
    np.testing.assert_array_equal(state.wall_any, state.wall_touch.any(axis=1))
    # And the cell order is what it claims: rows of the grid bottom up.
    assert np.all(np.diff(np.floor((state.y - state.y.min()) / 1.3)) >= 0)


def test_a_renumbered_tap_follows_the_same_trajectory():
    """A tap run with and without renumbering: the same contacts and motion, up to rounding.

    Renumbering reorders the force sums, so the two runs part in the last bits
    and the difference grows through the collisions; over 1500 steps of a
    Gamma 10 pulse it stays at rounding level (about 1e-13 d). A contact's
    history lost at a rebuild would instead leave its tangential force wrong by
    up to mu F_n ~ 0.1 m g, moving a disk by ~ 0.5 * 0.1 * (0.01)^2 = 5e-6 d
    within 100 steps.
    """
    cfg = SimConfig(seed=8, system=System(n_particles=96, width=7.39)).replace(
        material={"tangential": "truncated"}, equilibrium={"max_settle_time": 2.0})
    bed, _ = deposit(cfg)
    runs = []
    for renumber in (False, True):
        arrays = {k: v.copy() for k, v in bed.arrays().items()}
        arrays["cell_order"] = np.array(renumber)
        state = State(arrays)
        state.clock[0] = 0
        tags, rebuilds = state.tag.copy(), int(state.clock[2])
        integrate(state, cfg, 10.0 / (2.0 * np.pi) ** 2, 1.0, 1500, -1)
        assert state.clock[2] > rebuilds, "the pulse must make the list rebuild"
        runs.append((state, not np.array_equal(state.tag, tags)))
    (a, moved_a), (b, moved_b) = runs
    assert moved_b and not moved_a
    for name in ("x", "y", "vx", "vy"):
        diff = a.in_creation_order(getattr(a, name)) - b.in_creation_order(getattr(b, name))
        assert np.max(np.abs(diff)) < 1e-10, name
    assert _touching(a) == _touching(b)


def _touching(state):
    # The pairs in contact, by tag.
    cap = state.nb_j.shape[1]
    valid = (np.arange(cap)[None, :] < state.nb_n[:, None]) & (state.nb_touch > 0)
    i = np.repeat(state.tag, cap).reshape(state.nb_j.shape)[valid]
    j = state.tag[state.nb_j[valid]]
    return sorted(zip(np.minimum(i, j).tolist(), np.maximum(i, j).tolist()))
