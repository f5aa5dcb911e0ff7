"""Rerun bundled sweep tasks with this checkout's DEM and compare their steady states.

    python benchmarks/rerun_bundled.py sample_data/simulation/sweep_nu1.0.toml OUT \
        g10.000_nu1.000_r00 g10.000_nu1.000_r01 [--default-criterion]

Each named task runs with its bundled seed and config into ``OUT/<task>`` (resumable: run
it again to continue), then its steady state (MSER transient after the sweep's
equilibration taps, block-averaged error; `compare.steady_state`) is printed beside the
bundled one from the sweep's ``sweep.csv``, for phi and Tr Sigma, with the difference in
combined standard errors per task and for the mean over the named tasks. A change that
only alters rounding makes a chaotic bed a new realisation: the tasks should agree as two
independent runs do, which the bundled twin runs (``_r00`` against ``_r01``) show.
``--default-criterion`` reruns under this checkout's default equilibrium criterion
instead of the one the bundled config records, to show what a change of default does
to the bundled steady states.
"""

import argparse
import dataclasses
import math
from pathlib import Path

import pandas as pd

from compare import steady_state
from sim import Equilibrium, simulate
from sim.sweep import load_sweep

FORMATS = {"phi": ".4f", "Tr Sigma": ".0f"}


def steady(rows, equilibration_taps):
    """Steady phi and Tr Sigma of one run's settled taps, cut at the later transient."""
    rows = rows[rows["settled"].astype(bool)]
    n_eq = int((rows["tap"] <= equilibration_taps).sum())
    series = {"phi": rows["phi"].to_numpy(float),
              "Tr Sigma": (rows["Sigma_xx"] + rows["Sigma_yy"]).to_numpy(float)}
    cut = max(steady_state(v, None, n_eq).transient for v in series.values())
    return {name: steady_state(v, cut) for name, v in series.items()}


def z(a, b):
    return (b[0] - a[0]) / math.hypot(a[1], b[1])


def pm(value, fmt):
    return f"{value[0]:{fmt}} +- {value[1]:{fmt}}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path, help="the bundled sweep's config (TOML)")
    parser.add_argument("out", type=Path, help="folder for the reruns")
    parser.add_argument("tasks", nargs="+", help="task names, as in sweep.csv's run column")
    parser.add_argument("--default-criterion", action="store_true",
                        help="rerun under the default equilibrium criterion, not the config's")
    args = parser.parse_args()
    sweep = load_sweep(args.sweep)
    base = sweep.base
    if args.default_criterion:
        base = base.replace(equilibrium=dataclasses.asdict(Equilibrium()))
    tasks = {t.name: t for t in sweep.tasks()}
    bundled_dir = args.sweep.parent / args.sweep.stem.removeprefix("sweep_")
    bundled = pd.read_csv(bundled_dir / "sweep.csv")
    sums = {}
    for name in args.tasks:
        task = tasks[name]
        eq = task.equilibration_taps
        simulate(task.config(base), args.out / name, resume=True, progress=True)
        old = steady(bundled[bundled["run"] == name], eq)
        new = steady(pd.read_csv(args.out / name / "taps.csv"), eq)
        for q in old:
            a, b = (old[q].mean, old[q].sem), (new[q].mean, new[q].sem)
            fmt = FORMATS[q]
            print(f"{name} {q:8s} bundled {pm(a, fmt)}  rerun {pm(b, fmt)}  z = {z(a, b):+.2f}")
            sums.setdefault(q, []).append((a, b))
    k = len(args.tasks)
    for q, pairs in sums.items():
        mean = [(sum(p[i][0] for p in pairs) / k,
                 math.sqrt(sum(p[i][1] ** 2 for p in pairs)) / k) for i in (0, 1)]
        print(f"mean of {k} {q:8s} bundled {pm(mean[0], FORMATS[q])}  rerun "
              f"{pm(mean[1], FORMATS[q])}  z = {z(*mean):+.2f}")


if __name__ == "__main__":
    main()
