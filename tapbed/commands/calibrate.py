"""``tapbed calibrate PHOTOS -o camera.toml``: a camera model from board photos (OpenCV).

A lab calibrates its camera once per lens and focus setting: 10 or more
photos of a flat chessboard (or symmetric circle grid) held at different
tilts and spread over the field, taken at the resolution the runs use.
Each photo's board is found (``cv2.findChessboardCorners`` and
``cornerSubPix``, or ``cv2.findCirclesGrid``); ``cv2.calibrateCamera`` fits
the camera matrix and the distortion (k1, k2, p1, p2; k3 with ``--fit-k3``).
The model is written as a plain TOML file (`acquisition.read_camera_model`
documents it) that a run's ``run.toml`` names::

    [camera]
    model = "../camera.toml"    # relative to the run folder

Then ``tapbed process`` undistorts the centroids and the cell's edges with it
(the lens's bow is no longer fitted to the walls), and only photos of the
model's size are accepted. A changed model file redoes the photos.
"""

import argparse
import re
import sys
from pathlib import Path

from acquisition import IMAGE_SUFFIXES, InputError
from tapbed._output import check_output_file

__all__ = ["register", "run"]


def _pattern(text):
    found = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not found:
        raise InputError("--pattern", None, f"expected COLSxROWS such as 9x6, got {text!r}")
    return int(found[1]), int(found[2])


def register(sub):
    """Add the ``calibrate`` sub-command to ``sub`` (an argparse subparsers object)."""
    p = sub.add_parser(
        "calibrate", help="a camera model from chessboard / circle-grid photos (OpenCV)",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("photos", metavar="PHOTOS_FOLDER",
                   help=f"folder of board photos ({', '.join(IMAGE_SUFFIXES)})")
    p.add_argument("--board", choices=("chessboard", "circles"), default="chessboard",
                   help="chessboard, or a symmetric grid of circles (default %(default)s)")
    p.add_argument("--pattern", required=True, metavar="COLSxROWS",
                   help="inner corners of the chessboard (not squares), or circles of the grid, "
                        "e.g. 9x6")
    p.add_argument("--square-mm", type=float, required=True, metavar="S",
                   help="distance between neighbouring corners or circles [mm] (kept in the "
                        "file; the model itself is in px)")
    p.add_argument("--fit-k3", action="store_true",
                   help="fit the sixth-order radial term too (wide-angle lenses)")
    p.add_argument("-o", "--output", required=True, metavar="FILE",
                   help="the camera model to write (TOML), e.g. camera.toml")
    p.set_defaults(func=run)


def run(args):
    """Run ``tapbed calibrate`` from parsed arguments; returns the exit status (0)."""
    out = Path(args.output)
    check_output_file(out)
    folder = Path(args.photos)
    if not folder.is_dir():
        raise InputError(folder, None, "expected a folder of calibration board photos")
    pattern = _pattern(args.pattern)
    photos = sorted(p for p in folder.iterdir()
                    if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not photos:
        raise InputError(folder, None, f"no photos ({', '.join(IMAGE_SUFFIXES)} files)")
    from acquisition import write_camera_model
    from imaging import calibrate_camera

    model, report = calibrate_camera(photos, args.board, pattern, args.square_mm,
                                     fit_k3=args.fit_k3)
    for path, problem, rms in report:
        if problem is None:
            print(f"tapbed calibrate: {path.name}: board found, reprojection rms {rms:.3f} px")
        else:
            print(f"tapbed calibrate: {path.name}: skipped, {problem}", file=sys.stderr)
    write_camera_model(model, out)
    k = model.camera_matrix
    dist = ", ".join(f"{v:+.5f}" for v in model.dist_coeffs)
    print(f"tapbed calibrate: {model.calibration['views']} views, rms {model.rms_px:.3f} px; "
          f"fx {k[0, 0]:.2f} fy {k[1, 1]:.2f} cx {k[0, 2]:.2f} cy {k[1, 2]:.2f} px; "
          f"distortion [{dist}] -> {out}")
    return 0
