"""``tapbed simulate``: end to end, and one clear line with exit 2 for each bad input."""

import argparse

import pandas as pd
import pytest

from tapbed.cli import main
from tapbed.commands import simulate as simulate_cmd


def cli(argv):
    """Run the simulate sub-command through its own parser."""
    parser = argparse.ArgumentParser(prog="tapbed")
    simulate_cmd.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["simulate", *argv])
    return args.func(args)


@pytest.fixture
def write(tmp_path):
    def _write(text, name="sim.toml"):
        path = tmp_path / name
        path.write_text(text)
        return path
    return _write


SMALL = ["--n-particles", "30", "--width", "5.39", "--taps", "2", "--quiet"]


def test_simulate_flags_override_config(tmp_path, write):
    cfg = write('seed = 3\n[equilibrium]\nmax_settle_time = 5.0\n'
                '[protocol]\nsegments = [{gamma = 2.0, nu = 1.0, taps = 5}]\n')
    assert cli(["--config", str(cfg), "--gamma", "4.9", *SMALL, "-o", str(tmp_path / "o")]) == 0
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
    status = main_simulate([*argv, "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert len(err.splitlines()) == 1 and field in err, err


@pytest.mark.parametrize("text, field", [
    ("[integration]\ndt = 0.01\n", "integration.dt"),
    ("[material]\nmuu = 0.4\n", "did you mean 'mu'"),
    ("[sytem]\nn_particles = 3\n", "did you mean 'system'"),
    ("[material\nmu = 0.4\n", "malformed TOML"),
    ("[protocol]\nsegments = [{gamma = 4.9, nu = -1.0, taps = 3}]\n", "protocol.segments"),
    ('[material]\ntangential = "sticky"\n', "material.tangential"),
])
def test_bad_config_names_file_and_field(text, field, write, tmp_path, capsys):
    cfg = write(text)
    status = main_simulate(["--config", str(cfg), "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert len(err.splitlines()) == 1 and field in err and "sim.toml" in err, err


def test_missing_config_file(tmp_path, capsys):
    assert main_simulate(["--config", str(tmp_path / "nope.toml"), "-o", str(tmp_path)]) == 2
    assert "not found" in capsys.readouterr().err


def main_simulate(argv):
    return main(["simulate", *argv])
