"""LAMMPS as a peer of ``tapbed simulate``: the same scene and protocol, a run folder tapbed reads.

    python benchmarks/lammps_peer.py --config sim.toml -o OUT [--start fresh|deposit]
        [--ke-tol 1e-8] [--check-every 100] [--taps N]

Needs the ``lammps`` wheel (``pip install -e ".[peer]"``, also in ``.[test]``); the instance
is `benchmarks/dem_throughput.py`'s ``lammps_bed`` (``units lj``, ``dimension 2``,
``atom_style sphere``, ``set density/disc`` so that m = 1, ``pair_style
gran/hooke/history 1e5 NULL 600 400 0.5 1`` -- LAMMPS multiplies damping by the
effective mass, 1/2 between disks -- ``fix wall/gran granular`` for floor and side
walls, with the constant tangential stiffness the classic ``hooke/history`` keyword no
longer gives there (`dem_throughput.wall_model`) -- and ``fix nve/sphere disc``), with
the box's top shrink-wrapped so a tall flight loses no disk.
LAMMPS's tangential law is the Cundall-Strack cap, tapbed's ``tangential =
"truncated"``; the config's ``material.tangential`` does not enter here.

Protocol, as ``tapbed simulate``:

- start: ``fresh`` drops the config's initial state (`sim.tap.initial_state`: the
  seed's dilute grid and velocities, the start tapbed's deposit has) in LAMMPS;
  ``deposit`` starts from tapbed's settled deposit of that seed instead (positions,
  velocities and spins; the contact histories are not carried over, so the first
  steps relax the tangential springs) for a same-start comparison.
- each tap: the half-sine y_box(t) = A sin(2 pi nu t), integrated in the box's frame
  (``fix wall/gran ... wiggle`` moves as A (1 - cos), not a half-sine): every disk's
  vertical velocity drops by A 2 pi nu as the pulse starts and again as it ends (the
  box's velocity jumps), and gravity is g (1 - Gamma sin(2 pi nu t)) during it.
  Forces depend only on relative velocities and positions, so this is the same
  motion as moving the walls.
- a tap (and the deposit) has settled when the kinetic energy per disk, translation
  and rotation, falls below ``--ke-tol`` (1e-8 m g d), checked every ``--check-every``
  steps after the pulse; the cap is ``equilibrium.max_settle_time`` after the pulse
  (for the deposit: the free fall of the top disk plus that), as tapbed's.
- measured then: phi in tapbed's window (`sim.measure.phi_window`, the exact areas of
  `acquisition.window_packing_fraction`), Sigma_ab = sum over disk-disk contacts of
  r_ij^a f_ij^b from ``compute pair/local dx dy fx fy p1 p2 force``: ``fx, fy`` there
  are the normal force only, ``p1, p2`` the tangential one (``single()`` of
  gran/hooke/history), their sum equals LAMMPS's own pair virial; contacts are the
  pairs with a force; z = 2 contacts / N; the kinetic energy.

``OUT/`` gets ``taps.csv`` (`sim.TAPS_COLUMNS`, then ``steps, volume, height,
max_speed, ke_per_disk`` and tapbed's wall columns ``n_wall_contacts, floor_fy,
left_fx, left_fy, right_fx, right_fy`` from the walls' ``contacts`` arrays) and
``run.json`` (config, seed, LAMMPS version and settings, steps, seconds), so ``tapbed
report OUT`` reads it as a run. After every tap LAMMPS writes a restart (pair and wall
shear histories included) and ``checkpoint.json`` names it, atomically; running the
same command again continues from the last finished tap, and with more ``--taps`` (or
a config whose protocol starts with the run's) it carries a finished run on, as
``tapbed simulate --resume --taps N`` does.
"""

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from acquisition import (TAPS_COLUMNS, InputError, atomic_write, package_version,  # noqa: E402
                         window_packing_fraction)
from sim import SimConfig, deposit, load_config  # noqa: E402
from sim.run import check_continuation  # noqa: E402
from sim.measure import phi_window  # noqa: E402
from sim.tap import initial_state  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from dem_throughput import lammps_bed, load_lammps, wall_fixes, wall_model  # noqa: E402

EXTRA_COLUMNS = ("steps", "volume", "height", "max_speed", "ke_per_disk")
WALL_COLUMNS = ("n_wall_contacts", "floor_fy", "left_fx", "left_fy", "right_fx", "right_fy")
"""tapbed's wall columns (`sim.measure.measure`), after ``EXTRA_COLUMNS``: runs written
before they were recorded hold NaN there."""
COLUMNS = TAPS_COLUMNS + EXTRA_COLUMNS + WALL_COLUMNS


def _peer_commands(cfg):
    """What the peer adds to a bed: tall box, tapping gravity, the pair compute."""
    dt = cfg.integration.dt
    return [
        "change_box all boundary f m p",
        "variable G equal 0.0", "variable w equal 1.0", "variable t0 equal 0",
        "variable np equal 0",
        # Gravity in the box's frame: g (1 - Gamma sin(w t)) during the pulse, t = (step - t0) dt.
        f"variable gmag equal \"1.0 - v_G*sin(v_w*(step - v_t0)*{dt:.17g})"
        f"*((step - v_t0) <= v_np)\"",
        "unfix grav", "fix grav all gravity v_gmag vector 0 -1 0",
        "compute pairs all pair/local dx dy fx fy p1 p2 force",
        "run 0"]


def new_instance(lammps, state, cfg):
    """A LAMMPS peer holding ``state``, ready to tap."""
    with tempfile.TemporaryDirectory() as tmp:
        lmp = lammps_bed(lammps, state, cfg, tmp, contacts=True)
    lmp.commands_list(_peer_commands(cfg))
    return lmp


def restored_instance(lammps, restart, cfg):
    """A LAMMPS peer continued from a restart file written by `tap_run`."""
    lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    lmp.commands_list([
        f"read_restart {restart}", "comm_modify vel yes",
        f"neighbor {cfg.integration.skin:.17g} bin", "neigh_modify delay 0 every 1 check yes",
        "fix move all nve/sphere disc", "fix plane all enforce2d",
        "fix grav all gravity 1.0 vector 0 -1 0",
        # The walls as lammps_bed defines them, re-issued after read_restart (which
        # restores their shear histories only for fixes of the same ID and style),
        # with each disk's wall force kept (`wall_forces`).
        *wall_fixes(cfg, contacts=True),
        f"timestep {cfg.integration.dt:.17g}", *_peer_commands(cfg)[1:]])
    return lmp


def _atoms(lmp):
    """Per-disk arrays in the order of atom ids: x, y, r, m, vx, vy, omega_z."""
    n = lmp.get_natoms()
    order = np.argsort(lmp.numpy.extract_atom("id")[:n])
    x = lmp.numpy.extract_atom("x")[:n][order]
    v = lmp.numpy.extract_atom("v")[:n][order]
    w = lmp.numpy.extract_atom("omega")[:n][order]
    r = lmp.numpy.extract_atom("radius")[:n][order]
    m = lmp.numpy.extract_atom("rmass")[:n][order]
    return x[:, 0].copy(), x[:, 1].copy(), r.copy(), m.copy(), v[:, 0].copy(), v[:, 1].copy(), \
        w[:, 2].copy()


def wall_forces(lmp, width):
    """Each disk's force from the floor and from the side walls, in the order of atom ids.

    Returns
    -------
    floor, side : (N, 3) ndarray
        Per disk: 1 where it touches, then the force ``fx, fy`` on it, [m g].
    left : (N,) bool
        Disks in the left half, whose side-wall force is the left wall's.
    """
    from lammps import LMP_STYLE_ATOM, LMP_TYPE_ARRAY
    n = lmp.get_natoms()
    order = np.argsort(lmp.numpy.extract_atom("id")[:n])
    floor, side = (np.asarray(lmp.numpy.extract_fix(name, LMP_STYLE_ATOM, LMP_TYPE_ARRAY))[:n][
        order][:, :3].copy() for name in ("floor", "side"))
    left = lmp.numpy.extract_atom("x")[:n][order][:, 0] < 0.5 * width
    return floor, side, left


def kinetic_per_disk(m, r, vx, vy, w):
    """Kinetic energy per disk, translation and rotation (I = m r^2 / 2), [m g d]."""
    return float(np.sum(0.5 * m * (vx ** 2 + vy ** 2) + 0.25 * m * r ** 2 * w ** 2) / m.size)


def _kick(lmp, dv):
    # Every disk's vertical velocity changes by dv: the box's velocity jumps by -dv.
    n = lmp.get_natoms()
    v = lmp.numpy.extract_atom("v")
    v[:n, 1] += dv


def settle(lmp, cfg, max_steps, ke_tol, check_every):
    """Run until the kinetic energy per disk is below ``ke_tol`` or ``max_steps``.

    Returns
    -------
    settled : bool
    steps : int
    """
    done = 0
    while done < max_steps:
        steps = min(check_every, max_steps - done)
        lmp.command(f"run {steps} pre no post no")
        done += steps
        _, _, r, m, vx, vy, w = _atoms(lmp)
        if kinetic_per_disk(m, r, vx, vy, w) < ke_tol:
            return True, done
    return False, done


def pulse(lmp, cfg, gamma, nu):
    """The half-sine pulse of one tap, in the box's frame; returns its steps."""
    dt = cfg.integration.dt
    omega = 2.0 * math.pi * nu
    amp = gamma / omega ** 2
    n_pulse = int(round(0.5 / nu / dt)) if amp > 0 else 0
    if n_pulse:
        step = int(lmp.get_thermo("step"))
        lmp.commands_list([f"variable G equal {gamma:.17g}", f"variable w equal {omega:.17g}",
                           f"variable t0 equal {step}", f"variable np equal {n_pulse}"])
        _kick(lmp, -amp * omega)
        lmp.command(f"run {n_pulse} pre no post no")
        _kick(lmp, -amp * omega)
        lmp.command("variable G equal 0.0")
    return n_pulse


def tap(lmp, cfg, gamma, nu, ke_tol, check_every):
    """One half-sine tap (`pulse`), then `settle`.

    Returns
    -------
    settled : bool
    steps : int
        Steps of the tap, pulse included.
    settle_time : float
        Time from the end of the pulse to equilibrium or the cap, [sqrt(d/g)].
    """
    n_pulse = pulse(lmp, cfg, gamma, nu)
    cap = int(math.ceil(cfg.equilibrium.max_settle_time / cfg.integration.dt))
    settled, steps = settle(lmp, cfg, cap, ke_tol, check_every)
    return settled, n_pulse + steps, steps * cfg.integration.dt


def measure_lammps(lmp, cfg):
    """tapbed's per-tap measurements of the bed LAMMPS holds (see the module docstring)."""
    from lammps import LMP_STYLE_LOCAL, LMP_TYPE_ARRAY
    x, y, r, m, vx, vy, w = _atoms(lmp)
    d = 2.0 * r
    xmin, xmax, ymin, ymax = phi_window(x, y, d, cfg.system.width)
    phi = (window_packing_fraction(x, y, r, xmin, xmax, ymin, ymax)
           if xmax > xmin and ymax > ymin else math.nan)
    pairs = lmp.numpy.extract_compute("pairs", LMP_STYLE_LOCAL, LMP_TYPE_ARRAY)
    pairs = np.zeros((0, 7)) if pairs is None else np.asarray(pairs).reshape(-1, 7)
    # Pairs within the cutoff that do not touch come back with all forces zero.
    pairs = pairs[(pairs[:, 6] != 0) | (pairs[:, 4] != 0) | (pairs[:, 5] != 0)]
    dx, dy = pairs[:, 0], pairs[:, 1]
    fx, fy = pairs[:, 2] + pairs[:, 4], pairs[:, 3] + pairs[:, 5]
    big = {"Sigma_xx": float(np.sum(dx * fx)), "Sigma_xy": float(np.sum(dx * fy)),
           "Sigma_yx": float(np.sum(dy * fx)), "Sigma_yy": float(np.sum(dy * fy))}
    volume = float(np.sum(math.pi * r ** 2) / phi) if phi > 0 else math.nan
    ke = kinetic_per_disk(m, r, vx, vy, w)
    floor, side, left = wall_forces(lmp, cfg.system.width)
    walls = {"n_wall_contacts": int(floor[:, 0].sum() + side[:, 0].sum()),
             "floor_fy": float(floor[:, 2].sum()),
             "left_fx": float(side[left, 1].sum()), "left_fy": float(side[left, 2].sum()),
             "right_fx": float(side[~left, 1].sum()), "right_fy": float(side[~left, 2].sum())}
    out = {**walls, "phi": phi, **big, **{"s" + k[1:]: v / volume for k, v in big.items()},
           "n_contacts": int(len(pairs)), "z": 2.0 * len(pairs) / x.size,
           "kinetic_energy": ke * x.size, "volume": volume, "height": float(np.max(y + r)),
           "max_speed": float(np.sqrt(np.max(vx ** 2 + vy ** 2))), "ke_per_disk": ke}
    return out


def _write(out, rows, meta):
    frame = pd.DataFrame(rows, columns=list(COLUMNS))
    atomic_write(out / "taps.csv", frame.to_csv(index=False, lineterminator="\n"))
    atomic_write(out / "run.json", json.dumps(meta, indent=2) + "\n")


def tap_run(lammps, cfg, out, start="fresh", ke_tol=1e-8, check_every=100, progress=True):
    """Deposit and tap ``cfg.protocol`` in LAMMPS, writing the run folder ``out``.

    Resumes from ``out/checkpoint.json`` when it is there and was written with the
    same config and settings; refuses another run's folder.

    Returns
    -------
    pandas.DataFrame
        The ``taps.csv`` table.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    settings = {"start": start, "ke_tol": ke_tol, "check_every": check_every,
                "pair_style": f"gran/hooke/history {cfg.material.k_n:g} NULL "
                              f"{2 * cfg.material.gamma_n:g} {2 * cfg.material.gamma_s:g} "
                              f"{cfg.material.mu:g} 1",
                "tangential": "truncated (LAMMPS's Cundall-Strack cap)",
                "walls": wall_model(cfg.material)}
    config = json.loads(json.dumps(cfg.to_dict()))
    ckpt = out / "checkpoint.json"
    rows, started = [], time.perf_counter()
    meta = {"config": config, "seed": cfg.seed, "version": package_version(), "engine": "LAMMPS",
            "lammps": settings, "steps_total": 0, "wall_seconds": 0.0, "taps_done": 0,
            "n_taps": cfg.protocol.n_taps, "status": "running", "deposition": None}
    if ckpt.exists():
        saved = json.loads(ckpt.read_text())
        if saved["meta"]["lammps"] != settings:
            raise InputError(ckpt, "lammps", "the run in this folder has other LAMMPS "
                                             "settings; use another folder")
        # A longer protocol that starts with the run's taps continues it, as in tapbed.
        check_continuation(ckpt, saved["meta"]["config"], config)
        meta = saved["meta"]
        rows = [row + [math.nan] * (len(COLUMNS) - len(row)) for row in saved["rows"]]
        meta.update(config=config, n_taps=cfg.protocol.n_taps, status="running")
        lmp = restored_instance(lammps, out / saved["restart"], cfg)
    elif (out / "taps.csv").exists():
        raise InputError(out, None, "already holds a run without a LAMMPS checkpoint; "
                                    "choose another output folder")
    else:
        state = deposit(cfg)[0] if start == "deposit" else initial_state(cfg)
        lmp = new_instance(lammps, state, cfg)
        dt = cfg.integration.dt
        fall = math.sqrt(2.0 * float(state.y.max())) + cfg.equilibrium.max_settle_time
        ok, steps = settle(lmp, cfg, int(math.ceil(fall / dt)), ke_tol, check_every)
        meta["deposition"] = {"steps": steps, "settled": ok, "time": steps * dt}
        meta["steps_total"] = steps
        meta["lammps_version"] = lmp.version()
    wall_before = meta["wall_seconds"]
    segments, gammas, nus = cfg.protocol.schedule()
    for k in range(len(rows), cfg.protocol.n_taps):
        gamma, nu = float(gammas[k]), float(nus[k])
        ok, steps, settle_time = tap(lmp, cfg, gamma, nu, ke_tol, check_every)
        m = measure_lammps(lmp, cfg)
        row = {"tap": k + 1, "segment": int(segments[k]), "gamma": gamma, "nu": nu,
               "settle_time": settle_time, "settled": bool(ok), "steps": steps, **m}
        rows.append([row[c] for c in COLUMNS])
        meta["steps_total"] += steps
        meta["taps_done"] = len(rows)
        meta["wall_seconds"] = wall_before + time.perf_counter() - started
        restart = f"checkpoint_{k + 1:06d}.restart"
        lmp.command(f"write_restart {out / restart}")
        atomic_write(ckpt, json.dumps({"restart": restart, "rows": rows, "meta": meta}) + "\n")
        for old in out.glob("checkpoint_*.restart"):
            if old.name != restart:
                old.unlink()
        _write(out, rows, meta)
        if progress:
            print(f"tap {k + 1}: phi {m['phi']:.4f} z {m['z']:.2f} settled={ok} "
                  f"{settle_time:.2f} sqrt(d/g), {steps} steps", flush=True)
    lmp.close()
    meta["status"] = "finished"
    meta["wall_seconds"] = wall_before + time.perf_counter() - started
    _write(out, rows, meta)
    return pd.read_csv(out / "taps.csv")


def with_taps(cfg, taps):
    """``cfg`` with its one protocol segment lasting ``taps`` taps (``--taps``)."""
    segments = cfg.protocol.segments
    if len(segments) != 1:
        raise InputError("--taps", None, f"needs a one-segment protocol, the config has "
                                         f"{len(segments)}")
    one = segments[0]
    return cfg.replace(protocol={"segments": [{"gamma": one.gamma, "nu": one.nu,
                                               "taps": taps}]})


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", help="tapbed simulate config (TOML); the paper's if left out")
    parser.add_argument("-o", "--out", required=True, help="output run folder")
    parser.add_argument("--start", default="fresh", choices=("fresh", "deposit"),
                        help="LAMMPS deposits the seed's initial state, or starts from "
                             "tapbed's deposit")
    parser.add_argument("--ke-tol", type=float, default=1e-8,
                        help="settled below this kinetic energy per disk [m g d]")
    parser.add_argument("--check-every", type=int, default=100, help="steps between checks")
    parser.add_argument("--taps", type=int,
                        help="taps of the config's one-segment protocol (more carries a "
                             "finished run on)")
    args = parser.parse_args(argv)
    lammps = load_lammps()
    if lammps is None:
        print('needs the lammps wheel: pip install -e ".[peer]"', file=sys.stderr)
        return 2
    try:
        cfg = load_config(args.config) if args.config else SimConfig()
        if args.taps is not None:
            cfg = with_taps(cfg, args.taps)
        tap_run(lammps, cfg, args.out, args.start, args.ke_tol, args.check_every)
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
