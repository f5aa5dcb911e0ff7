"""Restitution of binary and wall collisions against the linear spring-dashpot closed form."""

import math

import numpy as np
import pytest

from sim import SimConfig
from sim.config import Integration
from sim.tap import FLOOR

from .conftest import run_steps, scene


def closed_form_restitution(k_n, gamma_n, m_eff):
    """e = exp(-beta pi / omega_d) for m_eff x'' = -k_n x - gamma_n x' (contact ends at x = 0)."""
    beta = gamma_n / (2.0 * m_eff)
    omega_d = math.sqrt(k_n / m_eff - beta ** 2)
    return math.exp(-beta * math.pi / omega_d)


def pair_restitution(dt, v=0.5, phase=0.0):
    cfg = SimConfig(integration=Integration(dt=dt))
    gap = 1e-3 + phase * v * dt
    s = scene([5.0, 6.0 + gap], [5.0, 5.0], vx=[v / 2, -v / 2], vy=[0.0, 0.0], cfg=cfg)
    run_steps(s, cfg, int(round(0.05 / dt)), gravity=(0.0, 0.0), walls=0)
    assert s.x[1] - s.x[0] > 1.0, "the disks must have separated"
    return (s.vx[1] - s.vx[0]) / v


def wall_restitution(dt, v=0.5, phase=0.0):
    cfg = SimConfig(integration=Integration(dt=dt))
    s = scene([5.0], [0.5 + 1e-3 + phase * v * dt], vx=[0.0], vy=[-v], cfg=cfg)
    run_steps(s, cfg, int(round(0.05 / dt)), gravity=(0.0, 0.0), walls=FLOOR)
    assert s.y[0] > 0.5, "the disk must have left the floor"
    return s.vy[0] / v


def phase_averaged(measure, dt, phases=32):
    """Restitution averaged over where in a step the contact opens and closes.

    The unclipped dashpot force jumps at both ends of a contact; where the jump
    falls inside a step shifts a single collision's restitution by up to
    ``gamma_n dt / m_eff`` (a phase 'noise', 6% at dt = 1e-4). Averaging over
    impact phases leaves the systematic O(dt) error of the half-step damping.
    """
    return float(np.mean([measure(dt, phase=k / phases) for k in range(phases)]))


def test_closed_form_matches_design_value():
    # DESIGN: 0.0583 for a pair with the paper's k_n = 1e5, gamma_n = 300, m_eff = m / 2.
    assert closed_form_restitution(1e5, 300.0, 0.5) == pytest.approx(0.0583, abs=5e-5)


@pytest.mark.parametrize("measure, m_eff", [(pair_restitution, 0.5), (wall_restitution, 1.0)])
def test_restitution_converges_to_closed_form(measure, m_eff):
    exact = closed_form_restitution(1e5, 300.0, m_eff)
    paper = phase_averaged(measure, 1e-4)
    coarse, fine = phase_averaged(measure, 2e-5), phase_averaged(measure, 1e-5)
    # At the paper's dt the restitution comes out below the closed form by a few percent.
    assert 0.0 < (exact - paper) / exact < 0.1
    # First-order convergence: halving dt halves the error (0.5 within the
    # phase-averaging's residual scatter, a few percent of the error)...
    ratio = (fine - exact) / (coarse - exact)
    assert 0.4 < ratio < 0.6
    # ...and the Richardson extrapolation to dt -> 0 lands on the closed form
    # within the design's 0.2%.
    assert abs((2.0 * fine - coarse) - exact) / exact < 0.002


def test_restitution_does_not_depend_on_impact_speed():
    # A linear spring-dashpot has a speed-independent restitution.
    assert pair_restitution(1e-4, v=0.1) == pytest.approx(pair_restitution(1e-4, v=2.0), rel=1e-6)


def test_oblique_pair_collision_conserves_linear_momentum():
    cfg = SimConfig()
    s = scene([5.0, 5.9], [5.0, 5.4], vx=[1.0, -0.3], vy=[0.2, -0.5], cfg=cfg)
    s.w[:] = [3.0, -1.0]
    p0 = np.array([np.sum(s.mass * s.vx), np.sum(s.mass * s.vy)])
    run_steps(s, cfg, 2000, gravity=(0.0, 0.0), walls=0)
    p1 = np.array([np.sum(s.mass * s.vx), np.sum(s.mass * s.vy)])
    np.testing.assert_allclose(p1, p0, atol=1e-12)
