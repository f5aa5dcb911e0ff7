"""Pool workers end when their parent is killed outright (``kill -9``)."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from acquisition._parent import POLL_SECONDS

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(),
                                reason="reads process states from /proc (Linux)")


def alive(pid):
    """True while ``pid`` runs: not gone and not a zombie waiting to be reaped."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def children(pid):
    """Process ids whose parent is ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def wait_until(condition, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.1)
    return condition()


def assert_orphans_exit(parent, workers):
    """Kill ``parent`` with SIGKILL; every one of ``workers`` must exit by itself soon after."""
    assert workers and all(alive(w) for w in workers)
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    # One poll period, plus the scheduling delays of a loaded machine.
    assert wait_until(lambda: not any(alive(w) for w in workers), 10 * POLL_SECONDS + 5), \
        [w for w in workers if alive(w)]


@pytest.mark.parametrize("context", ["fork", "spawn"])
def test_pool_workers_exit_when_the_parent_is_killed(context):
    script = textwrap.dedent(f"""
        import multiprocessing, os, sys, time
        from concurrent.futures import ProcessPoolExecutor
        from acquisition._parent import ignore_sigint_and_watch_parent

        if __name__ == "__main__":
            pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("{context}"),
                                       initializer=ignore_sigint_and_watch_parent,
                                       initargs=(os.getpid(),))
            pool.submit(os.getpid).result()
            for _ in range(2):
                pool.submit(time.sleep, 600)
            print("ready", flush=True)
            time.sleep(600)
    """)
    with subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                          text=True) as parent:
        try:
            assert parent.stdout.readline().strip() == "ready"
            assert wait_until(lambda: len(children(parent.pid)) >= 2, 30)
            assert_orphans_exit(parent, children(parent.pid))
        finally:
            if parent.poll() is None:
                parent.kill()
