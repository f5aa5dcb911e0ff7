"""``tapbed inspect`` end to end on run folders in a temporary directory."""

from functools import partial

import pandas as pd
import pytest

from acquisition import InputError
from tapbed.cli import parse_args

parse = partial(parse_args, "inspect")


def test_writes_pulses_csv_into_the_run_folder(make_run, capsys):
    folder = make_run(photos=[1, 2, 3, 4, 6], traces=[1, 2, 3, 4, 5])
    args = parse(str(folder))
    assert args.func(args) == 0
    frame = pd.read_csv(folder / "pulses.csv", keep_default_na=False)
    assert list(frame.columns) == ["tap", "gamma", "nu", "clipped", "status", "error"]
    assert frame.tap.tolist() == [1, 2, 3, 4, 5] and set(frame.status) == {"ok"}
    # 2% noise, 30 Hz, 10 kHz: sd(Gamma) <= 2 * 0.22% (see test_trace); 5 sd is 2.2%.
    assert (abs(frame.gamma - 10.0) < 0.22).all() and (abs(frame.nu - 30.0) < 0.66).all()
    out = capsys.readouterr().out
    assert "commanded  Gamma 10   nu 30 Hz" in out
    assert "5 ok, 0 clipped, 0 error" in out
    assert "accel/: 1 trace(s) without a photo: taps 5" in out
    assert "images/: 1 tap(s) missing from the numbering 1-6: 5" in out
    assert not [p for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_output_dir_and_several_runs(make_run, tmp_path, capsys):
    a = make_run("a", traces=[1, 2])
    b = make_run("b", photos=[1], traces=None)
    args = parse(str(a), str(b), "-o", str(tmp_path / "out"))
    assert args.func(args) == 0
    assert len(pd.read_csv(tmp_path / "out" / "a" / "pulses.csv")) == 2
    assert len(pd.read_csv(tmp_path / "out" / "b" / "pulses.csv")) == 0
    assert not (a / "pulses.csv").exists()
    assert "no accelerometer traces" in capsys.readouterr().out


def test_errors_per_tap_are_summarised(make_run, capsys):
    folder = make_run(traces=[1, 2, 3])
    (folder / "accel" / "tap_0002.csv").write_text("t_s,a\n")
    args = parse(str(folder))
    assert args.func(args) == 0
    frame = pd.read_csv(folder / "pulses.csv", keep_default_na=False)
    assert frame.status.tolist() == ["ok", "error", "ok"]
    assert frame.gamma[1] == ""
    assert "tap 2: " in capsys.readouterr().out


def test_bad_run_toml_stops_before_writing(make_run, valid_run):
    good = make_run("good", traces=[1])
    valid_run["pulse"]["nu_hz"] = -30.0
    bad = make_run("bad", config=valid_run, traces=None)
    args = parse(str(good), str(bad))
    with pytest.raises(InputError, match=r"bad/run.toml: pulse.nu_hz: expected a number > 0 Hz"):
        args.func(args)
    assert not (good / "pulses.csv").exists()


def test_same_run_names_with_output_dir(make_run, tmp_path):
    a = make_run("x/run", traces=None)
    b = make_run("y/run", traces=None)
    args = parse(str(a), str(b), "-o", str(tmp_path / "out"))
    with pytest.raises(InputError, match="run appears twice"):
        args.func(args)


def test_every_problem_line_names_its_file(make_run, capsys):
    folder = make_run(photos=[1, 2, 4], traces=[1, 2, 3])
    (folder / "accel" / "tap_0002.csv").write_text("t_s,a\n" + "".join(
        f"{k / 1e4},0.05\n" for k in range(2500)))  # a flat trace: no pulse, nothing clipped
    (folder / "accel" / "tap_0001.csv").write_text("t_s,a\n")
    args = parse(str(folder))
    assert args.func(args) == 0
    frame = pd.read_csv(folder / "pulses.csv", keep_default_na=False)
    assert frame.status.tolist() == ["error", "error", "ok"]
    assert not frame.clipped[1]
    lines = [ln for ln in capsys.readouterr().out.splitlines()
             if ln.startswith(("  tap ", "  problem: "))]
    assert len(lines) == 5  # two failed traces; a gap, an orphan trace, a photo without one
    for line in lines:
        assert str(folder) in line, line
    assert any(f"tap 2: {folder / 'accel' / 'tap_0002.csv'}: no " in ln for ln in lines), lines
