"""``tapbed process RUN... -o DIR``: tap photos -> phi.csv, centroids/, overlays/.

The batch itself is `imaging.process_runs` (its module docstring describes
every file written to DIR); this command checks the options and reports.
A run folder without photos (``images/`` missing or empty) is an error before
any work.
"""

import os
import sys
from pathlib import Path

from acquisition import InputError
from tapbed._output import check_output_folder

__all__ = ["register", "run"]


def register(sub):
    """Add the ``process`` sub-command to ``sub`` (an argparse subparsers object)."""
    p = sub.add_parser(
        "process", help="photos -> phi.csv, centroids/, overlays/",
        description="Find the beads in every tap photo of one or more run folders and "
                    "measure the packing fraction in the window; resumes where it stopped.")
    p.add_argument("runs", nargs="+", metavar="RUN", help="run folder(s) (see DESIGN 4)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="N",
                   help="worker processes (default: all cores, %(default)s here)")
    p.add_argument("--overlays", type=int, default=3, metavar="K",
                   help="overlay pictures per run, spread over its taps (default 3)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args):
    """Run ``tapbed process`` from parsed arguments; returns the exit status.

    0, or 1 when a photo failed inside tapbed (its row says so; it is tried
    again on the next call).
    """
    check_output_folder(args.output)
    if args.workers < 1:
        raise InputError("--workers", None, f"expected an integer >= 1, got {args.workers}")
    if args.overlays < 0:
        raise InputError("--overlays", None, f"expected an integer >= 0, got {args.overlays}")
    import imaging

    summary = imaging.process_runs(args.runs, args.output, workers=args.workers,
                                   overlays=args.overlays, progress=not args.quiet)
    print(f"tapbed process: {summary['photos']} photos ({summary['processed']} processed, "
          f"{summary['skipped']} already done), {summary['errors']} with errors, "
          f"{summary['warnings']} with warnings -> "
          f"{Path(args.output) / 'phi.csv'}")
    if summary["internal"]:
        print(f"tapbed process: {summary['internal']} photo(s) failed inside tapbed (see their "
              "rows in phi.csv); nothing was kept for them: run the same command again to "
              "retry, and report the error if it repeats", file=sys.stderr)
        return 1
    return 0
