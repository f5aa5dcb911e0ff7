"""``tapbed simulate``: end to end, and one clear line with exit 2 for each bad input."""

import tracemalloc

import numpy as np
import pandas as pd
import pytest
import tomli_w

import sim
from acquisition import InputError, Protocol
from sim.config import (
    Deposition,
    Equilibrium,
    Integration,
    Material,
    Output,
    SimConfig,
    System,
    footprint,
    load_config,
)
from sim.sweep import load_sweep
from tapbed import _resources
from tapbed.cli import main
from tapbed.commands import simulate as simulate_cmd
from tapbed.commands import sweep as sweep_cmd


@pytest.fixture
def write(tmp_path):
    def _write(text, name="sim.toml"):
        path = tmp_path / name
        path.write_text(text)
        return path
    return _write


SMALL = ["--n-particles", "30", "--width", "5.39", "--taps", "2", "--quiet"]
# 30 disks, two taps and a settle cap of 5 sqrt(d/g): a run of a few seconds.
SMALL_TOML = ('seed = 3\n[system]\nn_particles = 30\nwidth = 5.39\n[equilibrium]\n'
              'max_settle_time = 5.0\n'
              '[protocol]\nsegments = [{gamma = 2.0, nu = 1.0, taps = 2}]\n')


def main_simulate(argv):
    return main(["simulate", *argv])


def one_line(capsys):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_simulate_flags_override_config(tmp_path, write):
    cfg = write('seed = 3\n[equilibrium]\nmax_settle_time = 5.0\n'
                '[protocol]\nsegments = [{gamma = 2.0, nu = 1.0, taps = 5}]\n')
    assert main_simulate(["--config", str(cfg), "--gamma", "4.9", *SMALL,
                          "-o", str(tmp_path / "o")]) == 0
    table = pd.read_csv(tmp_path / "o" / "taps.csv")
    assert table["gamma"].tolist() == [4.9, 4.9] and table["nu"].tolist() == [1.0, 1.0]


@pytest.mark.parametrize("argv, field", [
    (["--nu", "0"], "nu"),
    (["--nu", "-2"], "nu"),
    (["--gamma", "-1"], "gamma"),
    (["--n-particles", "0"], "system.n_particles"),
    (["--width", "1.5"], "system.width"),
    (["--mu", "-0.1"], "material.mu"),
])
def test_bad_flags_are_one_line_exit_2(argv, field, tmp_path, capsys):
    assert main_simulate([*argv, "-o", str(tmp_path / "o")]) == 2
    assert field in one_line(capsys)


@pytest.mark.parametrize("text, field", [
    ("[integration]\ndt = 0.01\n", "integration.dt"),
    ("[material]\nmuu = 0.4\n", "did you mean 'mu'"),
    ("[sytem]\nn_particles = 3\n", "did you mean 'system'"),
    ("[material\nmu = 0.4\n", "not valid TOML"),
    ("[protocol]\nsegments = [{gamma = 4.9, nu = -1.0, taps = 3}]\n", "protocol.segments[0].nu"),
    ('[material]\ntangential = "sticky"\n', "material.tangential"),
    ("[protocol]\nsegments = [{gamma = 4.9, nu = 0.5}]\n", "protocol.segments[0].taps: missing"),
    ("[protocol]\nsegments = [{gamma = 4.9, nu = 0.5, tapz = 3}]\n",
     "protocol.segments[0].tapz: unknown key (did you mean 'taps'?)"),
    ("[protocol]\nsegmens = []\n", "protocol.segmens: unknown key (did you mean 'segments'?)"),
    ("[equilibrium]\nrattler_speed = 1e-4\n",
     "equilibrium.rattler_speed: expected a speed >= 0.001"),
    ("[equilibrium]\nrattler_contacts = 1.5\n", "equilibrium.rattler_contacts: expected a number"),
])
def test_bad_config_names_file_and_field(text, field, write, tmp_path, capsys):
    cfg = write(text)
    assert main_simulate(["--config", str(cfg), "-o", str(tmp_path / "o")]) == 2
    err = one_line(capsys)
    assert field in err and "sim.toml" in err and "Segment.__init__" not in err


def test_missing_config_file(tmp_path, capsys):
    assert main_simulate(["--config", str(tmp_path / "nope.toml"), "-o", str(tmp_path)]) == 2
    assert "nope.toml: missing; expected a simulation config" in one_line(capsys)


BAD_SEGMENTS = [
    ({"gamma": 4.9, "nu": 0.5, "tapz": 3}, "tapz"),
    ({"gamma": 4.9, "nu": 0.5}, "taps"),
    ({"gamma": 4.9, "nu": 0.0, "taps": 3}, "nu"),
    ({"gamma": "high", "nu": 0.5, "taps": 3}, "gamma"),
    ({"gamma": 4.9, "nu": 0.5, "taps": 2.5}, "taps"),
]


@pytest.mark.parametrize("segment, key", BAD_SEGMENTS)
def test_simulate_and_sweep_reject_a_bad_segment_in_the_same_words(segment, key, tmp_path,
                                                                   capsys):
    sim_toml = tmp_path / "sim.toml"
    sim_toml.write_text(tomli_w.dumps({"protocol": {"segments": [segment]}}))
    sweep_toml = tmp_path / "sweep.toml"
    sweep_toml.write_text(tomli_w.dumps({"sweep": {"protocols": [
        {"name": "h", "segments": [segment]}]}}))
    with pytest.raises(InputError) as simulate_err:
        load_config(sim_toml)
    with pytest.raises(InputError) as sweep_err:
        load_sweep(sweep_toml)
    assert simulate_err.value.field == f"protocol.segments[0].{key}"
    assert sweep_err.value.field == f"sweep.protocols[0].segments[0].{key}"
    assert simulate_err.value.expected == sweep_err.value.expected
    # And through the commands, one line each that ends in those same words.
    assert main_simulate(["--config", str(sim_toml), "-o", str(tmp_path / "s")]) == 2
    from_simulate = one_line(capsys)
    assert main(["sweep", str(sweep_toml), "-o", str(tmp_path / "w")]) == 2
    from_sweep = one_line(capsys)
    words = f"segments[0].{key}: {simulate_err.value.expected}"
    assert from_simulate.endswith(words) and from_sweep.endswith(words)


def test_parsed_configs_are_the_dataclasses_they_name(write):
    # Every key of DESIGN section 8 set, ints where floats are meant: the
    # reader must build exactly these objects (TOML's 7 is the width 7.0).
    cfg = load_config(write(
        "seed = 7\n[system]\nn_particles = 64\nwidth = 7\npolydispersity = 0.1\n"
        "[material]\nmu = 0\nk_n = 200000\ngamma_n = 300\nk_s_ratio = 0.3\ngamma_s = 100\n"
        "tangential = 'truncated'\n[integration]\ndt = 5e-5\nskin = 0.2\nmax_overlap = 0.2\n"
        "[equilibrium]\nhold_time = 0\nspeed_tol = 1e-2\nmax_settle_time = 20\n"
        "[deposition]\nspacing = 2\nmax_speed = 0\n[output]\nsnapshots = 3\n"
        "[protocol]\nsegments = [{gamma = 4, nu = 1, taps = 2}, "
        "{gamma = 61.5, nu = 0.5, taps = 3.0}]\n"))
    want = SimConfig(
        seed=7, system=System(64, 7.0, 1.0, 0.1),
        material=Material(0.0, 2.0e5, 300.0, 0.3, 100.0, "truncated"),
        integration=Integration(5e-5, 0.2, 0.2), equilibrium=Equilibrium(0.0, 1e-2, 20.0),
        deposition=Deposition(2.0, 0.0), output=Output(3),
        protocol=Protocol.from_list([{"gamma": 4.0, "nu": 1.0, "taps": 2},
                                     {"gamma": 61.5, "nu": 0.5, "taps": 3}]))
    assert cfg == want
    assert isinstance(cfg.system.width, float) and isinstance(cfg.material.mu, float)
    assert isinstance(cfg.protocol.segments[1].taps, int)
    assert load_config(write("")) == SimConfig()


def test_defaults_are_the_papers():
    cfg = SimConfig()
    assert (cfg.system.n_particles, cfg.system.width) == (512, 13.39)
    m = cfg.material
    assert (m.mu, m.k_n, m.gamma_n, m.k_s_ratio, m.gamma_s, m.tangential) == (
        0.5, 1.0e5, 300.0, 2.0 / 7.0, 200.0, "paper")
    assert cfg.integration.dt == 1.0e-4


# --- class: a run that cannot fit is refused before any work, a long one announced ---

def test_too_many_disks_is_refused_before_any_work(tmp_path, capsys):
    # 1e10 disks need terabytes: no machine running the tests has that.
    out = tmp_path / "o"
    assert main_simulate(["--n-particles", str(10 ** 10), "-o", str(out), "--quiet"]) == 2
    err = one_line(capsys)
    assert "--n-particles" in err and "system.n_particles" in err and "GB of memory" in err
    assert not out.exists() or not any(out.iterdir())


def test_too_many_disks_in_a_config_names_the_file(write, tmp_path, capsys):
    cfg = write(f"[system]\nn_particles = {10 ** 10}\n")
    assert main_simulate(["--config", str(cfg), "-o", str(tmp_path / "o")]) == 2
    err = one_line(capsys)
    assert "sim.toml" in err and "system.n_particles" in err


def test_the_memory_estimate_covers_the_state(monkeypatch, capsys):
    # The estimate must not fall short of what the state really holds, nor
    # overstate it by more than the deposit's temporaries it also counts.
    n = 20000
    cfg = SimConfig().replace(system={"n_particles": n})
    memory, _ = footprint(cfg)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0.5, 12.8, n), np.arange(n) * 1.5 / 9
    tracemalloc.start()
    try:
        sim.State.new(x, y, np.ones(n), np.ones(n), 13.39, 0.3, 0.25)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= memory <= 2 * peak
    # Refused exactly when the estimate exceeds what is available.
    monkeypatch.setattr(_resources, "available_memory", lambda: memory * 0.99)
    with pytest.raises(InputError, match="system.n_particles: 20000 disks need about"):
        simulate_cmd.check_resources(cfg, "--n-particles")
    monkeypatch.setattr(_resources, "available_memory", lambda: memory * 1.01)
    simulate_cmd.check_resources(cfg, "--n-particles")


def test_a_sweep_whose_workers_cannot_fit_is_refused_before_it_starts(monkeypatch, tmp_path,
                                                                      capsys):
    # Two grid tasks of 20000 disks: two workers hold two states at once.
    sweep_toml = tmp_path / "sweep.toml"
    sweep_toml.write_text(tomli_w.dumps({
        "base": {"system": {"n_particles": 20000}},
        "sweep": {"gamma": [5.0], "nu": [0.5], "runs": 2, "equilibration_taps": 0,
                  "measured_taps": 1}}))
    one, _ = footprint(SimConfig().replace(system={"n_particles": 20000}))
    monkeypatch.setattr(_resources, "available_memory", lambda: 1.5 * one)
    out = tmp_path / "sweep"
    assert main(["sweep", str(sweep_toml), "-o", str(out), "--workers", "2", "--quiet"]) == 2
    err = one_line(capsys)
    assert str(sweep_toml) in err and "base.system.n_particles" in err
    assert "2 tasks at once" in err and "at most 1 workers" in err
    assert not out.exists()
    sweep_cmd.check_memory(sweep_toml, 1)


def test_a_long_deposit_is_announced_in_one_line(capsys):
    # 200000 disks in the paper's box start up to 33000 d high: the fall
    # alone is sqrt(2 h) / dt = 2.6e6 steps, hours at any speed we reach.
    cfg = SimConfig().replace(system={"n_particles": 200000})
    _, steps = footprint(cfg)
    assert steps == pytest.approx(np.sqrt(2 * (-(-200000 // 9) + 1) * 1.5) / 1e-4)
    simulate_cmd.check_resources(cfg, None)
    err = one_line(capsys)
    assert "warning: 200000 disks: the deposit alone is at least" in err and " h at " in err
    simulate_cmd.check_resources(SimConfig(), None)
    assert capsys.readouterr().err == ""


# --- class: resuming ---

def test_resume_of_a_missing_folder_is_an_error(tmp_path, capsys):
    out = tmp_path / "nowhere"
    assert main_simulate([*SMALL, "--resume", "-o", str(out)]) == 2
    err = one_line(capsys)
    assert "nowhere" in err and "--resume" in err and "holds no run" in err
    assert not out.exists()


def test_resume_defaults_to_the_folders_config_and_names_a_differing_key(write, tmp_path,
                                                                         capsys):
    out = tmp_path / "run"
    assert main_simulate(["--config", str(write(SMALL_TOML)), "--quiet", "-o", str(out)]) == 0
    first = (out / "taps.csv").read_bytes()
    # No --config and no flag but --taps: the run's own config, one tap more.
    assert main_simulate(["--resume", "--taps", "3", "--quiet", "-o", str(out)]) == 0
    table = pd.read_csv(out / "taps.csv")
    assert len(table) == 3 and (table["gamma"] == 2.0).all() and (table["nu"] == 1.0).all()
    assert (out / "taps.csv").read_bytes().startswith(first)
    capsys.readouterr()
    # A flag that changes the physics: refused, naming the key and both values.
    assert main_simulate(["--resume", "--mu", "0.3", "--quiet", "-o", str(out)]) == 2
    err = one_line(capsys)
    assert "run.json: config.material.mu: the run in this folder has a different config: " \
           "0.5 there, 0.3 now" in err
