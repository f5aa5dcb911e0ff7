"""Pool workers that end when their parent does.

A ``kill -9`` of ``tapbed process`` or ``tapbed sweep`` gives the parent no
chance to stop its pool; its workers, re-parented to init, would go on
computing results nobody collects. `watch_parent`, called in each worker's
initializer, makes the worker exit shortly after its parent is gone.
"""

import os
import signal
import threading
import time

__all__ = ["POLL_SECONDS", "ignore_sigint_and_watch_parent", "watch_parent"]

POLL_SECONDS = 0.5
"""How often a worker checks that its parent is alive [s]: the latency of the exit."""


def _watch(parent_pid, poll_s):
    while True:
        time.sleep(poll_s)
        # A dead parent's children are re-parented (to init or a subreaper),
        # so the parent id changes; the original id can be reused by another
        # process, the parent id of this one cannot come back.
        if os.getppid() != parent_pid:
            os._exit(1)


def watch_parent(parent_pid=None, poll_s=POLL_SECONDS):
    """Exit this process (status 1, at once) when its parent process is gone.

    Parameters
    ----------
    parent_pid : int, optional
        The parent's process id; default the current parent (``os.getppid()``).
        Pass it from the parent (``initargs=(os.getpid(),)``): a spawned
        worker may start after its parent has died, when its current parent
        is already another process.
    poll_s : float
        Seconds between checks [s].

    Notes
    -----
    A daemon thread polls the parent id; it neither blocks the worker nor keeps
    it alive. The exit skips cleanup on purpose: the parent that would collect
    the results is gone, and every result file is written atomically, so a
    half-done one is never seen.
    """
    pid = os.getppid() if parent_pid is None else int(parent_pid)
    threading.Thread(target=_watch, args=(pid, float(poll_s)), name="watch-parent",
                     daemon=True).start()


def ignore_sigint_and_watch_parent(parent_pid=None):
    """Pool initializer: leave Ctrl-C to the parent, and exit when the parent dies.

    Ctrl-C sends SIGINT to the whole process group; a worker interrupted in
    the middle of a photo or a task would report the interruption as that
    item's failure. The parent stops the pool instead.

    Parameters
    ----------
    parent_pid : int, optional
        The parent's process id (see `watch_parent`).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_parent(parent_pid)
