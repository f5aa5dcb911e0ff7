"""DEM throughput: particle-steps per second on one core, paper physics, float64.

    python benchmarks/dem_throughput.py [--taps 3] [--skip-large] [--tangential truncated]

Prints, for the paper's 512-disk scene: the deposition, a settled bed at rest,
one tap at Gamma 4.9 and one at Gamma 61.5 (nu 0.5) from the settled bed, and a
whole ``simulate`` run as ``run.json`` counts it; then 2048 and 8192 disks in
proportionally wider boxes. Numba compilation is done before any timing.

Beside the settled bed runs a plain numba loop on a copy of it, the ceiling of
this machine for the scene: velocity Verlet with linear spring-dashpot normal
forces, a viscous tangential force capped by friction with no shear history
(without any friction the bed slumps at once and the loop would time a loose
bed), the floor and side walls as bare normal springs, two passes over the
disks and one over the list a step, and tapbed's rebuild every 500 steps. The
two run in turns, 500 steps at a time, and each line gives its pair contacts per
disk at the end.

Where the ``lammps`` wheel is installed (``pip install -e ".[peer]"``, or ``.[test]``),
LAMMPS runs the same settled 512-disk bed beside tapbed, in the same process and
in turns: ``pair_style gran/hooke/history`` and ``fix wall/gran`` (`wall_model`)
with the paper's constants (LAMMPS multiplies damping by the effective mass, so
600 and 400 between disks, 300 and 200 at walls), ``set density/disc`` so that
m = 1, ``fix nve/sphere disc`` (I = m d^2 / 8), the same skin, and tapbed on the
truncated law LAMMPS uses; it prints both rates and their ratio. That is just
before the whole run, and LAMMPS runs its bed alone again just after it: the
machine's speed drifts by tens of percent over the minutes between. The summary
then states the whole-run figure against the target of 35 M particle-steps/s,
which was set where LAMMPS ran this bed at 9.1 M/s: as a machine-independent
ratio, 35 / 9.1 = 3.85 times LAMMPS, and that ratio times LAMMPS's mean rate
before and after the whole run is the target on this machine.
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
from numba import njit  # noqa: E402

from acquisition import Protocol  # noqa: E402
from sim import SimConfig, System, deposit, run_tap, simulate  # noqa: E402
from sim.state import State  # noqa: E402
from sim.tap import integrate  # noqa: E402


# The target and the LAMMPS rate on the settled 512-disk bed where it was set,
# [M particle-steps/s]: a machine-independent target is their ratio.
TARGET, LAMMPS_THERE = 35.0, 9.1


def row(label, n, steps, seconds, extra=""):
    """Print one scene's figures; returns its rate [M particle-steps/s]."""
    rate = n * steps / seconds / 1e6
    print(f"{label:<34} {n:>6} {steps:>10} {seconds:>9.2f} {rate:>10.1f}  {extra}")
    return rate


@njit(cache=True, error_model="numpy")
def plain_loop(p, nb_j, nb_n, width, k_n, gamma_n, gamma_s, mu, dt, steps):
    """Velocity Verlet of the disks ``p`` (`sim._bundles.Particles`, in place) with gravity
    -y, on a fixed neighbour list, under linear spring-dashpot normal forces and a viscous
    tangential force ``-gamma_s v_t`` capped at ``mu |F_n|`` (no shear history), between
    pairs only; the floor and side walls push back normally. Units of `sim`."""
    x, y, vx, vy, w, fx, fy, tq, d, inv_m, inv_i = (p.x, p.y, p.vx, p.vy, p.w, p.fx, p.fy,
                                                    p.tq, p.d, p.inv_m, p.inv_i)
    n = x.shape[0]
    half = 0.5 * dt
    for _ in range(steps):
        for i in range(n):
            vx[i] += half * fx[i] * inv_m[i]
            vy[i] += half * fy[i] * inv_m[i]
            w[i] += half * tq[i] * inv_i[i]
            x[i] += dt * vx[i]
            y[i] += dt * vy[i]
        for i in range(n):
            r = 0.5 * d[i]
            fxi = 0.0
            fyi = -1.0 / inv_m[i]
            if y[i] < r:
                fyi += k_n * (r - y[i]) - gamma_n * vy[i]
            if x[i] < r:
                fxi += k_n * (r - x[i]) - gamma_n * vx[i]
            if width - x[i] < r:
                fxi -= k_n * (r - (width - x[i])) + gamma_n * vx[i]
            fx[i] = fxi
            fy[i] = fyi
            tq[i] = 0.0
        for i in range(n):
            for k in range(nb_n[i]):
                j = nb_j[i, k]
                dx = x[i] - x[j]
                dy = y[i] - y[j]
                r2 = dx * dx + dy * dy
                dij = 0.5 * (d[i] + d[j])
                if r2 < dij * dij:
                    dist = np.sqrt(r2)
                    nx = dx / dist
                    ny = dy / dist
                    dvx = vx[i] - vx[j]
                    dvy = vy[i] - vy[j]
                    f_n = k_n * (dij - dist) - gamma_n * (dvx * nx + dvy * ny)
                    v_t = dvx * ny - dvy * nx + 0.5 * (d[i] * w[i] + d[j] * w[j])
                    f_t = min(max(-gamma_s * v_t, -mu * abs(f_n)), mu * abs(f_n))
                    ffx = f_n * nx + f_t * ny
                    ffy = f_n * ny - f_t * nx
                    fx[i] += ffx
                    fy[i] += ffy
                    fx[j] -= ffx
                    fy[j] -= ffy
                    tq[i] += 0.5 * d[i] * f_t
                    tq[j] += 0.5 * d[j] * f_t
        for i in range(n):
            vx[i] += half * fx[i] * inv_m[i]
            vy[i] += half * fy[i] * inv_m[i]
            w[i] += half * tq[i] * inv_i[i]


def pair_contacts(state, x, y):
    """Disk-disk contacts per disk at centres ``x, y`` among the pairs of ``state``'s list."""
    valid = np.arange(state.nb_j.shape[1])[None, :] < state.nb_n[:, None]
    i, k = np.nonzero(valid)
    j = state.nb_j[i, k]
    dij = 0.5 * (state.d[i] + state.d[j])
    return np.count_nonzero((x[i] - x[j]) ** 2 + (y[i] - y[j]) ** 2 < dij ** 2) / state.n


def beside_plain(state, cfg, steps, chunk=500):
    """tapbed on the settled bed ``state`` and the plain loop on a copy of it, in turns,
    ``steps`` steps each, the copy's neighbour list rebuilt (by tapbed) every ``chunk``
    steps, as the bed creeps without the shear history; returns the plain loop's rate
    [M particle-steps/s]."""
    bed = State({name: value.copy() for name, value in state.arrays().items()})
    m, width, skin = cfg.material, float(cfg.system.width), float(cfg.integration.skin)
    law = (float(m.k_n), float(m.gamma_n), float(m.gamma_s), float(m.mu), float(cfg.integration.dt))
    plain_loop(State({name: value.copy() for name, value in state.arrays().items()}).particles(),
               bed.nb_j, bed.nb_n, width, *law, 1)  # compiles (or loads) the loop
    spent = {"tapbed": 0.0, "plain": 0.0}
    for done in range(0, steps, chunk):
        t = time.perf_counter()
        integrate(state, cfg, 0.0, 1.0, min(chunk, steps - done), -1)
        spent["tapbed"] += time.perf_counter() - t
        t = time.perf_counter()
        plain_loop(bed.particles(), bed.nb_j, bed.nb_n, width, *law, min(chunk, steps - done))
        bed.rebuild(width, skin)
        spent["plain"] += time.perf_counter() - t
    row("settled bed at rest", state.n, steps, spent["tapbed"],
        f"{pair_contacts(state, state.x, state.y):.2f} pair contacts/disk at the end")
    return row("settled bed, plain numba loop", state.n, steps, spent["plain"],
               f"{pair_contacts(bed, bed.x, bed.y):.2f} pair contacts/disk at the end; in turns")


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


def wall_model(m):
    """The disk-wall law of `sim.contact` (truncated) as a ``fix wall/gran`` model.

    Not the classic ``hooke/history``: since LAMMPS moved ``fix wall/gran`` onto its
    granular models, that keyword maps to ``linear_history_classic``, which scales
    the tangential stiffness by the contact radius (``k_t a``, ``a = sqrt(xi R)``:
    0.01-0.07 d for the overlaps of a bed, from resting to an impact), so the walls'
    tangential springs are 15-100 times softer than the pair's (LAMMPS pull request
    "fix energy injection in fix wall/gran hooke/history at grazing impacts";
    `tests/benchmarks/test_lammps_peer.py` shows it on a wedged stack). The ``granular``
    form with ``linear_history`` keeps ``k_t`` constant: Hooke normal force, damping
    ``gamma_n m v_n`` (``mass_velocity``: the effective mass at a wall is the disk's),
    tangential damping ``gamma_s / gamma_n`` times that, the Cundall-Strack cap at
    ``mu |F_n|``.
    """
    return (f"granular hooke {m.k_n:.17g} {m.gamma_n:.17g} damping mass_velocity "
            f"tangential linear_history {m.k_s:.17g} {m.gamma_s / m.gamma_n:.17g} {m.mu:.17g}")


def wall_fixes(cfg, contacts=False):
    """The ``fix wall/gran`` commands of the floor and side walls (`wall_model`); with
    ``contacts``, each wall keeps every disk's force from it as a per-atom array."""
    wall = wall_model(cfg.material)
    keep = " contacts" if contacts else ""
    return [f"fix side all wall/gran {wall} xplane 0.0 {cfg.system.width:.17g}{keep}",
            f"fix floor all wall/gran {wall} yplane 0.0 NULL{keep}"]


def lammps_bed(lammps, state, cfg, folder, contacts=False):
    """A LAMMPS instance holding ``state`` (positions, velocities, spins) in the box of ``cfg``;
    ``contacts`` as in `wall_fixes`."""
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
        *wall_fixes(cfg, contacts),
        f"timestep {cfg.integration.dt:.17g}", "run 0"])
    return lmp


def beside_lammps(lammps, steps, folder):
    """tapbed and LAMMPS in turns on one settled 512-disk bed (truncated law), the LAMMPS
    files in ``folder``; returns the LAMMPS instance, still open (`lammps_alone` times it
    again later), LAMMPS's rate [M particle-steps/s] and tapbed's as a multiple of it."""
    cfg = SimConfig().replace(material={"tangential": "truncated"})
    state, _ = deposit(cfg)
    lmp = lammps_bed(lammps, state, cfg, folder)
    spent = {"tapbed": 0.0, "LAMMPS": 0.0}
    for _ in range(2):
        t = time.perf_counter()
        lmp.command(f"run {steps // 2} pre no post no")
        spent["LAMMPS"] += time.perf_counter() - t
        t = time.perf_counter()
        integrate(state, cfg, 0.0, 1.0, steps // 2, -1)
        spent["tapbed"] += time.perf_counter() - t
    rates = {name: row(f"settled bed, {name} (truncated)", 512, steps, seconds)
             for name, seconds in spent.items()}
    ratio = rates["tapbed"] / rates["LAMMPS"]
    print(f"tapbed / LAMMPS: {ratio:.2f} x on the same bed, in turns")
    return lmp, rates["LAMMPS"], ratio


def lammps_alone(lmp, steps):
    """LAMMPS's rate [M particle-steps/s] over ``steps`` more steps of its bed."""
    t = time.perf_counter()
    lmp.command(f"run {steps} pre no post no")
    return row("settled bed, LAMMPS again (truncated)", 512, steps, time.perf_counter() - t)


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
    plain = beside_plain(state, cfg, steps)

    for gamma in (4.9, 61.5):
        t = time.perf_counter()
        tap = run_tap(state, cfg, gamma, 0.5)
        row(f"one tap, Gamma {gamma}, nu 0.5", 512, tap.steps, time.perf_counter() - t,
            f"settled={tap.settled} {tap.settle_time:.1f} sqrt(d/g) after the pulse")

    # LAMMPS runs just before the whole run and again just after it: the machine's
    # speed drifts by tens of percent over minutes, and the whole run's ratio to
    # LAMMPS is taken against the mean of the two.
    lammps = load_lammps() if args.lammps_steps > 0 else None
    with tempfile.TemporaryDirectory() as tmp:
        if lammps is not None:
            lmp, lammps_before, ratio = beside_lammps(lammps, args.lammps_steps, tmp)
        run_cfg = cfg.replace(protocol={"segments": Protocol.constant(4.9, 0.5, args.taps)
                                        .to_list()}, output={"snapshots": "none"})
        simulate(run_cfg, tmp, progress=False)
        meta = json.loads(open(os.path.join(tmp, "run.json")).read())
        whole = row(f"whole run: deposit + {args.taps} taps", 512, meta["steps_total"],
                    meta["wall_seconds"], "(run.json)")
        if lammps is not None:
            lammps_after = lammps_alone(lmp, args.lammps_steps // 2)
            lmp.close()

    if not args.skip_large:
        for n in (2048, 8192):
            big = cfg.replace(system={"n_particles": n, "width": 13.39 * n / 512})
            state, _ = deposit(big.replace(equilibrium={"max_settle_time": 0.5}))
            t = time.perf_counter()
            integrate(state, big, 0.0, 1.0, 5000, -1)
            speed = float(np.sqrt(np.max(state.vx ** 2 + state.vy ** 2)))
            row(f"{n} disks, box {13.39 * n / 512:.0f} d, settling", n, 5000,
                time.perf_counter() - t, f"max speed {speed:.2f} sqrt(g d)")

    if lammps is None:
        print("LAMMPS: not compared (pip install \"lammps[mpi]==2025.7.22.4.0\" to add it)"
              if args.lammps_steps > 0 else "LAMMPS: skipped")

    print(f"\nwhole run {whole:.1f} M/s, {whole / plain:.2f} of the plain loop's {plain:.1f} "
          f"on the settled bed")
    if lammps is not None:
        goal = TARGET / LAMMPS_THERE
        lammps_rate = 0.5 * (lammps_before + lammps_after)
        slow, fast = sorted((lammps_before, lammps_after))
        print(f"settled bed, truncated law: tapbed {ratio:.2f} x LAMMPS, in turns")
        print(f"LAMMPS {lammps_before:.1f} M/s before the whole run and {lammps_after:.1f} after")
        print(f"whole run: {whole / lammps_rate:.2f} x LAMMPS (their mean, {lammps_rate:.1f} M/s; "
              f"{whole / fast:.2f}-{whole / slow:.2f} x against either); "
              f"target {TARGET:g} M/s where LAMMPS ran {LAMMPS_THERE:g}, i.e. "
              f"{goal:.2f} x LAMMPS = {goal * lammps_rate:.1f} M/s here: "
              f"{whole / (goal * lammps_rate):.0%} of it")


if __name__ == "__main__":
    main()
