"""The ``tapbed`` command: one sub-command per module of `tapbed.commands`.

Each module in `tapbed.commands` defines ``register(subparsers)``, which adds
its sub-parser and sets ``func`` to the function that runs it. Bad input
anywhere surfaces as `acquisition.InputError`, printed as one line with exit
status 2.
"""

import argparse
import importlib
import sys

from acquisition import InputError

from . import __version__

__all__ = ["main"]

COMMANDS = ("demo", "inspect", "process", "simulate", "sweep", "report", "synth", "crosscheck")


def build_parser():
    parser = argparse.ArgumentParser(
        prog="tapbed",
        description="Tapped granular beds: photos -> packing fraction, DEM of the same "
                    "protocol, experiment-vs-simulation report.")
    parser.add_argument("--version", action="version", version=f"tapbed {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"tapbed.commands.{name}").register(sub)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return args.func(args) or 0
    except InputError as err:
        print(f"tapbed {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"tapbed {args.command}: interrupted; finished work is kept, "
              "run the same command again to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
