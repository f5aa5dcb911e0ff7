"""benchmarks/lammps_peer.py against tapbed's own measurement; needs the optional lammps wheel."""

import json

import numpy as np
import pandas as pd
import pytest

from acquisition import TAPS_COLUMNS
from compare import load_simulation
from sim import SimConfig, System, deposit, measure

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
