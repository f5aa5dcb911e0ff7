"""Every command against hostile paths and configs: exit 2, one line naming the culprit.

Each case runs the real entry point (`tapbed.cli.main`) in this process, so
a traceback would surface here as the exception itself and fail the case.
The output-path cases give every command input it could otherwise work on:
the refusal must come first, before any work, and leave nothing behind.
"""

import os
import subprocess
import sys

import pytest
import tomli_w

from tapbed.cli import COMMANDS, main

RUN_TOML = {
    "cell": {"width_mm": 10.0, "height_mm": 150.0, "gap_mm": 1.15},
    "beads": {"diameter_mm": 1.0, "count": 150},
    "pulse": {"nu_hz": 30.0, "gamma": 10.0},
}
SWEEP_TOML = {
    "sweep": {"gamma": [4.9], "nu": [0.5], "runs": 1, "equilibration_taps": 0,
              "measured_taps": 1},
    "base": {"system": {"n_particles": 24, "width": 5.0},
             "equilibrium": {"max_settle_time": 5.0}},
}

# Each command with good input and the output folder as OUT.
COMMAND_LINES = {
    "demo": ["demo", "-o", "OUT"],
    "inspect": ["inspect", "RUN", "-o", "OUT"],
    "process": ["process", "RUN", "-o", "OUT", "--quiet"],
    "simulate": ["simulate", "--n-particles", "24", "--width", "5", "--taps", "1", "--quiet",
                 "-o", "OUT"],
    "sweep": ["sweep", "SWEEP", "-o", "OUT", "--quiet"],
    "report": ["report", "--sim", "RUN", "-o", "OUT"],
    "synth": ["synth", "--gamma", "4", "--nu-hz", "40", "--taps", "1", "--count", "20",
              "--quiet", "-o", "OUT"],
    "crosscheck": ["crosscheck", "-o", "OUT"],
    "watch": ["watch", "RUN", "-o", "OUT", "--idle-exit", "0", "--quiet"],
}


# Commands whose -o is a file, not a folder.
FILE_COMMAND_LINES = {
    "calibrate": ["calibrate", "RUN", "--pattern", "9x6", "--square-mm", "5", "-o", "OUT"],
}


def test_every_command_is_in_the_table():
    assert set(COMMAND_LINES) | set(FILE_COMMAND_LINES) == set(COMMANDS)


@pytest.fixture
def inputs(tmp_path):
    """Good inputs: a run folder (no photos yet) and a sweep config."""
    run = tmp_path / "run"
    (run / "images").mkdir(parents=True)
    (run / "run.toml").write_text(tomli_w.dumps(RUN_TOML))
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(tomli_w.dumps(SWEEP_TOML))
    return {"RUN": str(run), "SWEEP": str(sweep)}


def run_tapbed(argv, capsys):
    """``tapbed argv``: (exit status, its stderr as a list of lines)."""
    capsys.readouterr()
    status = main(argv)
    captured = capsys.readouterr()
    return status, captured.err.strip().splitlines()


def an_existing_file(tmp_path):
    path = tmp_path / "taken.txt"
    path.write_text("keep me\n")
    return path, "is a file"


def a_path_under_a_file(tmp_path):
    (tmp_path / "taken.txt").write_text("keep me\n")
    return tmp_path / "taken.txt" / "out", "lies under the file"


def a_place_the_system_refuses(tmp_path):
    # sysfs takes no new folders, not even from root.
    return "/sys/tapbed-hostile-test", "cannot be written here"


def refused_output(line, make_out, inputs, tmp_path, capsys):
    """Run ``line`` with the bad output ``make_out`` makes: (out, words, stderr lines), once
    it has exited 2 with one line and left the folder as it was."""
    out, words = make_out(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = [{**inputs, "OUT": str(out)}.get(word, word) for word in line]
    status, err = run_tapbed(argv, capsys)
    assert status == 2 and len(err) == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    return out, words, err


@pytest.mark.parametrize("make_out", [an_existing_file, a_path_under_a_file,
                                      a_place_the_system_refuses])
@pytest.mark.parametrize("command", list(COMMAND_LINES))
def test_bad_output_path_is_refused_first(command, make_out, inputs, tmp_path, capsys):
    out, words, err = refused_output(COMMAND_LINES[command], make_out, inputs, tmp_path, capsys)
    assert err[0].startswith(f"tapbed {command}: error: {out}: -o: {words}"), err
    if (tmp_path / "taken.txt").exists():
        assert (tmp_path / "taken.txt").read_text() == "keep me\n"
    assert not os.path.exists("/sys/tapbed-hostile-test")


def a_folder(tmp_path):
    (tmp_path / "taken").mkdir()
    return tmp_path / "taken", "is a folder"


def a_file_under_a_file(tmp_path):
    (tmp_path / "taken.txt").write_text("keep me\n")
    return tmp_path / "taken.txt" / "camera.toml", "lies under the file"


def a_file_in_no_folder(tmp_path):
    return tmp_path / "nowhere" / "camera.toml", "does not exist"


@pytest.mark.parametrize("make_out", [a_folder, a_file_under_a_file, a_file_in_no_folder,
                                      a_place_the_system_refuses])
@pytest.mark.parametrize("command", list(FILE_COMMAND_LINES))
def test_bad_output_file_is_refused_first(command, make_out, inputs, tmp_path, capsys):
    out, words, err = refused_output(FILE_COMMAND_LINES[command], make_out, inputs, tmp_path,
                                     capsys)
    assert err[0].startswith(f"tapbed {command}: error: {out}: -o: ") and words in err[0], err


# Configs that cannot be read as TOML, each with the words the line must hold.
BAD_CONFIGS = {
    "latin-1": ("[cell]\n# 20 \u00b0C in the lab\n".encode("latin-1"), "not UTF-8 text"),
    "binary": (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", "not UTF-8 text"),
    "malformed": (b"[cell\nwidth_mm = 3\n", "not valid TOML"),
    "folder": (None, "is a folder"),
}


def write_bad(path, kind):
    content, words = BAD_CONFIGS[kind]
    if path.is_file():
        path.unlink()
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    return words


@pytest.mark.parametrize("kind", list(BAD_CONFIGS))
@pytest.mark.parametrize("command", ["process", "inspect", "watch"])
def test_bad_run_toml(command, kind, inputs, tmp_path, capsys):
    run_toml = tmp_path / "run" / "run.toml"
    words = write_bad(run_toml, kind)
    argv = [{**inputs, "OUT": str(tmp_path / "out")}.get(w, w) for w in COMMAND_LINES[command]]
    status, err = run_tapbed(argv, capsys)
    assert status == 2 and len(err) == 1, err
    assert f"{run_toml}: {words}" in err[0], err


@pytest.mark.parametrize("kind", list(BAD_CONFIGS))
@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_bad_config_file(command, kind, inputs, tmp_path, capsys):
    config = tmp_path / "config.toml"
    words = write_bad(config, kind)
    out = str(tmp_path / "out")
    argv = (["simulate", "--config", str(config), "--quiet", "-o", out] if command == "simulate"
            else ["sweep", str(config), "--quiet", "-o", out])
    status, err = run_tapbed(argv, capsys)
    assert status == 2 and len(err) == 1, err
    assert err[0].startswith(f"tapbed {command}: error: {config}: {words}"), err


@pytest.mark.parametrize(("command", "text", "field"), [
    ("simulate", "[material]\nmu = 'high'\n", "material.mu: expected a friction coefficient"),
    ("simulate", "[system]\nn_particle = 30\n",
     "system.n_particle: unknown key (did you mean 'n_particles'?)"),
    ("simulate", "[protocol]\nsegments = [{gamma = 4.9, taps = 3}]\n",
     "protocol.segments[0].nu: missing"),
    ("sweep", "[sweep]\ngamma = [4.9]\nnu = [0.5]\nequilibration_taps = 0\nmeasured_taps = 1\n"
              "[base.material]\nmu = true\n", "base.material.mu: expected"),
    ("sweep", "[sweep]\nprotocols = [{name = 'h', segments = [{gama = 4.9, nu = 0.5, "
              "taps = 3}]}]\n", "sweep.protocols[0].segments[0].gama: unknown key"),
])
def test_malformed_configs_name_the_key(command, text, field, tmp_path, capsys):
    config = tmp_path / "config.toml"
    config.write_text(text)
    out = str(tmp_path / "out")
    argv = (["simulate", "--config", str(config), "--quiet", "-o", out] if command == "simulate"
            else ["sweep", str(config), "--quiet", "-o", out])
    status, err = run_tapbed(argv, capsys)
    assert status == 2 and len(err) == 1, err
    assert f"{config}: {field}" in err[0], err


def test_through_the_console_no_traceback(tmp_path):
    # The same refusal from a fresh interpreter, as a user meets it.
    config = tmp_path / "config.toml"
    write_bad(config, "latin-1")
    done = subprocess.run([sys.executable, "-m", "tapbed", "simulate", "--config", str(config),
                           "-o", str(tmp_path / "out")], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == [
        f"tapbed simulate: error: {config}: not UTF-8 text (byte 0xb0 on line 2); TOML files "
        "are UTF-8: save it as UTF-8"]
