"""What a sweep worker runs: one task's run folder, started or resumed.

`run_task` takes and returns plain data, so a process pool and a Dask
cluster can both ship it; it never raises for a failed run, so one bad task
cannot stop the others.
"""

import contextlib
import json
import time
from pathlib import Path

from .config import from_dict
from .run import simulate

try:
    import fcntl
except ImportError:  # not on Windows: there runs go unguarded against a second writer
    fcntl = None

__all__ = ["lock_path", "read_run_json", "run_task", "task_lock"]


def lock_path(folder):
    """The lock file of a task folder: ``DIR/.locks/<task>.lock``, outside the run folder."""
    folder = Path(folder)
    return folder.parent / ".locks" / f"{folder.name}.lock"


@contextlib.contextmanager
def task_lock(folder):
    """Hold the task's lock while its run is written.

    A sweep killed with ``kill -9`` can leave a worker finishing its task;
    the rerun's worker then waits here instead of writing the same folder at
    the same time. The lock dies with the process that holds it.
    """
    if fcntl is None:
        yield
        return
    path = lock_path(folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def read_run_json(folder):
    """A run folder's ``run.json`` as a dict, or ``{}`` where there is none yet."""
    try:
        return json.loads((Path(folder) / "run.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def run_task(spec):
    """Run (or resume) one task of a sweep into its folder.

    Parameters
    ----------
    spec : dict
        ``name`` (the task), ``folder`` (its run folder, a path every worker
        sees) and ``config`` (its `SimConfig` in dict form).

    Returns
    -------
    dict
        ``name``; ``status`` ("finished" or "failed"); ``error`` (None, or
        ``"BlowUpError: ..."``); ``wall_seconds`` (compute time of the run over
        all its sessions, [s]); ``taps_done``.
    """
    folder = Path(spec["folder"])
    started = time.perf_counter()
    try:
        cfg = from_dict(spec["config"])
        with task_lock(folder):
            simulate(cfg, folder, resume=True, progress=False)
        status, error = "finished", None
    except Exception as err:  # any failure is this task's result, recorded by the sweep
        status, error = "failed", f"{type(err).__name__}: {err}"
    meta = read_run_json(folder)
    return {"name": spec["name"], "status": status, "error": error,
            "wall_seconds": meta.get("wall_seconds", time.perf_counter() - started),
            "taps_done": meta.get("taps_done", 0)}
