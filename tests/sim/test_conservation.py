"""Conservation laws: energy without dissipation, momentum without walls and gravity."""

import numpy as np

from sim import SimConfig
from sim.config import Integration, Material, System
from sim.tap import ALL_WALLS

from .conftest import run_steps, scene

WIDTH = 6.0


def gas(rng, n=30, cfg=None):
    """Disks on a loose grid with random velocities ~ 1 sqrt(g d) and spins."""
    cols = 5
    x = 0.6 + 1.2 * (np.arange(n) % cols)
    y = 0.6 + 1.2 * (np.arange(n) // cols)
    s = scene(x, y, vx=rng.normal(0, 1, n), vy=rng.normal(0, 1, n), cfg=cfg)
    s.w[:] = rng.normal(0, 2, n)
    return s


def energy(s, cfg, gravity):
    """Kinetic + rotational + gravitational + elastic (normal springs) energy, [m g d]."""
    k_n = cfg.material.k_n
    e = 0.5 * np.sum(s.mass * (s.vx ** 2 + s.vy ** 2)) + 0.5 * np.sum(s.w ** 2 / s.inv_i)
    e -= np.sum(s.mass * (gravity[0] * s.x + gravity[1] * s.y))
    r = 0.5 * s.d
    walls = np.concatenate([r - s.y, r - s.x, r - (WIDTH - s.x)])
    e += 0.5 * k_n * np.sum(np.clip(walls, 0, None) ** 2)
    dx = s.x[:, None] - s.x[None, :]
    dy = s.y[:, None] - s.y[None, :]
    xi = np.triu(0.5 * (s.d[:, None] + s.d[None, :]) - np.hypot(dx, dy), 1)
    e += 0.5 * k_n * np.sum(np.clip(xi, 0, None) ** 2)
    return e


def energy_drift(dt, rng_seed=3):
    cfg = SimConfig(system=System(width=WIDTH),
                    material=Material(mu=0.0, gamma_n=0.0, gamma_s=0.0),
                    integration=Integration(dt=dt))
    s = gas(np.random.default_rng(rng_seed), cfg=cfg)
    g = (0.0, -1.0)
    e0 = energy(s, cfg, g)
    worst = 0.0
    for _ in range(20):
        run_steps(s, cfg, int(round(0.1 / dt)), gravity=g, walls=ALL_WALLS)
        worst = max(worst, abs(energy(s, cfg, g) - e0) / e0)
    assert s.clock[2] > 10, "the gas must have moved enough to rebuild its lists"
    return worst


def test_energy_conserved_without_dissipation():
    coarse, fine = energy_drift(1e-4), energy_drift(5e-5)
    # Velocity Verlet is second order: the energy error is ~ (omega dt)^2 of the
    # elastic energy in contacts, omega = sqrt(2 k_n / m) ~ 450 sqrt(g/d); with
    # most of the energy kinetic it stays well below (omega dt)^2 = 2e-3...
    assert coarse < 2e-3
    # ...and halving dt divides it by about 4 (at least 2.5, allowing for the
    # O(dt) error of contacts opening and closing inside a step).
    assert fine < coarse / 2.5


def test_momentum_conserved_without_walls_and_gravity():
    cfg = SimConfig(system=System(width=WIDTH))  # friction and damping on: forces cancel in pairs
    s = gas(np.random.default_rng(5), cfg=cfg)
    p0 = np.array([np.sum(s.mass * s.vx), np.sum(s.mass * s.vy)])
    run_steps(s, cfg, 20000, gravity=(0.0, 0.0), walls=0)
    p1 = np.array([np.sum(s.mass * s.vx), np.sum(s.mass * s.vy)])
    # Exact pairwise cancellation: only rounding, ~1e-16 per step per contact.
    np.testing.assert_allclose(p1, p0, atol=1e-10)
    assert s.clock[2] > 0
