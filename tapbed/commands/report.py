"""``tapbed report``: experiment and simulation folders -> DIR/index.html."""

from acquisition import InputError
from tapbed._output import check_output_folder

__all__ = ["register", "run"]


def register(sub):
    """Add the ``report`` sub-command to an argparse sub-parsers object."""
    p = sub.add_parser(
        "report", help="write the experiment-vs-simulation report (DIR/index.html)",
        description="Steady states, phi_min and Gamma_min, the paper's figures, the rescaled "
                    "overlay and the claims table, from processed experiments (phi.csv) and "
                    "simulation sweeps or runs (sweep.csv / taps.csv).")
    p.add_argument("--exp", nargs="+", action="extend", default=[], metavar="DIR",
                   help="processed experiment folder(s) (output of tapbed process)")
    p.add_argument("--sim", nargs="+", action="extend", default=[], metavar="DIR",
                   help="simulation sweep or run folder(s)")
    p.add_argument("-o", "--out", required=True, metavar="DIR", help="report folder to write")
    p.add_argument("--transient", type=int, default=None, metavar="TAPS",
                   help="taps to drop at the start of every run (default: detected, MSER-5)")
    p.add_argument("--bootstrap", type=int, default=200, metavar="B",
                   help="bootstrap replicates for the uncertainties (default 200)")
    p.add_argument("--seed", type=int, default=0, help="seed of the bootstrap (default 0)")
    p.add_argument("--note", action="append", default=[], metavar="TEXT",
                   help="a line to show at the top of the report (repeatable)")
    p.set_defaults(func=run)
    return p


def run(args):
    """Build the report; print where it is. Returns the exit status."""
    check_output_folder(args.out)
    from compare import build_report

    if not args.exp and not args.sim:
        raise InputError(None, "--exp/--sim", "at least one experiment or simulation folder")
    if args.transient is not None and args.transient < 0:
        raise InputError(None, "--transient", f"a number of taps >= 0, got {args.transient}")
    if args.bootstrap < 0:
        raise InputError(None, "--bootstrap", f"a number of replicates >= 0, got {args.bootstrap}")
    report = build_report(args.exp, args.sim, args.out, notes=args.note, transient=args.transient,
                          n_boot=args.bootstrap, seed=args.seed)
    counts = {}
    for c in report.claims:
        counts[c.verdict] = counts.get(c.verdict, 0) + 1
    summary = ", ".join(f"{n} {v}" for v, n in sorted(counts.items()))
    print(f"report written: {report.index}  (claims: {summary})")
    return 0
