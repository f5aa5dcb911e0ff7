"""Batched engine throughput: replicas x particle-steps/s, against the numba core on one core.

    python benchmarks/gpu_replicas.py [--replicas 1 64 512 4096] [--steps 12000]

Every replica is the paper's 512-disk bed (deposited once by the numba core)
in the first 12000 steps of a tap at Gamma 4.9, nu 0.5 (the pulse and the
bed's flight: contacts, rebuilds, walls). Prints, on a GPU (Warp's CUDA device)
or else on Warp's CPU device (then 1, 4 and 16 replicas by default, and fewer
steps): particle-steps/s for each number of replicas, the ratio to the numba
core on one CPU core timed in the same run on the same tap, and how long the
bundled sweeps of ``sample_data/simulation`` and the paper's full statistics
(20 runs x 2 nu x 8 Gamma x 130 taps) would take at the measured rates.

The estimates take each task's steps from the bundled ``sweep.csv`` files
(column ``steps``; the deposition, ~1e5 steps a run, left out) and the full
sweep's from their mean steps per tap at each (Gamma, nu) (Gamma 30 at nu 0.5,
not bundled, interpolated). All tasks run at once; a replica's speed is the
measured rate at the number of replicas still running, interpolated in
log-log, so the slowest task's own steps, not only the total, set the time.
Kernel compilation and loading the replicas are not timed; a run takes under
5 minutes (a first CUDA compilation adds about a minute).
"""

import argparse
import math
import os
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from sim import SimConfig, State, deposit, run_tap  # noqa: E402
from sim.replicas import resolve_device  # noqa: E402

N = 512
GAMMA, NU = 4.9, 0.5
SAMPLE = Path(__file__).resolve().parent.parent / "sample_data" / "simulation"


def clone(state):
    return State({k: v.copy() for k, v in state.arrays().items()})


def core_rate(state, cfg):
    """Particle-steps/s of the numba core on one tap capped 0.2 sqrt(d/g) after its pulse."""
    warm = clone(state)
    run_tap(warm, cfg, GAMMA, NU)  # compiles or loads the cache
    s = clone(state)
    t = time.perf_counter()
    result = run_tap(s, cfg, GAMMA, NU)
    return N * result.steps / (time.perf_counter() - t), result.steps


def engine_rate(state, cfg, replicas, steps, device):
    """Particle-steps/s of ``replicas`` copies of ``state`` for ``steps`` steps of the tap."""
    import warp as wp  # noqa: PLC0415 - after resolve_device has set Warp up

    from sim.replicas.engine import Leg, Replicas, tap_leg  # noqa: PLC0415
    amp = tap_leg(cfg, GAMMA, NU).amp
    eng = Replicas(cfg, replicas, 1, state.nb_j.shape[1], device, hold=-1)
    for slot in range(replicas):
        eng.load(slot, state, [Leg(amp, NU, steps + 128)])
    eng.advance(128)  # compiles or loads the kernels, and captures the CUDA graph
    wp.synchronize_device(device)
    t = time.perf_counter()
    eng.advance(steps)
    wp.synchronize_device(device)
    return replicas * N * steps / (time.perf_counter() - t)


def speed(rates, r):
    """Steps/s of one replica when ``r`` run: the rates interpolated in log-log; beyond the
    most replicas measured the total rate is taken as saturated, below the fewest a
    replica is no faster than there."""
    rs = np.array(sorted(rates))
    if r >= rs[-1]:
        return rates[rs[-1]] / (r * N)
    per = np.array([rates[k] / (k * N) for k in rs])
    return float(np.exp(np.interp(math.log(r), np.log(rs), np.log(per))))


def sweep_seconds(task_steps, rates):
    """Wall time of tasks of these step counts all started at once, [s]."""
    steps = np.sort(np.asarray(task_steps, dtype=float))
    t, done = 0.0, 0.0
    for k, s in enumerate(steps):
        t += (s - done) / speed(rates, len(steps) - k)
        done = s
    return t


def bundled_tasks():
    """Steps of every task of each bundled sweep, and the mean steps per tap by (Gamma, nu)."""
    sweeps, per_tap = {}, []
    for csv in sorted(SAMPLE.glob("*/sweep.csv")):
        table = pd.read_csv(csv, keep_default_na=False)
        sweeps[csv.parent.name] = table.groupby("run").steps.sum().to_numpy()
        per_tap.append(table[["gamma", "nu", "steps"]])
    means = pd.concat(per_tap).groupby(["nu", "gamma"]).steps.mean()
    return sweeps, means


def full_statistics(means, runs=20, taps=130):
    """Task steps of the paper's statistics: ``runs`` x (nu 0.5, 1) x 8 Gamma x ``taps``."""
    gammas = (2.0, 4.9, 10.0, 15.0, 22.0, 30.0, 45.0, 61.5)
    out = []
    for nu in (0.5, 1.0):
        known = means.loc[nu]
        for g in gammas:
            per = known[g] if g in known.index else np.interp(g, known.index, known.to_numpy())
            out += [per * taps] * runs
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replicas", type=int, nargs="+", help="numbers of replicas "
                        "(default 1 64 512 4096 on a GPU, 1 4 16 on the CPU device)")
    parser.add_argument("--steps", type=int, help="steps timed per number of replicas "
                        "(default 12000 on a GPU, 300 on the CPU device)")
    args = parser.parse_args()
    device = resolve_device("benchmarks/gpu_replicas.py")
    gpu = device.startswith("cuda")
    replicas = args.replicas or ([1, 64, 512, 4096] if gpu else [1, 4, 16])
    steps = args.steps or (12000 if gpu else 300)
    cfg = SimConfig().replace(equilibrium={"max_settle_time": 0.2})

    state, _ = deposit(SimConfig())
    core, core_steps = core_rate(state, cfg)
    if gpu:
        import warp as wp  # noqa: PLC0415
        where = f"Warp CUDA device: {wp.get_device(device).name}"
    else:
        where = "Warp's CPU device (no GPU here): CPU figures, not GPU ones"
    print(f"{where}; the paper's 512-disk bed, tap Gamma {GAMMA} nu {NU}, float64, "
          "paper contact law")
    print(f"numba core, one CPU core: {core:.3g} particle-steps/s ({core_steps} steps)")
    print(f"{'replicas':>9} {'steps':>7} {'particle-steps/s':>17} {'x numba core':>13}")
    rates = {}
    for r in replicas:
        rates[r] = engine_rate(state, cfg, r, steps, device)
        print(f"{r:>9} {steps:>7} {rates[r]:>17.3g} {rates[r] / core:>13.2f}")

    sweeps, means = bundled_tasks()
    print("\nsweep                          tasks  particle-steps  at these rates  "
          "numba, 1 core")
    rows = [(name, tasks) for name, tasks in sweeps.items()]
    rows.append(("full statistics (20x2x8x130)", np.array(full_statistics(means))))
    for name, tasks in rows:
        seconds = sweep_seconds(tasks, rates)
        print(f"{name:<30} {len(tasks):>5} {N * tasks.sum():>15.3g} {seconds / 3600:>13.2f} h"
              f" {N * tasks.sum() / core / 3600:>12.1f} h")
    print("(tasks all started at once; a replica's speed is the rate measured at the number "
          "of replicas still running)")


if __name__ == "__main__":
    main()
