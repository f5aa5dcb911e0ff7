"""``tapbed simulate``: one DEM run of a tap protocol; flags override the config file.

The config is the ``--config`` file, else, with ``--resume``, the one of the
run in ``-o`` (so a run goes on with more taps by ``--resume --taps N``
alone), else the paper's setup; the flags override it. Before any work the
run's memory and the least time of its deposit are estimated: a run that
cannot fit in memory is refused, and one whose deposit alone takes hours is
announced, each in one line.
"""

import sys
from pathlib import Path

from acquisition import InputError, Protocol
from sim import BlowUpError, SimConfig, load_config, simulate
from sim.config import as_recorded, footprint, from_dict
from sim.run import saved_meta
from tapbed._output import check_output_folder
from tapbed._resources import refuse_beyond_memory

# Above the whole-run throughput of our DEM on one core (benchmarks/dem_throughput.py:
# about 28 M particle-steps/s), so a time from it is a lower bound.
PARTICLE_STEPS_PER_S = 3.5e7
# A deposit expected to take longer than this gets a warning [s].
WARN_SECONDS = 3600.0


def register(sub):
    p = sub.add_parser("simulate", help="run the DEM: deposit, then tap (writes taps.csv, "
                                        "run.json, snapshots/)")
    p.add_argument("--config", type=Path, help="TOML config (DESIGN section 8)")
    p.add_argument("--gamma", type=float, help="peak acceleration of every tap [g]")
    p.add_argument("--nu", type=float, help="pulse frequency [sqrt(g/d)]")
    p.add_argument("--taps", type=int, help="number of taps")
    p.add_argument("--seed", type=int, help="seed of the initial configuration")
    p.add_argument("--n-particles", type=int, help="number of disks")
    p.add_argument("--width", type=float, help="box width [d]")
    p.add_argument("--mu", type=float, help="friction coefficient")
    p.add_argument("--gamma-n", type=float, help="normal damping [m sqrt(g/d)]")
    p.add_argument("--tangential", choices=("paper", "truncated"),
                   help="tangential law: the paper's Eq. 2 or the Cundall-Strack cap")
    p.add_argument("--snapshots", help='"last", "all", "none" or every K taps')
    p.add_argument("--resume", action="store_true",
                   help="continue the run in -o from its checkpoint, with its own config "
                        "unless --config is given (flags still override it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("-o", "--out", type=Path, required=True, help="output folder")
    p.set_defaults(func=run)


def overrides(args, base):
    """The nested-dict overrides that the command-line flags ask for."""
    over = {}

    def put(section, key, value):
        if value is not None:
            over.setdefault(section, {})[key] = value

    put("system", "n_particles", args.n_particles)
    put("system", "width", args.width)
    put("material", "mu", args.mu)
    put("material", "gamma_n", args.gamma_n)
    put("material", "tangential", args.tangential)
    if args.seed is not None:
        over["seed"] = args.seed
    if args.snapshots is not None:
        snap = args.snapshots
        over["output"] = {"snapshots": int(snap) if snap.isdigit() else snap}
    if args.gamma is not None or args.nu is not None or args.taps is not None:
        first = base.protocol.segments[0]
        if len(base.protocol.segments) > 1 and (args.gamma is None or args.nu is None
                                                or args.taps is None):
            raise InputError("--gamma/--nu/--taps", None,
                             "the config has a multi-segment protocol: give all three flags "
                             "to replace it with one segment, or none")
        try:
            proto = Protocol.constant(first.gamma if args.gamma is None else args.gamma,
                                      first.nu if args.nu is None else args.nu,
                                      first.taps if args.taps is None else args.taps)
        except ValueError as err:
            raise InputError("--gamma/--nu/--taps", None, str(err)) from None
        over["protocol"] = {"segments": proto.to_list()}
    return over


def _duration(seconds):
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.1f} {unit}"
    return f"{seconds:.0f} s"


def check_resources(cfg, where):
    """Refuse a run that cannot fit in memory; warn, in one line, of a deposit of hours.

    Parameters
    ----------
    cfg : SimConfig
    where : str
        What set ``n_particles`` (the flag or the config file), named in the error.

    Raises
    ------
    acquisition.InputError
        The run's state needs more memory than is available.
    """
    n = cfg.system.n_particles
    memory, steps = footprint(cfg)
    refuse_beyond_memory(memory, where, "system.n_particles", f"{n} disks",
                         lambda available: f"at most about {n * available / memory:.2g} disks")
    seconds = n * steps / PARTICLE_STEPS_PER_S
    if seconds > WARN_SECONDS:
        print(f"tapbed simulate: warning: {n} disks: the deposit alone is at least "
              f"{n * steps:.2g} particle-steps, {_duration(seconds)} at "
              f"{PARTICLE_STEPS_PER_S / 1e6:.0f} M particle-steps/s on one core",
              file=sys.stderr)


def _base(args):
    """The config the flags override: --config, the resumed run's own, or the paper's."""
    if args.resume:
        saved = saved_meta(args.out)
        if saved is None:
            raise InputError(args.out, "--resume", "holds no run to resume (no run.json or "
                                                   "checkpoint.npz); leave out --resume to "
                                                   "start one here")
        if args.config is None:
            return from_dict(as_recorded(saved.get("config", {})), source=args.out / "run.json")
    return load_config(args.config) if args.config else SimConfig()


def run(args):
    check_output_folder(args.out)
    base = _base(args)
    cfg = base.replace(**overrides(args, base))
    if args.n_particles is not None:
        where = "--n-particles"
    else:
        where = args.config or (args.out / "run.json" if args.resume else None)
    check_resources(cfg, where)
    try:
        table = simulate(cfg, args.out, resume=args.resume, progress=not args.quiet)
    except BlowUpError as err:
        print(f"tapbed simulate: the run blew up at {err}; the last good checkpoint is kept "
              f"in {args.out}")
        return 1
    settled = int(table["settled"].sum())
    print(f"{len(table)} taps ({settled} settled) -> {args.out / 'taps.csv'}")
    return 0
