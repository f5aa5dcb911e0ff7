"""The cross-check scenes pass, the table's verdicts can fail, the command writes its files."""

import argparse
import math

import pytest

from sim import crosscheck
from tapbed.commands import crosscheck as command


def test_check_fails_outside_tolerance():
    assert crosscheck.check("s", "q", 1.0, 1.0, 1.0, 0.01, "abs", "").passed
    assert not crosscheck.check("s", "q", 1.1, 1.0, 1.0, 0.01, "abs", "").passed
    assert not crosscheck.check("s", "q", 1.0, 1.5, math.nan, 0.1, "rel", "").passed
    assert not crosscheck.check("s", "q", math.nan, math.nan, 1.0, 0.1, "abs", "").passed
    assert not crosscheck.check("s", "q", 0.995, math.nan, 1.0, 0.01, "below", "").passed


@pytest.mark.parametrize("scene", ["drop", "incline", "column", "oblique"])
def test_scene_passes(scene):
    result = crosscheck.SCENES[scene]()
    failed = [c for c in result.checks if not c.passed]
    assert not failed, crosscheck.format_table(failed)


def test_small_pile_passes():
    result = crosscheck.pile(n=12, width=3.39, duration=10.0)
    failed = [c for c in result.checks if not c.passed]
    assert not failed, crosscheck.format_table(failed)


def test_command_writes_table_and_figures(tmp_path, monkeypatch):
    monkeypatch.setattr(command, "run_all", lambda out, pile_kwargs=None: crosscheck.run_all(
        out, scenes=["column", "oblique"]))
    parser = argparse.ArgumentParser()
    command.register(parser.add_subparsers())
    args = parser.parse_args(["crosscheck", "-o", str(tmp_path)])
    assert args.func(args) == 0
    assert (tmp_path / "crosscheck.csv").read_text().startswith("scene,quantity,tapbed")
    assert len(list(tmp_path.glob("*.png"))) == 2
