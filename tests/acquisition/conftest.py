"""Factories for run folders built from synthetic traces."""

import numpy as np
import pytest
import tomli_w

from acquisition import synthetic_trace

VALID_RUN = {
    "cell": {"width_mm": 28.0, "height_mm": 150.0, "gap_mm": 1.15},
    "beads": {"diameter_mm": 1.0, "count": 900},
    "pulse": {"nu_hz": 30.0, "gamma": 10.0, "shape": "half-sine"},
    "camera": {"px_per_mm": 20.0},
    "window": {"margin_mm": 4.0},
    "accelerometer": {"units": "g"},
}
"""The paper's cell: 28 mm x 150 mm, gap 1.15 d, 900 beads of 1 mm, nu = 30 Hz."""


def write_trace(path, t, a):
    np.savetxt(path, np.column_stack([t, a]), delimiter=",", header="t_s,a", comments="")


@pytest.fixture
def valid_run():
    """A deep copy of `VALID_RUN` to modify."""
    return {table: dict(values) for table, values in VALID_RUN.items()}


@pytest.fixture
def make_run(tmp_path):
    """``make_run(name, config=None, photos=taps, traces=taps, gamma=..., nu=...)`` -> folder.

    Photos are empty files (loading a run does not open them); traces are
    `synthetic_trace` at 2% noise, seeded by the tap number.
    """

    def make(name="run", config=None, photos=range(1, 6), traces=range(1, 6), gamma=None,
             nu=None):
        config = config or {table: dict(values) for table, values in VALID_RUN.items()}
        folder = tmp_path / name
        (folder / "images").mkdir(parents=True)
        (folder / "run.toml").write_text(tomli_w.dumps(config))
        for tap in photos:
            (folder / "images" / f"tap_{tap:04d}.png").touch()
        if traces is not None:
            (folder / "accel").mkdir()
            for tap in traces:
                t, a = synthetic_trace(gamma or config["pulse"]["gamma"],
                                       nu or config["pulse"]["nu_hz"], seed=tap)
                write_trace(folder / "accel" / f"tap_{tap:04d}.csv", t, a)
        return folder

    return make
