"""benchmarks/lammps_peer.py against tapbed's own measurement; needs the optional lammps wheel."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from acquisition import TAPS_COLUMNS
from compare import load_simulation
from sim import SimConfig, System, deposit, measure
from sim.measure import contact_forces
from sim.state import State
from sim.tap import integrate

from .conftest import load_script

pytest.importorskip("lammps")


@pytest.fixture(scope="module")
def peer():
    module = load_script("lammps_peer")
    return module, module.load_lammps()


def _small(taps=2, **equilibrium):
    return SimConfig(seed=4, system=System(n_particles=24, width=5.0)).replace(
        material={"tangential": "truncated"}, equilibrium={"max_settle_time": 8.0, **equilibrium},
        protocol={"segments": [{"gamma": 2.0, "nu": 1.0, "taps": taps}]})


def test_lammps_measures_a_bed_as_tapbed_does(peer):
    # The same positions and velocities, every shear history zero on both sides:
    # the contact forces are then the same function of the state in both codes
    # (LAMMPS does not advance its history in a run 0), so phi, the contacts and
    # all four components of Sigma must agree to rounding. A sign or orientation
    # slip in either code's tangential force or in the pair/local columns would
    # show here as an O(1) difference. Friction high enough that no contact slides:
    # with a zero history LAMMPS drops the tangential force of a sliding contact
    # instead of capping it (single() of gran/hooke/history), which a running bed,
    # whose histories are not zero, never meets.
    module, lammps = peer
    cfg = _small().replace(material={"mu": 10.0})
    state, _ = deposit(cfg.replace(equilibrium={"max_settle_time": 3.0}))
    state.nb_zeta[:] = 0.0
    state.wall_zeta[:] = 0.0
    ours = measure(state, cfg)
    lmp = module.new_instance(lammps, state, cfg)
    theirs = module.measure_lammps(lmp, cfg)
    lmp.close()
    assert theirs["n_contacts"] == ours["n_contacts"] > 0
    assert abs(theirs["phi"] - ours["phi"]) < 1e-12
    scale = abs(ours["Sigma_xx"]) + abs(ours["Sigma_yy"])
    for key in ("Sigma_xx", "Sigma_xy", "Sigma_yx", "Sigma_yy"):
        # Rounding of sums of ~50 terms of size ~k_n * overlap: 1e-9 of the trace is generous.
        assert abs(theirs[key] - ours[key]) < 1e-9 * scale, key
    assert abs(theirs["kinetic_energy"] - ours["kinetic_energy"]) < 1e-12 * (
        1 + ours["kinetic_energy"])


@pytest.mark.slow
def test_a_run_folder_that_tapbed_reads_and_that_resumes(peer, tmp_path, monkeypatch):
    module, lammps = peer
    cfg = _small()
    full = module.tap_run(lammps, cfg, tmp_path / "full", progress=False)
    assert list(full.columns[:len(TAPS_COLUMNS)]) == list(TAPS_COLUMNS)
    assert len(full) == 2
    # Settled means KE per disk below 1e-8 m g d; else the tap ran to the cap.
    settled = full["settled"].astype(bool)
    assert (full.loc[settled, "ke_per_disk"] < 1e-8).all()
    assert (full.loc[~settled, "settle_time"] == 8.0).all()
    assert (full.loc[~settled, "ke_per_disk"] >= 1e-8).all()
    meta = json.loads((tmp_path / "full" / "run.json").read_text())
    assert meta["status"] == "finished" and meta["taps_done"] == 2 and meta["engine"] == "LAMMPS"
    data = load_simulation(tmp_path / "full")
    assert data.kind == "run" and len(data.taps) == 2

    # Interrupted after the first tap's files are written: the rerun continues from it.
    calls = {"n": 0}
    measure_lammps = module.measure_lammps

    def stop_at_the_second(lmp, cfg):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return measure_lammps(lmp, cfg)

    monkeypatch.setattr(module, "measure_lammps", stop_at_the_second)
    with pytest.raises(KeyboardInterrupt):
        module.tap_run(lammps, cfg, tmp_path / "cut", progress=False)
    monkeypatch.setattr(module, "measure_lammps", measure_lammps)
    first = pd.read_csv(tmp_path / "cut" / "taps.csv")
    assert len(first) == 1
    resumed = module.tap_run(lammps, cfg, tmp_path / "cut", progress=False)
    assert len(resumed) == 2
    # The first tap is kept as written; the second continues from LAMMPS's restart
    # (positions, velocities and shear histories restored; the forces are recomputed
    # at the restart, so the continuation is not bitwise that of the full run).
    pd.testing.assert_frame_equal(resumed.iloc[:1], full.iloc[:1])
    assert sorted(p.name for p in (tmp_path / "cut").glob("checkpoint_*")) == [
        "checkpoint_000002.restart"]


def test_refuses_a_folder_of_another_config(peer, tmp_path):
    module, lammps = peer
    module.tap_run(lammps, _small(taps=1), tmp_path, progress=False)
    with pytest.raises(module.InputError, match=r"config\.equilibrium\.hold_time: .*different "
                                                r"config: 0\.1 there, 0\.2 now"):
        module.tap_run(lammps, _small(taps=1, hold_time=0.2), tmp_path, progress=False)


def test_a_finished_run_is_carried_on_by_more_taps(peer, tmp_path):
    module, lammps = peer
    first = module.tap_run(lammps, _small(taps=1), tmp_path, progress=False)
    grown = module.tap_run(lammps, module.with_taps(_small(taps=1), 2), tmp_path,
                           progress=False)
    assert len(grown) == 2
    pd.testing.assert_frame_equal(grown.iloc[:1], first)
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["status"] == "finished" and meta["n_taps"] == meta["taps_done"] == 2
    other = _small(taps=1).replace(protocol={"segments": [{"gamma": 3.0, "nu": 1.0,
                                                           "taps": 3}]})
    with pytest.raises(module.InputError, match="starts with this run's 2 taps"):
        module.tap_run(lammps, other, tmp_path, progress=False)


def _wedge_stack(cfg, layers=4):
    # Two disks against the side walls, then one wedged between them and the pair
    # above: every disk-wall contact carries friction, and a tap jams the wedges.
    # Symmetric and with few contacts, so the motion is not chaotic and two codes
    # integrating the same law stay together through a deposit and a tap.
    width = cfg.system.width
    rise = math.sqrt(1.0 - (0.5 * width - 0.5) ** 2) + 0.03
    x, y, level = [], [], 0.52
    for k in range(layers):
        x += [0.5, width - 0.5]
        y += [level, level]
        level += rise
        if k < layers - 1:
            x.append(0.5 * width)
            y.append(level)
            level += rise
    x, y = np.array(x), np.array(y)
    state = State.new(x, y, np.ones_like(x), np.ones_like(x), width, cfg.integration.skin,
                      cfg.integration.max_overlap)
    # LAMMPS's setup computes the forces before the first half kick; the same here.
    state.fy[:] = -state.mass
    return state


def test_the_truncated_law_follows_lammps_through_a_deposit_and_a_tap(peer):
    # The same 11 disks, every history zero, in both codes for the same steps: 10
    # sqrt(d/g) of deposit, then a Gamma 20 pulse and 10 sqrt(d/g) more. Each disk's
    # force from the floor and the side walls must agree, which holds only if the
    # wall law (stiffness, damping, cap, torque arm) and the pulse are the same.
    # What is left between the codes is rounding and where within a step the box's
    # velocity jumps (tapbed samples it at mid-step, LAMMPS kicks every disk at the
    # pulse's ends): a few 1e-7 of the largest force here, so 1e-4 of it, while a
    # wall law with another tangential stiffness moves these forces by O(1) (with
    # LAMMPS's classic hooke/history walls: 40 m g of 57 after the deposit).
    module, lammps = peer
    cfg = SimConfig(system=System(n_particles=11, width=2.6)).replace(
        material={"tangential": "truncated"})
    gamma, nu, dt = 20.0, 0.5, cfg.integration.dt
    deposit_steps = settle_steps = int(round(10.0 / dt))
    amp = gamma / (2 * math.pi * nu) ** 2
    pulse_steps = int(round(0.5 / nu / dt))

    ours = _wedge_stack(cfg)
    lmp = module.new_instance(lammps, _wedge_stack(cfg), cfg)
    integrate(ours, cfg, 0.0, nu, deposit_steps, -1)
    lmp.command(f"run {deposit_steps} pre no post no")
    for stage in ("deposit", "tap"):
        if stage == "tap":
            ours.clock[0] = 0
            integrate(ours, cfg, amp, nu, pulse_steps + settle_steps, -1)
            assert module.pulse(lmp, cfg, gamma, nu) == pulse_steps
            lmp.command(f"run {settle_steps} pre no post no")
        c = contact_forces(ours, cfg)
        floor, side, _ = module.wall_forces(lmp, cfg.system.width)
        theirs = np.column_stack([floor[:, 1], floor[:, 2], side[:, 1], side[:, 2]])
        mine = np.column_stack([c["wall_fx"][:, 0], c["wall_fy"][:, 0],
                                c["wall_fx"][:, 1] + c["wall_fx"][:, 2],
                                c["wall_fy"][:, 1] + c["wall_fy"][:, 2]])
        scale = np.abs(mine).max()
        assert scale > 10.0, stage  # the wedges press on the walls
        np.testing.assert_allclose(theirs, mine, rtol=0, atol=1e-4 * scale, err_msg=stage)
        # Positions to 1e-6 d: 1e-4 of the largest force over k_n.
        y_lammps = module._atoms(lmp)[1]
        np.testing.assert_allclose(y_lammps, ours.y, rtol=0, atol=1e-4 * scale / cfg.material.k_n,
                                   err_msg=stage)
    lmp.close()


@pytest.mark.parametrize(("x", "y", "vx", "vy"), [
    (0.52, 3.0, -1.0, -0.05),   # into the left wall, sticking then sliding
    (4.48, 3.0, 1.0, -2.0),     # into the right wall, sliding throughout
    (2.5, 0.52, -0.5, -1.0),    # onto the floor
])
def test_one_disk_thrown_at_a_wall_leaves_it_as_in_lammps(peer, x, y, vx, vy):
    # The wall law alone, from the same state, for 0.1 sqrt(d/g) (one contact of
    # 0.007 and the flight after it). Both codes then do the same arithmetic
    # (velocity Verlet, the same force terms, gravity in the first half kick), so
    # the rebound's velocity and spin agree to rounding (2e-16 here; 1e-12 of the
    # speed leaves room for a build that contracts into FMAs); the classic
    # hooke/history walls miss the spin by 8-18%.
    module, lammps = peer
    cfg = SimConfig(system=System(n_particles=1, width=5.0)).replace(
        material={"tangential": "truncated"})
    start = dict(x=[x], y=[y], vx=[vx], vy=[vy])

    def disk():
        state = State.new(np.array(start["x"]), np.array(start["y"]), np.ones(1), np.ones(1),
                          cfg.system.width, cfg.integration.skin, cfg.integration.max_overlap,
                          vx=start["vx"], vy=start["vy"])
        state.fy[:] = -state.mass
        return state

    ours = disk()
    integrate(ours, cfg, 0.0, 1.0, 1000, -1)
    lmp = module.new_instance(lammps, disk(), cfg)
    lmp.command("run 1000 pre no post no")
    _, _, _, _, lvx, lvy, lw = module._atoms(lmp)
    lmp.close()
    speed = math.hypot(vx, vy)
    assert abs(ours.w[0]) > 0.05  # friction spun it
    np.testing.assert_allclose([lvx[0], lvy[0], 0.5 * lw[0]],
                               [ours.vx[0], ours.vy[0], 0.5 * ours.w[0]], rtol=0,
                               atol=1e-12 * speed)
