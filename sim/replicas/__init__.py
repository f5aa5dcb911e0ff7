"""The batched engine: many independent tapped beds at once, on a GPU through NVIDIA Warp.

Every replica is a whole `sim` run (its own seed, deposition and protocol) of
the same bed and contact law. The device steps all of them together, a thread
per disk, and each replica walks its own protocol by itself: pulse, flight and
settling, the equilibrium criterion of `sim._verlet` (the contact network held
``hold_time``, every disk slower than ``speed_tol`` and every rattler than
``rattler_speed``, checked every 16 steps), the end of the tap, the next tap.
No replica waits for another, and the host only reads the ended taps back in
batches, measures them with `sim.measure` (the same function as the numba
core's) and writes the same run folders as `sim.simulate`
(`sim.replicas.runs`).

The physics is `sim.contact`'s law (the paper's Eq. 2 by default, or
"truncated") with `sim._forces`'s walls (disks of infinite radius) and
`sim._verlet`'s velocity Verlet with the half-sine box motion, in float64
(`sim.replicas.kernels`); from the same state it gives the numba core's
trajectory to rounding.

Backend: NVIDIA Warp, chosen by measurement. Both candidates run the same
kernel code on the CPU for tests; one element-wise float64 kernel of 2048
threads, timed on this project's 2-core machine (loaded), ran 2.9e8
thread-steps/s on Warp's CPU device and 1.5e3 thread-steps/s in numba-cuda's
simulator, which interprets every thread in Python: a tap of a 24-disk bed
(~1e6 disk-steps) takes seconds on the one and ten minutes on the other, so
only Warp makes CPU tests of the real kernels possible. Warp is also a
maintained NVIDIA package with one wheel for CPU and CUDA and a kernel cache.

Warp is an optional extra (``pip install 'tapbed[gpu]'``) and is imported only
when the engine is used: `resolve_device` says in one line what is missing.
"""

import contextlib
import os
import sys
import tempfile

from acquisition import InputError

__all__ = ["WARP_VERSION", "resolve_device"]

WARP_VERSION = "1.20.1"
"""The Warp release the engine is written and tested against (the ``gpu`` extra pins it)."""


@contextlib.contextmanager
def _quiet_stderr():
    # Warp's native library reports a missing CUDA driver on file descriptor 2
    # as it starts; that is the expected case on a machine without a GPU, and
    # `resolve_device` says it in its own line instead.
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def resolve_device(option="--device gpu", notice=True):
    """The Warp device the engine runs on: ``"cuda:0"``, or ``"cpu"`` without a GPU.

    Parameters
    ----------
    option : str
        What asked for the engine, named in the messages.
    notice : bool
        Print a one-line notice on stderr when falling back to the CPU device.

    Raises
    ------
    acquisition.InputError
        Warp is not installed.
    """
    try:
        import warp as wp
    except ImportError:
        raise InputError(option, None, "needs NVIDIA Warp, which is not installed: "
                                       "pip install 'tapbed[gpu]'") from None
    wp.config.log_level = wp.LOG_WARNING
    with _quiet_stderr():
        wp.init()
    if wp.is_cuda_available():
        return "cuda:0"
    if notice:
        print(f"tapbed: {option}: no CUDA GPU found, running the replicas on Warp's CPU "
              "device (slow)", file=sys.stderr)
    return "cpu"
