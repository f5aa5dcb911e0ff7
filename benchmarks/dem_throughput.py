"""DEM throughput: particle-steps per second on one core, paper physics, float64.

    python benchmarks/dem_throughput.py [--taps 3] [--skip-large] [--tangential truncated]

Prints, for the paper's 512-disk scene: the deposition, a settled bed at rest,
one tap at Gamma 4.9 and one at Gamma 61.5 (nu 0.5) from the settled bed, and a
whole ``simulate`` run as ``run.json`` counts it; then 2048 and 8192 disks in
proportionally wider boxes. Numba compilation is done before any timing.

Where the ``lammps`` wheel is installed (``pip install "lammps[mpi]==2025.7.22.4.0"``),
LAMMPS runs the same settled 512-disk bed beside tapbed, in the same process and
in turns: ``pair_style gran/hooke/history`` and ``fix wall/gran hooke/history``
with the paper's constants (LAMMPS multiplies damping by the effective mass, so
600 and 400 between disks, 300 and 200 at walls), ``set density/disc`` so that
m = 1, ``fix nve/sphere disc`` (I = m d^2 / 8), the same skin, and tapbed on the
truncated law LAMMPS uses; it prints both rates and their ratio.
"""

import argparse
import ctypes
import glob
import json
import os
import sys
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


def load_lammps():
    """The ``lammps`` class, with its MPI library loaded first; None without the wheel."""
    try:
        import lammps
    except ImportError:
        return None
    # The wheel's liblammps needs libmpi.so.12 (from the mpich wheel) loaded globally.
    here = os.path.dirname(lammps.__file__)
    for path in (os.path.join(sys.prefix, "lib", "libmpi.so.12"),
                 *glob.glob(os.path.join(here, "..", "*", "libmpi.so.12"))):
        if os.path.exists(path):
            ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
            break
    return lammps.lammps


def lammps_bed(lammps, state, cfg, folder):
    """A LAMMPS instance holding ``state`` (positions, velocities, spins) in the box of ``cfg``."""
    n, m = state.n, cfg.material
    data = os.path.join(folder, "bed.data")
    with open(data, "w") as fh:
        fh.write(f"tapbed bed\n\n{n} atoms\n1 atom types\n\n0 {cfg.system.width:.17g} xlo xhi\n"
                 f"-0.5 {float(state.y.max()) + 20.0:.17g} ylo yhi\n-0.5 0.5 zlo zhi\n\n"
                 "Atoms # sphere\n\n")
        for k in range(n):
            fh.write(f"{k + 1} 1 {state.d[k]:.17g} 1 {state.x[k]:.17g} {state.y[k]:.17g} 0\n")
        fh.write("\nVelocities\n\n")
        for k in range(n):
            fh.write(f"{k + 1} {state.vx[k]:.17g} {state.vy[k]:.17g} 0 0 0 {state.w[k]:.17g}\n")
    wall = f"{m.k_n:.17g} NULL {m.gamma_n:.17g} {m.gamma_s:.17g} {m.mu:.17g} 1"
    lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    lmp.commands_list([
        "units lj", "dimension 2", "atom_style sphere", "boundary f f p", "comm_modify vel yes",
        f"read_data {data}",
        f"set type 1 density/disc {4.0 / np.pi:.17g}",  # m = rho pi d^2 / 4 = 1
        f"pair_style gran/hooke/history {m.k_n:.17g} NULL {2.0 * m.gamma_n:.17g} "
        f"{2.0 * m.gamma_s:.17g} {m.mu:.17g} 1",
        "pair_coeff * *",
        f"neighbor {cfg.integration.skin:.17g} bin", "neigh_modify delay 0 every 1 check yes",
        "fix move all nve/sphere disc", "fix plane all enforce2d",
        "fix grav all gravity 1.0 vector 0 -1 0",
        f"fix side all wall/gran hooke/history {wall} xplane 0.0 {cfg.system.width:.17g}",
        f"fix floor all wall/gran hooke/history {wall} yplane 0.0 NULL",
        f"timestep {cfg.integration.dt:.17g}", "run 0"])
    return lmp


def beside_lammps(lammps, steps):
    """tapbed and LAMMPS in turns on one settled 512-disk bed (truncated law)."""
    cfg = SimConfig().replace(material={"tangential": "truncated"})
    state, _ = deposit(cfg)
    with tempfile.TemporaryDirectory() as tmp:
        lmp = lammps_bed(lammps, state, cfg, tmp)
        spent = {"tapbed": 0.0, "LAMMPS": 0.0}
        for _ in range(2):
            t = time.perf_counter()
            lmp.command(f"run {steps // 2} pre no post no")
            spent["LAMMPS"] += time.perf_counter() - t
            t = time.perf_counter()
            integrate(state, cfg, 0.0, 1.0, steps // 2, -1)
            spent["tapbed"] += time.perf_counter() - t
        lmp.close()
    for name, seconds in spent.items():
        row(f"settled bed, {name} (truncated)", 512, steps, seconds)
    print(f"tapbed / LAMMPS: {spent['LAMMPS'] / spent['tapbed']:.2f} x on the same bed, in turns")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--taps", type=int, default=3, help="taps of the whole-run figure")
    parser.add_argument("--tangential", default="paper", choices=("paper", "truncated"))
    parser.add_argument("--skip-large", action="store_true", help="skip 2048 and 8192 disks")
    parser.add_argument("--lammps-steps", type=int, default=20000,
                        help="steps of the LAMMPS comparison (0 to skip it)")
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

    lammps = load_lammps() if args.lammps_steps > 0 else None
    if lammps is None:
        print("LAMMPS: not compared (pip install \"lammps[mpi]==2025.7.22.4.0\" to add it)"
              if args.lammps_steps > 0 else "LAMMPS: skipped")
    else:
        beside_lammps(lammps, args.lammps_steps)


if __name__ == "__main__":
    main()
