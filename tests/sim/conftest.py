import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from sim import SimConfig, State
from sim.tap import integrate


def scene(x, y, vx=None, vy=None, d=None, cfg=None):
    """A state of a few disks placed by hand (diameters 1 d, masses 1 m by default),
    in the box of ``cfg.system.width``."""
    x = np.asarray(x, dtype=float)
    d = np.ones_like(x) if d is None else np.asarray(d, dtype=float)
    cfg = cfg or SimConfig()
    return State.new(x, np.asarray(y, dtype=float), d, d ** 2, cfg.system.width,
                     cfg.integration.skin,
                     cfg.integration.max_overlap, vx=vx, vy=vy)


def run_steps(state, cfg, steps, gravity=(0.0, -1.0), walls=0):
    """Integrate ``steps`` steps with no pulse and no equilibrium stop."""
    integrate(state, cfg, 0.0, 1.0, steps, -1, gravity=gravity, walls=walls)


@pytest.fixture
def paper():
    return SimConfig()


@pytest.fixture
def kill_sweep_after_first_tap():
    """A function that runs ``run_sweep(SWEEP, OUT, **kwargs)`` in a new Python and
    SIGKILLs it, pool workers too, once some task has recorded a tap.

    It runs in a session of its own so the SIGKILL reaches the whole process
    group, as ``kill -9`` of a job does; what it printed on stderr is returned.
    """
    def kill(sweep_toml, out, timeout_s=120, **kwargs):
        code = ("import sys; from sim.sweep import run_sweep; "
                f"run_sweep(sys.argv[1], sys.argv[2], progress=False, **{kwargs!r})")
        log = out.parent / f"{out.name}.stderr.txt"
        with open(log, "w") as fh:
            proc = subprocess.Popen([sys.executable, "-c", code, str(sweep_toml), str(out)],
                                    start_new_session=True, stderr=fh)
        deadline = time.time() + timeout_s
        try:
            while time.time() < deadline:
                if any(json.loads((p / "run.json").read_text()).get("taps_done", 0) >= 1
                       for p in out.glob("g*") if (p / "run.json").exists()):
                    break
                if proc.poll() is not None:
                    pytest.fail("the sweep finished before it could be killed")
                time.sleep(0.01)
            os.killpg(proc.pid, signal.SIGKILL)
        finally:
            proc.wait()
        return log.read_text()
    return kill
