"""A disk on an incline (gravity tilted over a flat floor) rolls or slides as theory says,
and static friction holds across neighbour-list rebuilds."""

import math

import numpy as np
import pytest

from sim import SimConfig
from sim.config import Material, System
from sim.tap import FLOOR

from .conftest import run_steps, scene

MU = 0.5
CRITICAL = math.degrees(math.atan(3.0 * MU))  # rolling without slipping needs tan(theta) <= 3 mu


def acceleration_down_incline(theta_deg, tangential="paper"):
    """Acceleration along the incline of a disk released at rest, [g]."""
    theta = math.radians(theta_deg)
    cfg = SimConfig(system=System(width=1000.0), material=Material(mu=MU, tangential=tangential))
    g = (math.sin(theta), -math.cos(theta))
    # Start at the static overlap so that no normal bounce disturbs the start.
    s = scene([20.0], [0.5 - math.cos(theta) / cfg.material.k_n], cfg=cfg)
    run_steps(s, cfg, 5000, gravity=g, walls=FLOOR)
    v_half = s.vx[0]
    run_steps(s, cfg, 5000, gravity=g, walls=FLOOR)
    # Over the second half second the start-up transient of the tangential spring
    # (decay time 2 m_eff / gamma_s ~ 0.003 sqrt(d/g)) is long gone.
    return (s.vx[0] - v_half) / 0.5, s


@pytest.mark.parametrize("tangential", ["paper", "truncated"])
@pytest.mark.parametrize("theta", [10.0, 30.0, CRITICAL - 2.0])
def test_rolls_below_critical_angle(theta, tangential):
    a, s = acceleration_down_incline(theta, tangential)
    # Rolling without slipping: a = 2/3 g sin(theta) for I = m d^2 / 8.
    # The tangential spring's creep is k_s-limited (~1e-5 d), far below 1e-4 of the travel.
    assert a == pytest.approx(2.0 / 3.0 * math.sin(math.radians(theta)), rel=1e-4)
    assert s.vx[0] + 0.5 * s.w[0] == pytest.approx(0.0, abs=1e-4 * s.vx[0])


@pytest.mark.parametrize("tangential", ["paper", "truncated"])
@pytest.mark.parametrize("theta", [CRITICAL + 2.0, 70.0])
def test_slides_above_critical_angle(theta, tangential):
    a, s = acceleration_down_incline(theta, tangential)
    t = math.radians(theta)
    # Kinetic friction mu m g cos(theta) against the motion: a = g (sin - mu cos).
    assert a == pytest.approx(math.sin(t) - MU * math.cos(t), rel=1e-4)
    assert s.vx[0] + 0.5 * s.w[0] > 0.01, "the contact point must be slipping"


def test_static_friction_holds_across_rebuilds():
    """A non-rotating disk on a huge fixed disk, at a sub-critical slope (tan theta < mu).

    If a rebuild dropped the shear history, the disk would slip until the spring
    re-formed, about ``m g sin(theta) / k_s`` ~ 1e-5 d per rebuild: over 200 rebuilds
    it would creep 2e-3 d. Carried over, the history holds it to the spring's static
    deflection, and the run is bit-identical to one that never rebuilds.
    """
    cfg = SimConfig(system=System(width=1000.0), material=Material(mu=MU))
    theta = math.radians(20.0)
    big = 100.0
    reach = 0.5 * (big + 1.0) - 1.0 / cfg.material.k_n
    x = [500.0, 500.0 + reach * math.sin(theta)]
    y = [0.0, reach * math.cos(theta)]

    def held():
        s = scene(x, y, d=[big, 1.0], cfg=cfg)
        s.inv_m[0] = 0.0  # the big disk is fixed
        s.inv_i[:] = 0.0  # and neither rotates, so only friction can hold the small one
        return s

    a, b = held(), held()
    start = (a.x[1], a.y[1])
    for _ in range(200):
        run_steps(a, cfg, 100, walls=0)
        run_steps(b, cfg, 100, walls=0)
        b.rebuild(1000.0, cfg.integration.skin)
    slip = math.hypot(a.x[1] - start[0], a.y[1] - start[1])
    assert slip < 1e-4
    assert b.clock[2] == 0 and b.nb_touch[0, 0] == 1
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.nb_zeta, b.nb_zeta)
