"""Ctrl-C held back while numba loads or compiles kernels.

A KeyboardInterrupt raised inside numba's compiler or cache loader can leave
an LLVM object half closed; its finalizer then fails when the garbage
collector or the interpreter's exit reaches it, and prints a traceback after
the command's own "interrupted" line. The few seconds of loading are
therefore run with SIGINT held, and the interrupt is delivered once they end.
"""

import contextlib
import signal
import threading

__all__ = ["sigint_deferred"]


@contextlib.contextmanager
def sigint_deferred():
    """Hold SIGINT (Ctrl-C) for the ``with`` block, then deliver it if it came.

    Outside the main thread, where Python runs no signal handler, the block
    runs as it is. A process that ignores SIGINT (a pool worker) still ignores
    it afterwards.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        # None: a handler installed outside Python; the default is the nearest.
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)
        if caught:
            signal.raise_signal(signal.SIGINT)
