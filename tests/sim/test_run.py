"""Run folders: determinism, resume after SIGKILL, snapshots, refusal to overwrite."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import tomli_w

from acquisition import InputError
from sim import TAPS_COLUMNS, load_config, simulate
from sim.config import from_dict

SMALL = {
    "seed": 7,
    "system": {"n_particles": 40, "width": 6.39},
    # Short settle cap: these tests are about files and bits, not about equilibrium.
    "equilibrium": {"max_settle_time": 8.0},
    "protocol": {"segments": [{"gamma": 4.9, "nu": 0.5, "taps": 3},
                              {"gamma": 10.0, "nu": 1.0, "taps": 2}]},
    "output": {"snapshots": 2},
}


@pytest.fixture
def small_config(tmp_path):
    path = tmp_path / "sim.toml"
    path.write_text(tomli_w.dumps(SMALL))
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    path = out / "sim.toml"
    path.write_text(tomli_w.dumps(SMALL))
    simulate(load_config(path), out / "run", progress=False)
    return out / "run"


def test_taps_table_has_contract_columns(reference):
    import pandas as pd
    table = pd.read_csv(reference / "taps.csv")
    assert list(table.columns[:len(TAPS_COLUMNS)]) == list(TAPS_COLUMNS)
    assert table["tap"].tolist() == [1, 2, 3, 4, 5]
    assert table["segment"].tolist() == [0, 0, 0, 1, 1]
    assert table["gamma"].tolist() == [4.9, 4.9, 4.9, 10.0, 10.0]
    np.testing.assert_allclose(table["sigma_xx"], table["Sigma_xx"] * table["phi"]
                               / (40 * np.pi / 4), rtol=1e-12)
    meta = json.loads((reference / "run.json").read_text())
    assert meta["status"] == "finished" and meta["seed"] == 7
    assert meta["steps_total"] == meta["deposition"]["steps"] + table["steps"].sum()
    assert meta["config"]["system"]["n_particles"] == 40 and meta["version"]


def test_snapshots_redraw_the_packing(reference):
    names = sorted(p.name for p in (reference / "snapshots").iterdir())
    assert names == ["tap_000000.npz", "tap_000002.npz", "tap_000004.npz", "tap_000005.npz"]
    with np.load(reference / "snapshots" / "tap_000005.npz") as snap:
        assert snap["x"].shape == (40,) and float(snap["box_y"]) == 0.0
        i, j = snap["contact_i"], snap["contact_j"]
        gap = np.hypot(snap["x"][i] - snap["x"][j], snap["y"][i] - snap["y"][j])
        assert np.all(gap < 0.5 * (snap["d"][i] + snap["d"][j]))
        assert snap["contact_fx"].shape == i.shape


def test_same_seed_same_bytes(reference, small_config, tmp_path):
    simulate(load_config(small_config), tmp_path / "again", progress=False)
    assert (tmp_path / "again" / "taps.csv").read_bytes() == (reference / "taps.csv").read_bytes()


def test_refuses_to_overwrite_a_run(reference, small_config):
    with pytest.raises(InputError, match="--resume"):
        simulate(load_config(small_config), reference, progress=False)


def test_resume_refuses_a_different_config(reference, small_config):
    cfg = load_config(small_config).replace(material={"mu": 0.3})
    with pytest.raises(InputError, match="different config"):
        simulate(cfg, reference, resume=True, progress=False)


def test_resume_after_sigkill_gives_the_same_table(tmp_path):
    # Enough taps that the run is still going when the kill lands.
    config = dict(SMALL, protocol={"segments": [{"gamma": 4.9, "nu": 0.5, "taps": 12}]})
    small_config = tmp_path / "sim.toml"
    small_config.write_text(tomli_w.dumps(config))
    reference = tmp_path / "reference"
    simulate(load_config(small_config), reference, progress=False)
    out = tmp_path / "killed"
    code = ("import sys, sim; sim.simulate(sim.load_config(sys.argv[1]), sys.argv[2], "
            "resume=True, progress=False)")
    proc = subprocess.Popen([sys.executable, "-c", code, str(small_config), str(out)])
    deadline = time.time() + 300
    try:
        while time.time() < deadline:
            run_json = out / "run.json"
            if run_json.exists() and json.loads(run_json.read_text())["taps_done"] >= 2:
                break
            if proc.poll() is not None:
                pytest.fail(f"the run ended (exit status {proc.returncode}) before it could "
                            "be killed")
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    done = json.loads((out / "run.json").read_text())["taps_done"]
    assert 2 <= done < 12
    simulate(load_config(small_config), out, resume=True, progress=False)
    assert (out / "taps.csv").read_bytes() == (reference / "taps.csv").read_bytes()


def test_resume_of_a_finished_run_changes_nothing(reference, small_config):
    before = (reference / "taps.csv").read_bytes()
    simulate(load_config(small_config), reference, resume=True, progress=False)
    assert (reference / "taps.csv").read_bytes() == before


def test_a_finished_run_continues_into_a_longer_protocol(reference, tmp_path):
    """More taps for a finished run: the same table as a run started with them."""
    import shutil
    longer = from_dict(dict(SMALL, protocol={"segments": [
        {"gamma": 4.9, "nu": 0.5, "taps": 3}, {"gamma": 10.0, "nu": 1.0, "taps": 4},
        {"gamma": 2.0, "nu": 0.5, "taps": 1}]}))
    direct = tmp_path / "direct"
    simulate(longer, direct, progress=False)
    grown = tmp_path / "grown"
    shutil.copytree(reference, grown)
    simulate(longer, grown, resume=True, progress=False)
    assert (grown / "taps.csv").read_bytes() == (direct / "taps.csv").read_bytes()
    meta, want = (json.loads((p / "run.json").read_text()) for p in (grown, direct))
    assert meta["status"] == "finished" and meta["n_taps"] == meta["taps_done"] == 8
    assert meta["config"] == want["config"] and meta["steps_total"] == want["steps_total"]


def test_resume_refuses_a_protocol_that_rewrites_done_taps(reference):
    # The run's third tap was at Gamma 4.9: a protocol with Gamma 5 there does not continue it.
    other = from_dict(dict(SMALL, protocol={"segments": [
        {"gamma": 4.9, "nu": 0.5, "taps": 2}, {"gamma": 5.0, "nu": 0.5, "taps": 9}]}))
    before = (reference / "run.json").read_bytes()
    with pytest.raises(InputError, match=r"run\.json: config\.protocol: .*starts with this "
                                         r"run's 5 taps"):
        simulate(other, reference, resume=True, progress=False)
    assert (reference / "run.json").read_bytes() == before


def test_blow_up_names_tap_and_keeps_last_checkpoint(tmp_path):
    # The second tap is absurd (Gamma 1e5): the floor meets the bed at ~300 sqrt(g d),
    # an overlap far beyond max_overlap at the first contact.
    config = dict(SMALL, protocol={"segments": [{"gamma": 4.9, "nu": 0.5, "taps": 1},
                                                {"gamma": 1.0e5, "nu": 0.5, "taps": 1}]})
    path = tmp_path / "sim.toml"
    path.write_text(tomli_w.dumps(config))
    from sim import BlowUpError
    with pytest.raises(BlowUpError, match=r"tap 2, step \d+, particle \d+: an overlap"):
        simulate(load_config(path), tmp_path / "run", progress=False)
    meta = json.loads((tmp_path / "run" / "run.json").read_text())
    assert meta["taps_done"] == 1 and meta["status"] == "running"
    assert (tmp_path / "run" / "taps.csv").read_text().count("\n") == 2


@pytest.mark.parametrize("cell_order", [False, True])
def test_a_non_finite_position_names_the_disk(cell_order):
    # Five disks apart on the floor, the one made at number 3 thrown at infinite speed:
    # the step's drift makes its position infinite, and the error names it by that number
    # whatever the renumbering did.
    from sim import BlowUpError, SimConfig, State
    from sim.tap import integrate
    cfg = SimConfig()
    x = np.array([4.0, 1.0, 7.0, 2.5, 5.5])
    state = State.new(x, np.full(5, 0.5), np.ones(5), np.ones(5), cfg.system.width,
                      cfg.integration.skin, cfg.integration.max_overlap, cell_order=cell_order)
    thrown = int(np.flatnonzero(state.tag == 3)[0])
    state.vx[thrown] = np.inf
    with pytest.raises(BlowUpError, match=r"particle 3: a non-finite position"):
        integrate(state, cfg, 0.0, 1.0, 10, -1)


def test_resume_needs_only_the_checkpoint(reference, small_config, tmp_path):
    # A kill between writing checkpoint.npz and run.json leaves run.json behind or missing:
    # the checkpoint alone must be enough to resume, with the same counters.
    import shutil
    run = tmp_path / "copy"
    shutil.copytree(reference, run)
    before = json.loads((run / "run.json").read_text())
    (run / "run.json").unlink()
    simulate(load_config(small_config), run, resume=True, progress=False)
    after = json.loads((run / "run.json").read_text())
    assert after["steps_total"] == before["steps_total"]
    assert after["taps_done"] == before["taps_done"] == 5
    assert (run / "taps.csv").read_bytes() == (reference / "taps.csv").read_bytes()


def test_a_run_recorded_before_the_rattler_rule_resumes_as_the_plain_rule(tmp_path):
    """run.json without ``rattler_contacts``: the run was made with the plain rule, so it
    continues under ``rattler_contacts = 0`` as an unbroken run does, and the default
    (the rattler rule) is refused by name."""
    plain = dict(SMALL, equilibrium={"max_settle_time": 8.0, "rattler_contacts": 0})
    short = from_dict(dict(plain, protocol={"segments": [{"gamma": 4.9, "nu": 0.5, "taps": 2}]}))
    longer = from_dict(dict(plain, protocol={"segments": [{"gamma": 4.9, "nu": 0.5, "taps": 3}]}))
    direct = tmp_path / "direct"
    simulate(longer, direct, progress=False)
    old = tmp_path / "old"
    simulate(short, old, progress=False)
    # As a run written before the field existed: its record lacks both rattler fields.
    run_json = old / "run.json"
    meta = json.loads(run_json.read_text())
    for key in ("rattler_contacts", "rattler_speed"):
        del meta["config"]["equilibrium"][key]
    run_json.write_text(json.dumps(meta))
    with np.load(old / "checkpoint.npz") as data:
        arrays = dict(data)
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(old / "checkpoint.npz", **arrays)
    default = from_dict(dict(SMALL, protocol=longer.to_dict()["protocol"]))
    with pytest.raises(InputError, match=r"config\.equilibrium\.rattler_contacts: .*0 there, "
                                         r"2 now"):
        simulate(default, old, resume=True, progress=False)
    simulate(longer, old, resume=True, progress=False)
    assert (old / "taps.csv").read_bytes() == (direct / "taps.csv").read_bytes()
