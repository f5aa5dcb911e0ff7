"""DEM throughput: particle-steps per second on one core, paper physics, float64.

    python benchmarks/dem_throughput.py [--taps 3] [--skip-large]

Prints, for the paper's 512-disk scene: the deposition, a settled bed at rest,
one tap at Gamma 4.9 and one at Gamma 61.5 (nu 0.5) from the settled bed, and a
whole ``simulate`` run as ``run.json`` counts it; then 2048 and 8192 disks in
proportionally wider boxes. Numba compilation is done before any timing.
"""

import argparse
import json
import os
import tempfile
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from acquisition import Protocol  # noqa: E402
from sim import SimConfig, System, deposit, run_tap, simulate  # noqa: E402
from sim.tap import integrate  # noqa: E402


def row(label, n, steps, seconds, extra=""):
    rate = n * steps / seconds / 1e6
    print(f"{label:<34} {n:>6} {steps:>10} {seconds:>9.2f} {rate:>10.1f}  {extra}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--taps", type=int, default=3, help="taps of the whole-run figure")
    parser.add_argument("--tangential", default="paper", choices=("paper", "truncated"))
    parser.add_argument("--skip-large", action="store_true", help="skip 2048 and 8192 disks")
    args = parser.parse_args()
    cfg = SimConfig().replace(material={"tangential": args.tangential})

    warm = SimConfig(system=System(n_particles=16, width=5.0)).replace(
        equilibrium={"max_settle_time": 1.0})
    state, _ = deposit(warm)
    run_tap(state, warm, 4.9, 0.5)

    print(f"tangential law: {args.tangential}; one core; particle-steps/s in millions")
    print(f"{'scene':<34} {'N':>6} {'steps':>10} {'seconds':>9} {'M p-st/s':>10}")
    t = time.perf_counter()
    state, result = deposit(cfg)
    row("deposition (512, paper box)", 512, result.steps, time.perf_counter() - t,
        f"settled={result.settled} after {result.settle_time:.1f} sqrt(d/g)")

    steps = 20000
    t = time.perf_counter()
    integrate(state, cfg, 0.0, 1.0, steps, -1)
    row("settled bed at rest", 512, steps, time.perf_counter() - t)

    for gamma in (4.9, 61.5):
        t = time.perf_counter()
        tap = run_tap(state, cfg, gamma, 0.5)
        row(f"one tap, Gamma {gamma}, nu 0.5", 512, tap.steps, time.perf_counter() - t,
            f"settled={tap.settled} {tap.settle_time:.1f} sqrt(d/g) after the pulse")

    with tempfile.TemporaryDirectory() as tmp:
        run_cfg = cfg.replace(protocol={"segments": Protocol.constant(4.9, 0.5, args.taps)
                                        .to_list()}, output={"snapshots": "none"})
        simulate(run_cfg, tmp, progress=False)
        meta = json.loads(open(os.path.join(tmp, "run.json")).read())
        row(f"whole run: deposit + {args.taps} taps", 512, meta["steps_total"],
            meta["wall_seconds"], "(run.json)")

    if not args.skip_large:
        for n in (2048, 8192):
            big = cfg.replace(system={"n_particles": n, "width": 13.39 * n / 512})
            state, _ = deposit(big.replace(equilibrium={"max_settle_time": 0.5}))
            t = time.perf_counter()
            integrate(state, big, 0.0, 1.0, 5000, -1)
            speed = float(np.sqrt(np.max(state.vx ** 2 + state.vy ** 2)))
            row(f"{n} disks, box {13.39 * n / 512:.0f} d, settling", n, 5000,
                time.perf_counter() - t, f"max speed {speed:.2f} sqrt(g d)")


if __name__ == "__main__":
    main()
