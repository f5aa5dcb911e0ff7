"""``tapbed simulate``: one DEM run of a tap protocol; flags override the config file."""

from pathlib import Path

from acquisition import InputError, Protocol
from sim import BlowUpError, SimConfig, load_config, simulate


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
    p.add_argument("--resume", action="store_true", help="continue the run in -o from its "
                                                         "checkpoint")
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


def run(args):
    base = load_config(args.config) if args.config else SimConfig()
    cfg = base.replace(**overrides(args, base))
    try:
        table = simulate(cfg, args.out, resume=args.resume, progress=not args.quiet)
    except BlowUpError as err:
        print(f"tapbed simulate: the run blew up at {err}; the last good checkpoint is kept "
              f"in {args.out}")
        return 1
    settled = int(table["settled"].sum())
    print(f"{len(table)} taps ({settled} settled) -> {args.out / 'taps.csv'}")
    return 0

