"""The ``tapbed`` command: one sub-command per module of `tapbed.commands`.

Each module in `tapbed.commands` defines ``register(subparsers)``, which adds
its sub-parser and sets ``func`` to the function that runs it. Only the module
of the command being run is imported: the others (numba, OpenCV, pymunk,
matplotlib behind them) stay unloaded, so ``tapbed --help`` and ``tapbed
--version`` answer at once; `COMMANDS` holds the one-line help they list. Bad
input anywhere surfaces as `acquisition.InputError`, printed as one line with
exit status 2.
"""

import argparse
import importlib
import signal
import sys

from . import __version__

__all__ = ["COMMANDS", "build_parser", "entry", "main", "parse_args"]

COMMANDS = {
    "demo": ("tapbed.commands.demo",
             "process the sample experiment, run a companion simulation, write the report"),
    "inspect": ("tapbed.commands.inspect",
                "check run folders; accelerometer traces -> pulses.csv"),
    "process": ("tapbed.commands.process", "photos -> phi.csv, centroids/, overlays/"),
    "simulate": ("tapbed.commands.simulate",
                 "run the DEM: deposit, then tap (writes taps.csv, run.json, snapshots/)"),
    "sweep": ("tapbed.commands.sweep",
              "run many simulations (grid and protocols) -> one folder per task, sweep.csv, "
              "sweep.json; resumes, or grows, the sweep in DIR"),
    "report": ("tapbed.commands.report",
               "write the experiment-vs-simulation report (DIR/index.html)"),
    "synth": ("tapbed.commands.synth",
              "render a virtual experiment run folder from a DEM simulation"),
    "watch": ("tapbed.commands.watch",
              "follow a run folder while the rig writes it: phi.csv, steady state, forecast"),
    "crosscheck": ("tapbed.commands.crosscheck",
                   "the pymunk cross-check scenes, with a verdict each"),
    "calibrate": ("tapbed.commands.calibrate",
                  "a camera model from chessboard / circle-grid photos (OpenCV)"),
}
"""Every sub-command: name -> (module, the one-line help ``tapbed --help`` lists)."""


def build_parser(command=None):
    """The ``tapbed`` parser, with the full sub-parser of ``command`` only.

    Parameters
    ----------
    command : str, optional
        The sub-command to be run: its module is imported and registers its
        options. Every other command gets a stub that only names it in the help.
    """
    parser = argparse.ArgumentParser(
        prog="tapbed",
        description="Tapped granular beds: photos -> packing fraction, DEM of the same "
                    "protocol, experiment-vs-simulation report.")
    parser.add_argument("--version", action="version", version=f"tapbed {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, summary) in COMMANDS.items():
        if name == command:
            importlib.import_module(module).register(sub)
        else:
            sub.add_parser(name, help=summary, add_help=False)
    return parser


def parse_args(*argv):
    """Parse a ``tapbed`` command line (the words after ``tapbed``) into its namespace.

    The command is the first word that is not an option; only its module is
    imported. argparse exits (status 0 for ``--help``/``--version``, 2 for a
    usage error) as it does for any command line.
    """
    command = next((word for word in argv if not word.startswith("-")), None)
    parser = build_parser(command if command in COMMANDS else None)
    args = parser.parse_args(list(argv))
    if args.command is None:
        parser.print_help()
        raise SystemExit(2)
    return args


def main(argv=None):
    """Run the ``tapbed`` command line ``argv`` (default ``sys.argv[1:]``); the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((word for word in argv if not word.startswith("-")), None)
    prog = f"tapbed {command}" if command in COMMANDS else "tapbed"
    # A Ctrl-C can land while a command's packages are still being imported,
    # not only while it works: both end in the same line.
    try:
        return _run(argv, prog)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted; finished work is kept, "
              "run the same command again to resume", file=sys.stderr)
        return 130


def entry():
    """The ``tapbed`` program: `main` on ``sys.argv``, then the process exits.

    Once the command has returned, its results are written; a Ctrl-C landing
    while the interpreter shuts down would only print a traceback from its
    exit handlers, so it is ignored from then on.
    """
    status = main()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return status


def _run(argv, prog):
    try:
        args = parse_args(*argv)
    except SystemExit as done:
        return done.code
    # Imported once a command is chosen: --help and --version need none of the packages.
    from acquisition import InputError

    try:
        return args.func(args) or 0
    except InputError as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(entry())
