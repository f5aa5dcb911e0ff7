"""The force moment tensor Sigma against the virial identity of a settled bed."""

import numpy as np
import pytest

from sim import SimConfig, deposit, measure
from sim.config import Equilibrium, Material, System
from sim.measure import contact_forces
from sim.tap import integrate


@pytest.fixture(scope="module")
def frictionless_bed():
    cfg = SimConfig(seed=4, system=System(n_particles=60, width=6.39),
                    material=Material(mu=0.0), equilibrium=Equilibrium(max_settle_time=30.0))
    # A frictionless rattler can slide along the floor for a long time at constant
    # speed; it feels no net force, so the identity below does not need it at rest.
    state, _ = deposit(cfg)
    # Let the last vibrations die out (the damping time 2 m / gamma_n is 0.007 sqrt(d/g)).
    integrate(state, cfg, 0.0, 1.0, 20000, -1)
    return cfg, state


def test_virial_identity_of_settled_frictionless_bed(frictionless_bed):
    """Sigma = -sum_i r_i (F_wall,i + m_i g) when every disk is in equilibrium.

    Summing r_i over the force balance of each disk turns the sum over contacts
    into sums over disks, exactly up to the residual net forces F_net,i = m a_i
    of a bed that is only nearly at rest: the identity must hold within
    sum_i |r_i| |F_net,i| (plus rounding), and that residual must itself be small.
    """
    cfg, state = frictionless_bed
    m = measure(state, cfg)
    c = contact_forces(state, cfg)
    fwx, fwy = c["wall_fx"].sum(axis=1), c["wall_fy"].sum(axis=1)
    gy = -state.mass
    virial = -np.array([[np.sum(state.x * fwx), np.sum(state.x * (fwy + gy))],
                        [np.sum(state.y * fwx), np.sum(state.y * (fwy + gy))]])
    sigma = np.array([[m["Sigma_xx"], m["Sigma_xy"]], [m["Sigma_yx"], m["Sigma_yy"]]])
    residual = np.sum(np.hypot(state.x, state.y) * np.hypot(c["net_fx"], c["net_fy"]))
    trace = sigma[0, 0] + sigma[1, 1]
    # The check has teeth only if the bed is at rest: residual forces below 1% of Tr Sigma.
    assert residual < 1e-2 * trace
    np.testing.assert_allclose(sigma, virial, atol=residual + 1e-9 * trace)


def test_frictionless_bed_has_symmetric_stress_and_no_shear(frictionless_bed):
    cfg, state = frictionless_bed
    m = measure(state, cfg)
    trace = m["Sigma_xx"] + m["Sigma_yy"]
    # Central forces: r_ij x f_ij = 0 contact by contact, so only rounding remains.
    assert m["Sigma_xy"] - m["Sigma_yx"] == pytest.approx(0.0, abs=1e-10 * trace)
    # Frictionless walls carry no shear: Sigma_xy is only the left-right imbalance
    # of the side-wall pressure moments, a few percent of the trace at most for a
    # level bed of 60 disks.
    assert abs(m["sigma_xy"]) < 0.05 * (m["sigma_xx"] + m["sigma_yy"])
    assert m["Sigma_xx"] > 0 and m["Sigma_yy"] > 0
    # No side-wall friction: the floor carries the whole weight (no Janssen effect).
    assert m["floor_fy"] == pytest.approx(state.mass.sum(), rel=1e-3)
