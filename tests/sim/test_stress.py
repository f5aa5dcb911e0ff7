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


def test_antisymmetric_part_is_the_wall_friction_torque():
    """At equilibrium Sigma_xy - Sigma_yx is the torque of the wall friction, nothing else.

    For a disk-disk contact r_ij x f_ij = -|r_ij| f_t, and the contact's torques on
    its two disks add to d_ij f_t. Summing over contacts, with every disk's net
    torque zero at rest: Sigma_xy - Sigma_yx = sum over wall contacts of
    (d_i / 2) f_t,wall + sum over disk contacts of xi f_t - sum_i tau_net,i.
    The last two terms are bounded by sum |xi f_t| and sum |tau_net|; so Sigma is
    symmetric up to the wall torque, which is (d/2) times the wall friction,
    a lever arm of one radius against Sigma's lever arms of the bed's size.
    """
    cfg = SimConfig(seed=5, system=System(n_particles=80, width=6.39),
                    equilibrium=Equilibrium(max_settle_time=60.0))
    state, _ = deposit(cfg)
    integrate(state, cfg, 0.0, 1.0, 20000, -1)
    m = measure(state, cfg)
    c = contact_forces(state, cfg)
    d = state.d
    # Wall friction is the tangential component: f_y on the side walls, f_x on the floor
    # (s = +x for the floor, -y for the left wall, +y for the right wall).
    f_t_wall = c["wall_fx"][:, 0] - c["wall_fy"][:, 1] + c["wall_fy"][:, 2]
    wall_torque = float(np.sum(0.5 * d * f_t_wall))
    i, j = c["i"], c["j"]
    rx, ry = state.x[i] - state.x[j], state.y[i] - state.y[j]
    r = np.hypot(rx, ry)
    f_t = (c["fx"] * ry - c["fy"] * rx) / r  # component along s = (n_y, -n_x)
    xi = 0.5 * (d[i] + d[j]) - r
    # Net torques from a force evaluation: the pair and wall torques of every disk.
    tau = np.zeros(state.n)
    np.add.at(tau, i, 0.5 * d[i] * f_t)
    np.add.at(tau, j, 0.5 * d[j] * f_t)
    tau += 0.5 * d * f_t_wall
    asym = m["Sigma_xy"] - m["Sigma_yx"]
    bound = np.sum(np.abs(xi * f_t)) + np.sum(np.abs(tau)) + 1e-9 * m["Sigma_xx"]
    assert asym == pytest.approx(wall_torque, abs=bound)
    assert bound < 0.1 * abs(wall_torque) + 1e-6 * m["Sigma_xx"]
