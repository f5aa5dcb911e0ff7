"""Sweeps: many independent simulation runs, on every core or a Dask cluster, resumable.

A sweep config (TOML) has a ``[sweep]`` table and a ``[base]`` table::

    [sweep]
    gamma = [2.0, 4.9, 10.0]        # grid of Gamma [g]
    nu = [0.5, 1.0]                 # grid of nu [sqrt(g/d)]
    runs = 2                        # independent runs per point
    equilibration_taps = 100        # taps marked measured = false ...
    measured_taps = 100             # ... then these, all at the point's (Gamma, nu)
    seed = 1                        # every task's seed derives from this one

    [[sweep.protocols]]             # optional: explicit protocols, `runs` times each
    name = "history"
    segments = [{gamma = 4.9, nu = 0.5, taps = 200},
                {gamma = 61.5, nu = 0.5, taps = 800},
                {gamma = 4.9, nu = 0.5, taps = 200}]
    runs = 2                        # optional (default: sweep.runs)
    equilibration_taps = 0          # optional (default 0: every tap measured)

    [base]                          # any `tapbed simulate` key but seed and protocol
    system = {n_particles = 512}
    output = {snapshots = "none"}   # the default in a sweep

Each task (a grid point's replica, or a protocol's) is one `sim.simulate`
run folder in ``DIR/``: ``g4.900_nu0.500_r00``, ``history_r00``. Its seed is
`task_seed` of the sweep seed and that name, so results never depend on
scheduling. ``DIR/sweep.csv`` joins the finished tasks' ``taps.csv`` rows,
sorted by task (grid points by Gamma, nu, replica; then protocols by name,
replica) and tap, with leading columns ``run`` (the folder), ``replica``,
``protocol`` (only when the sweep has protocols; empty on grid rows) and
``measured``. ``DIR/sweep.json`` holds the resolved config, every task with
its seed, status, error and compute time, and the sweep's total compute time.

Running the same command again resumes the sweep. A config that grows it
(`growth_diff`: more Gamma or nu values, runs, measured taps, protocols or
protocol runs, nothing else changed) runs the new tasks and continues the
lengthened ones from their checkpoints, ending with the files a sweep started
with the grown config would have written; any other change is refused.
"""

from ._sweep_config import (SweepConfig, SweepProtocol, Task, growth_diff, load_sweep,
                            sweep_from_dict, task_seed)
from ._sweep_run import SweepSummary, run_sweep
from ._sweep_task import run_task

__all__ = ["SweepConfig", "SweepProtocol", "SweepSummary", "Task", "growth_diff", "load_sweep",
           "run_sweep", "run_task", "sweep_from_dict", "task_seed"]
