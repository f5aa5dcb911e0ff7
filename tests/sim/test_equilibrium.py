"""The equilibrium criterion of `sim._verlet`: the plain speed rule and the rattler rule."""

import math

import numpy as np
import pytest

from sim import SimConfig
from sim._verlet import _only_rattlers_move
from sim.tap import FLOOR, SETTLED, integrate

from .conftest import run_steps, scene

# A disk at rest on the floor sinks by its static overlap m g / k_n (1e-5 d): placed
# there, it starts at rest and its one contact is there from the first step.
SAG = 1.0 / SimConfig().material.k_n


def _rolling_disk(cfg, speed):
    """One disk on the floor rolling without slipping at ``speed`` [sqrt(g d)] (omega =
    -2 v / d): nothing in the contact law damps it (no rolling resistance)."""
    s = scene([5.0], [0.5 - SAG], vx=[speed], cfg=cfg)
    s.w[:] = -2.0 * speed
    return s


def _settles(cfg, state, duration=1.0):
    """Whether ``state`` reaches equilibrium within ``duration`` [sqrt(d/g)], and when."""
    dt = cfg.integration.dt
    hold = int(math.ceil(cfg.equilibrium.hold_time / dt))
    status, steps = integrate(state, cfg, 0.0, 1.0, int(round(duration / dt)), hold,
                              walls=FLOOR)
    return status == SETTLED, steps * dt


def _config(rattler_contacts, rattler_speed=1e-2):
    return SimConfig().replace(system={"n_particles": 1, "width": 1000.0},
                               equilibrium={"rattler_contacts": rattler_contacts,
                                            "rattler_speed": rattler_speed})


def test_a_disk_rolling_on_the_floor_blocks_the_plain_rule_and_not_the_rattler_rule():
    """The capped taps of a truncated-law bed at Gamma 4.9: one disk under an arch,
    its one contact the floor, rolling at 1.7e-3 sqrt(g d)."""
    plain, _ = _settles(_config(0), _rolling_disk(_config(0), 1.7e-3))
    assert not plain
    cfg = _config(2)
    settled, t = _settles(cfg, _rolling_disk(cfg, 1.7e-3))
    assert settled
    # The network must hold first: the hold time, then the next speed check (16 steps).
    assert cfg.equilibrium.hold_time <= t <= cfg.equilibrium.hold_time + 16 * cfg.integration.dt


def test_a_rattler_faster_than_the_rattler_speed_blocks_the_rule():
    cfg = _config(2, rattler_speed=1e-2)
    settled, _ = _settles(cfg, _rolling_disk(cfg, 2e-2))
    assert not settled


def test_a_disk_with_enough_contacts_is_held_to_speed_tol():
    # With rattler_contacts = 1 the floor contact makes the rolling disk no rattler.
    cfg = _config(1)
    settled, _ = _settles(cfg, _rolling_disk(cfg, 1.7e-3))
    assert not settled


@pytest.fixture
def heap():
    """Disks on the floor of a wide box, their contacts found by one force evaluation.

    0 alone on the floor (1 contact), 1 and 2 side by side on the floor touching
    (3 contacts each: floor, each other, 3), 3 in their groove (2 contacts).
    """
    cfg = SimConfig().replace(system={"n_particles": 4, "width": 20.0})
    x = [2.0, 5.0, 6.0 - 1e-4, 5.5 - 5e-5]
    y = [0.5 - SAG, 0.5 - SAG, 0.5 - SAG, 0.5 + math.sqrt(0.75) - 1e-4]
    s = scene(x, y, cfg=cfg)
    run_steps(s, cfg, 1, walls=FLOOR)
    s.vx[:] = 0.0
    s.vy[:] = 0.0
    return s, cfg


def _counts(s):
    c = s.contacts()
    counts = c.wall_touch.sum(axis=1).astype(int)
    for i in range(s.n):
        for k in range(c.nb_n[i]):
            if c.nb_touch[i, k]:
                counts[i] += 1
                counts[c.nb_j[i, k]] += 1
    return counts


def test_contacts_count_both_disks_of_a_pair_and_the_walls(heap):
    s, _ = heap
    by_tag = np.empty(4, int)
    by_tag[s.tag] = _counts(s)
    np.testing.assert_array_equal(by_tag, [1, 3, 3, 2])


@pytest.mark.parametrize("moving_tag, speed, rattler_contacts, expected", [
    (3, 5e-3, 2, False),   # 2 contacts: not a rattler, held to speed_tol
    (3, 5e-3, 3, True),    # 2 < 3: a rattler, below the rattler speed
    (0, 5e-3, 2, True),    # the lone floor disk: a rattler
    (0, 5e-3, 1, False),
    (1, 5e-3, 3, False),   # 3 contacts (floor and two disks)
    (1, 5e-3, 4, True),
])
def test_only_rattlers_move(heap, moving_tag, speed, rattler_contacts, expected):
    s, cfg = heap
    i = int(np.flatnonzero(s.tag == moving_tag)[0])
    s.vx[i] = speed
    p, c = s.particles(), s.contacts()
    assert _only_rattlers_move(p, c, cfg.equilibrium.speed_tol, rattler_contacts) is expected
