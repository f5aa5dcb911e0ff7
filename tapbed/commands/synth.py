"""``tapbed synth``: a virtual experiment's run folder, made from a DEM simulation.

See `tapbed.synth` for what the folder holds and how the simulation, the
photos and the accelerometer traces are made.
"""

import sys
from pathlib import Path

import imaging
from acquisition import InputError
from sim import BlowUpError
from tapbed._output import check_output_folder
from tapbed.synth import RENDERERS, synth_run

__all__ = ["register", "run"]


def _photos(text):
    if text == "all":
        return None
    if not text.isdigit() or int(text) < 1:
        raise InputError("--photos", None, f"expected 'all' or an integer K >= 1 (the last K "
                                           f"taps), got {text!r}")
    return int(text)


def register(sub):
    """Add the ``synth`` sub-command to ``sub`` (an argparse subparsers object)."""
    p = sub.add_parser(
        "synth", help="render a virtual experiment run folder from a DEM simulation",
        description="Tap a simulated bed at the experiment's geometry and pulse, photograph "
                    "it after the measured taps, record an accelerometer trace per tap and "
                    "write run.toml; the ground truth goes to RUN/truth/. The DEM box moves "
                    "as a position half-sine; the traces show the lab-style half-sine "
                    "acceleration pulse of the same Gamma and nu.")
    p.add_argument("--gamma", type=float, required=True, help="peak acceleration [g]")
    p.add_argument("--nu-hz", type=float, required=True, help="pulse frequency [Hz]")
    p.add_argument("--taps", type=int, default=40, help="number of taps (default %(default)s)")
    p.add_argument("--photos", default="all", metavar="K|all",
                   help="photograph the last K taps (the measured ones), or all (default)")
    p.add_argument("--seed", type=int, default=1, help="seed of the run (default %(default)s)")
    p.add_argument("--width-mm", type=float, default=12.0,
                   help="inner cell width [mm] (default %(default)s)")
    p.add_argument("--count", type=int, default=180, help="number of beads (default %(default)s)")
    p.add_argument("--diameter-mm", type=float, default=1.0,
                   help="bead diameter [mm], the DEM's length unit (default %(default)s)")
    p.add_argument("--gap-mm", type=float, default=1.15,
                   help="front-to-back plate gap [mm] (default %(default)s)")
    p.add_argument("--height-mm", type=float,
                   help="inner cell height [mm] (default: three bed heights)")
    p.add_argument("--margin-mm", type=float, default=4.0,
                   help="window margin inside walls, floor and surface [mm] (default %(default)s)")
    p.add_argument("--px-per-mm", type=float, default=26.0,
                   help="camera scale [px/mm] (default %(default)s)")
    p.add_argument("--style", choices=imaging.synthetic.STYLES, default="front",
                   help="bead appearance (default %(default)s)")
    p.add_argument("--renderer", choices=RENDERERS, default="plain",
                   help="photos cropped to the cell's inner faces (plain, default) or of the "
                        "whole rig: walls with their outer faces, frame, clamps, table, glare "
                        "(rig, imaging.synthetic_rig)")
    p.add_argument("--jpeg-quality", type=int, metavar="Q",
                   help="save the photos as JPEG at quality Q (1-100), as a lab camera "
                        "does (default: PNG, lossless)")
    p.add_argument("--phi-err-max", type=float, default=5e-4,
                   help="run.toml's window.phi_err_max: the largest phi_err of a photo "
                        "marked ok (default %(default)s)")
    p.add_argument("--tangential", choices=("paper", "truncated"), default="paper",
                   help="DEM tangential law: the paper's Eq. 2 (default) or the "
                        "Cundall-Strack cap, which settles faster")
    p.add_argument("--jitter", type=float, default=0.0,
                   help="relative spread of Gamma from tap to tap (default %(default)s)")
    p.add_argument("--noise", type=float, default=0.02,
                   help="trace white noise as a fraction of Gamma (default %(default)s)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in -o: the DEM from its checkpoint, keeping "
                        "photos and traces that exist; new photo settings (renderer, style, "
                        "scale, JPEG quality, window) photograph it again")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument("-o", "--out", type=Path, required=True, metavar="RUN", help="run folder")
    p.set_defaults(func=run)


def run(args):
    """Run ``tapbed synth`` from parsed arguments; returns the exit status."""
    check_output_folder(args.out)
    try:
        summary = synth_run(
            args.out, gamma=args.gamma, nu_hz=args.nu_hz, taps=args.taps,
            photos=_photos(args.photos), seed=args.seed, width_mm=args.width_mm,
            count=args.count, diameter_mm=args.diameter_mm, gap_mm=args.gap_mm,
            height_mm=args.height_mm, margin_mm=args.margin_mm, px_per_mm=args.px_per_mm,
            style=args.style, tangential=args.tangential, jitter=args.jitter,
            noise=args.noise, resume=args.resume, progress=not args.quiet,
            renderer=args.renderer, jpeg_quality=args.jpeg_quality,
            phi_err_max=args.phi_err_max)
    except BlowUpError as err:
        print(f"tapbed synth: the simulation blew up at {err}; its last good checkpoint is "
              f"kept in {args.out / 'truth' / 'sim'}")
        return 1
    sec = summary["seconds"]
    if summary["remade"]:
        print(f"tapbed synth: {summary['remade']} photo(s) made again: damaged, or made by "
              "other code than today's renderer or with other photo settings", file=sys.stderr)
    print(f"tapbed synth: {summary['taps']} taps, {summary['photos']} photos "
          f"({summary['rendered']} rendered now) -> {args.out} "
          f"[DEM {sec['simulate']:.0f} s, render {sec['render']:.0f} s]")
    return 0
