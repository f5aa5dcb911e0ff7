"""``tapbed inspect RUN... [-o DIR]``: check run folders, measure every tap's pulse.

For each run folder: validate ``run.toml``, match photos and traces by tap
number, fit each accelerometer trace, write ``pulses.csv`` (``tap, gamma, nu,
clipped, status, error``) and print a summary: the measured Gamma and nu (mean
and standard deviation over the taps whose status is "ok") against the
commanded values, and the problems found in the folder.

``pulses.csv`` goes to ``DIR/<run folder name>/`` with ``-o DIR``, else into
the run folder itself. Every ``run.toml`` is checked before anything is
written, and each file is written atomically (temporary file, then rename), so
a bad run or an interruption leaves earlier results intact.
"""

import os
import sys
from pathlib import Path

from tqdm import tqdm

from acquisition import InputError, atomic_path, load_run, measure_pulses
from tapbed._output import check_output_folder

__all__ = ["register", "run"]


def register(sub):
    """Add the ``inspect`` sub-command to an argparse sub-parsers object."""
    parser = sub.add_parser(
        "inspect", help="check run folders; accelerometer traces -> pulses.csv",
        description="Check run folders (run.toml, images/, accel/) and fit every "
                    "accelerometer trace: writes pulses.csv (tap, gamma, nu, clipped, "
                    "status, error) per run and prints the measured Gamma and nu "
                    "against the commanded ones.")
    parser.add_argument("runs", nargs="+", metavar="RUN", type=Path,
                        help="run folder(s), each holding run.toml")
    parser.add_argument("-o", "--output", metavar="DIR", type=Path, default=None,
                        help="write DIR/<run name>/pulses.csv (default: into each run folder)")
    parser.set_defaults(func=run)


def _stats(values):
    if values.size == 0:
        return "n/a"
    spread = values.std(ddof=1) if values.size > 1 else 0.0
    return f"{values.mean():.4g} +- {spread:.2g}"


def _summary(folder, pulses, written):
    cfg = folder.config.pulse
    lines = [f"{folder.name} ({folder.path}): {len(folder.images)} photos, "
             f"{len(folder.traces)} traces",
             f"  commanded  Gamma {cfg.gamma:.4g}   nu {cfg.nu_hz:.4g} Hz"]
    if len(pulses):
        ok = pulses[pulses.status == "ok"]
        counts = ", ".join(f"{int((pulses.status == s).sum())} {s}"
                           for s in ("ok", "clipped", "error"))
        gamma, nu = ok.gamma.to_numpy(), ok.nu.to_numpy()
        lines.append(f"  measured   Gamma {_stats(gamma)}   nu {_stats(nu)} Hz   "
                     f"(mean +- sd over ok taps; {counts})")
        if gamma.size:
            lines.append(f"  deviation  Gamma {100 * (gamma.mean() / cfg.gamma - 1):+.2f}%   "
                         f"nu {100 * (nu.mean() / cfg.nu_hz - 1):+.2f}%")
        errors = pulses[pulses.status == "error"]
        for tap, why in zip(errors.tap[:5], errors.error[:5]):
            # Every line names its file; a reading error does already.
            trace = folder.traces[int(tap)]
            lines.append(f"  tap {tap}: {why}" if str(trace) in why else
                         f"  tap {tap}: {trace}: {why}")
        if len(errors) > 5:
            lines.append(f"  ... and {len(errors) - 5} more taps without a result "
                         "(see pulses.csv)")
    else:
        lines.append("  no accelerometer traces (accel/): Gamma and nu are the commanded ones")
    for problem in folder.problems:
        # Problems are worded relative to the run folder ("images/: ...").
        lines.append(f"  problem: {folder.path}{os.sep}{problem}")
    lines.append(f"  wrote {written}")
    return "\n".join(lines)


def run(args):
    """Run ``tapbed inspect``; returns the exit status (0).

    Raises
    ------
    InputError
        For a missing run folder or a bad ``run.toml`` (exit status 2 via the CLI),
        before any file is written.
    """
    if args.output is not None:
        check_output_folder(args.output)
    folders = [load_run(path) for path in args.runs]
    if args.output is not None:
        names = [f.name for f in folders]
        same = sorted({n for n in names if names.count(n) > 1})
        if same:
            raise InputError("-o", None, f"expected run folders with distinct names, "
                                         f"{', '.join(same)} appears twice; inspect them "
                                         "one at a time or without -o")
    for folder in folders:
        out_dir = folder.path if args.output is None else args.output / folder.name
        out_dir.mkdir(parents=True, exist_ok=True)
        pulses = measure_pulses(
            folder, progress=lambda taps, name=folder.name: tqdm(
                taps, desc=f"inspect {name}", unit="trace", disable=None, file=sys.stderr))
        target = out_dir / "pulses.csv"
        with atomic_path(target) as tmp:
            pulses.to_csv(tmp, index=False, float_format="%.8g")
        print(_summary(folder, pulses, target))
    return 0
