import numpy as np
import pytest

from sim import SimConfig, State
from sim.tap import integrate


def scene(x, y, vx=None, vy=None, d=None, cfg=None):
    """A state of a few disks placed by hand (diameters 1 d, masses 1 m by default),
    in the box of ``cfg.system.width``."""
    x = np.asarray(x, dtype=float)
    d = np.ones_like(x) if d is None else np.asarray(d, dtype=float)
    cfg = cfg or SimConfig()
    return State.new(x, np.asarray(y, dtype=float), d, d ** 2, cfg.system.width,
                     cfg.integration.skin,
                     cfg.integration.max_overlap, vx=vx, vy=vy)


def run_steps(state, cfg, steps, gravity=(0.0, -1.0), walls=0):
    """Integrate ``steps`` steps with no pulse and no equilibrium stop."""
    integrate(state, cfg, 0.0, 1.0, steps, -1, gravity=gravity, walls=walls)


@pytest.fixture
def paper():
    return SimConfig()
