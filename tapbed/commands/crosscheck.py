"""``tapbed crosscheck``: our DEM against pymunk and closed forms, with a verdict per row."""

from pathlib import Path

from tapbed._output import check_output_folder


def register(sub):
    p = sub.add_parser("crosscheck", help="the pymunk cross-check scenes, with a verdict each")
    p.add_argument("-o", "--out", type=Path, default=Path("crosscheck"),
                   help="folder for crosscheck.csv and the figures (default ./crosscheck)")
    p.set_defaults(func=run)


def run(args):
    check_output_folder(args.out)
    # pymunk, behind sim.crosscheck, loads only when the cross-check runs.
    from sim.crosscheck import format_table, run_all

    # The paper's box with a pile of 60 disks: about four layers of 13.
    results = run_all(args.out, pile_kwargs={"n": 60, "width": 13.39})
    checks = [c for r in results for c in r.checks]
    print(format_table(checks))
    failed = [c for c in checks if not c.passed]
    print(f"{len(checks) - len(failed)}/{len(checks)} checks pass -> {args.out}")
    return 1 if failed else 0
