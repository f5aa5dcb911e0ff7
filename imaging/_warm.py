"""Compile the compiled parts of the pipeline once, before worker processes start."""

from acquisition import sigint_deferred

from . import synthetic
from ._pipeline import ProcessConfig, process_image

__all__ = ["warm_up"]


def warm_up():
    """Render and process a tiny synthetic photo, compiling (or loading) every kernel.

    A driver calls this before it starts worker processes: numba's cache is not
    safe against several processes compiling the same function into it at once
    (numba issue 4807, a crash of the worker), while loading a finished cache is.
    A Ctrl-C during the loading is held until it ends (`sigint_deferred`).
    """
    with sigint_deferred():
        x, y, _ = synthetic.dense_packing(120, 8.0, seed=0)
        image, _ = synthetic.render(x, y, 1.0, 8.0, cell_height_mm=20.0, px_per_mm=20.0,
                                    seed=0, margin_mm=2.0)
        process_image(image, ProcessConfig(cell_width_mm=8.0, margin_mm=2.0))
