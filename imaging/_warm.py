"""Compile the compiled parts of the pipeline once, before worker processes start."""

import functools

from acquisition import sigint_deferred

from . import synthetic, synthetic_rig
from ._pipeline import ProcessConfig, process_image

__all__ = ["warm_up"]


@functools.cache
def warm_up():
    """Process two tiny synthetic photos, compiling (or loading) every kernel, once per process.

    A driver calls this before it starts worker processes, and before it fits
    a run's frame: numba's cache is not safe against several processes
    compiling the same function into it at once (numba issue 4807, a crash of
    the worker), while loading a finished cache is. One photo is cropped to the
    cell, one shows the whole cell as a rig's camera does (walls, floor, lens):
    the two paths run different kernels. A Ctrl-C during the loading is held
    until it ends (`sigint_deferred`).
    """
    with sigint_deferred():
        config = ProcessConfig(cell_width_mm=8.0, margin_mm=2.0)
        x, y, z = synthetic.dense_packing(120, 8.0, seed=0)
        image, _ = synthetic.render(x, y, 1.0, 8.0, cell_height_mm=20.0, px_per_mm=20.0,
                                    seed=0, margin_mm=2.0)
        process_image(image, config)
        image, _ = synthetic_rig.render_rig(x, y, 1.0, z, cell_width_mm=8.0, px_per_mm=12.0,
                                            seed=0, margin_mm=2.0)
        process_image(image, config)
