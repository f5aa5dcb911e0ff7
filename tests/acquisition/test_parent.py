"""Pool workers end when their parent is killed outright (``kill -9``).

The helper on a bare pool (fork and spawn), and the pools of ``tapbed
process`` and ``tapbed sweep`` killed while their workers are busy.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import tomli_w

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


def assert_orphans_exit(parent, workers, start_s=0.0):
    """Kill ``parent`` with SIGKILL; every one of ``workers`` must exit by itself soon after.

    ``start_s``: how long a worker may still be starting up (importing) [s];
    it notices its parent is gone once it has started.
    """
    assert workers and all(alive(w) for w in workers)
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    # One poll period, plus the scheduling delays of a loaded machine.
    limit = start_s + 10 * POLL_SECONDS + 5
    wait_until(lambda: not any(alive(w) for w in workers), limit)
    left = [w for w in workers if alive(w)]
    for pid in left:  # a failing test leaves no orphan computing for nobody
        os.kill(pid, signal.SIGKILL)
    assert not left, f"workers still running {limit:g} s after their parent was killed"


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
            # A spawned worker imports acquisition (numpy, pandas) before its
            # initializer runs: seconds on a loaded machine.
            assert_orphans_exit(parent, children(parent.pid),
                                start_s=30.0 if context == "spawn" else 0.0)
        finally:
            if parent.poll() is None:
                parent.kill()


def busy_process_run(root):
    """``tapbed process`` of 80 photos (one picture, copied) on 2 workers."""
    from imaging import synthetic

    run = root / "run"
    (run / "images").mkdir(parents=True)
    (run / "run.toml").write_text(tomli_w.dumps({
        "cell": {"width_mm": 10.0, "height_mm": 150.0, "gap_mm": 1.15},
        "beads": {"diameter_mm": 1.0, "count": 150},
        "pulse": {"nu_hz": 30.0, "gamma": 10.0, "shape": "half-sine"},
        "window": {"margin_mm": 2.0}}))
    x, y, z = synthetic.dense_packing(150, 10.0, seed=1)
    image, truth = synthetic.render(x, y, 1.0, 10.0, z_mm=z, px_per_mm=26.0, seed=1)
    synthetic.write_photo(run / "images" / "tap_0001.png", image, truth,
                          truth_path=root / "truth.json")
    for tap in range(2, 81):
        (run / "images" / f"tap_{tap:04d}.png").write_bytes(
            (run / "images" / "tap_0001.png").read_bytes())
    return ["process", str(run), "-o", str(root / "out"), "--workers", "2", "--quiet"]


def busy_sweep(root):
    """``tapbed sweep`` of four long tasks of a small bed on 2 workers."""
    config = root / "sweep.toml"
    config.write_text(tomli_w.dumps({
        "sweep": {"gamma": [4.9, 10.0], "nu": [0.5], "runs": 2, "equilibration_taps": 1,
                  "measured_taps": 5000, "seed": 5},
        "base": {"system": {"n_particles": 24, "width": 5.0},
                 "equilibrium": {"max_settle_time": 5.0}}}))
    return ["sweep", str(config), "-o", str(root / "out"), "--workers", "2"]


@pytest.mark.slow
@pytest.mark.parametrize("command", [busy_process_run, busy_sweep])
def test_tapbed_pool_workers_exit_when_the_command_is_killed(command, tmp_path):
    argv = command(tmp_path)
    with subprocess.Popen([sys.executable, "-m", "tapbed", *argv], stdout=subprocess.DEVNULL,
                          stderr=subprocess.DEVNULL) as parent:
        try:
            assert wait_until(lambda: len(children(parent.pid)) >= 2, 180)
            time.sleep(1.0)
            assert parent.poll() is None
            # Spawned sweep workers import the DEM first (seconds on a loaded
            # machine); some may be at work, some still starting.
            assert_orphans_exit(parent, children(parent.pid), start_s=30.0)
        finally:
            if parent.poll() is None:
                parent.kill()
