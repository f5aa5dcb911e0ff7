"""Seeded packings and synthetic photos shared by the imaging tests.

Scenes are small (a 10 mm cell, ~150 beads, 0.2-0.3 MPix) so the whole suite
runs in well under two minutes on two cores; the full 28 mm, 900-bead cell is
the benchmark's job (benchmarks/imaging_accuracy.py).
"""

import functools

import numpy as np
import pytest

from imaging import synthetic

CELL_MM = 10.0
N_BEADS = 150


@functools.lru_cache(maxsize=None)
def _packing(n, width, gap, seed):
    return synthetic.dense_packing(n, width, gap_mm=gap, seed=seed)


@pytest.fixture
def packing():
    """``packing(n=150, width=10.0, gap=1.15, seed=1) -> (x_mm, y_mm, z_mm)`` (cached)."""

    def make(n=N_BEADS, width=CELL_MM, gap=1.15, seed=1):
        return tuple(a.copy() for a in _packing(n, width, gap, seed))

    return make


@pytest.fixture
def photo(packing):
    """``photo(style="front", px_per_mm=26.0, seed=1, **render_kw) -> (image, truth)``.

    The packing is seeded by ``seed`` too; the window margin is 2 mm so a
    10 mm cell keeps a 6 mm wide window.
    """

    def make(style="front", px_per_mm=26.0, seed=1, n=N_BEADS, width=CELL_MM, gap=1.15,
             **kw):
        x, y, z = packing(n, width, gap, seed)
        kw.setdefault("margin_mm", 2.0)
        return synthetic.render(x, y, 1.0, width, z_mm=z, style=style, px_per_mm=px_per_mm,
                                seed=seed + 100, **kw)

    return make


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def chessboard():
    """The chessboard-photo renderer of ``_chessboard.py`` (a known camera, no OpenCV
    projection), as a module."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "tapbed_test_chessboard", Path(__file__).with_name("_chessboard.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _walls_alone_in_doubt(status, error):
    # ok, or a warning only that phi_err passes 5e-4 by its scale part.
    return status == "ok" or (status == "warning" and error.startswith("phi uncertain by")
                              and "(its scale part" in error and ";" not in error)


@pytest.fixture
def walls_alone_in_doubt():
    """Whether a result is ok but for the walls' edge error.

    A 12 mm cell's rig photo at 24 px per bead has a phi_err of ~5.5e-4 from
    its walls alone (`imaging._frame.WALL_EDGE_ERR_PX`: 0.057 px a wall over
    288 px between them put phi's scale part at 4.8e-4), however good its
    beads: such a photo is a warning that says so. Called with
    ``(status, error)``.
    """
    return _walls_alone_in_doubt
