"""Camera models: what a calibration recovers, and what it gives a rig photo.

1. Calibration. 12 board photos (480 x 360 px) through a known camera
   (fx 420, fy 424, cx 243.3, cy 176.8 px; barrel k1 = -0.12, k2 = 0), drawn
   by the test suite's renderer (``tests/imaging/_chessboard.py``: a pinhole
   and OpenCV's radial model written from their definitions, every pixel
   traced back through the lens, no OpenCV projection), for a chessboard and
   a circle grid; `imaging.calibrate_camera` on each. Prints each value,
   the truth, the fit's sd and the error in sd, and the rms reprojection
   error; then the rms bow (px) of straight lines across the field before
   and after undistortion with the calibrated model.

2. Rig photos (`imaging.synthetic_rig`: the whole cell in view, rotated 1.5
   degrees; ring and front light at 24 px per bead, a 12 mm cell of 260
   beads, or with ``--full`` the paper's 28 mm cell of 900 beads): the same
   bed photographed without distortion, through a barrel lens k1 = -0.02
   (over the half-diagonal) measured without a model (the walls' bow fits
   k1), and through that lens with the matching camera model. Prints
   status, recall, precision, centroid rms [d] and phi - true phi.

Run:  python benchmarks/camera_model.py            (~2 min on one core)
      python benchmarks/camera_model.py --full     (the 28 mm cell, ~4 min)
"""

import argparse
import importlib.util
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from imaging import (PhotoSetup, ProcessConfig, PhotoError, calibrate_camera, process_image,
                     synthetic, synthetic_rig, undistort_points)


def _chessboard_module():
    path = Path(__file__).resolve().parent.parent / "tests" / "imaging" / "_chessboard.py"
    spec = importlib.util.spec_from_file_location("chessboard_renderer", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _bow(x, y):
    pts = np.column_stack([x, y]) - [x.mean(), y.mean()]
    return float(np.linalg.svd(pts, compute_uv=False)[-1] / np.sqrt(len(x)))


def calibration_table(cb):
    truth = {"fx": cb.K_TRUE[0, 0], "fy": cb.K_TRUE[1, 1], "cx": cb.K_TRUE[0, 2],
             "cy": cb.K_TRUE[1, 2], "k1": cb.DIST_TRUE[0], "k2": cb.DIST_TRUE[1]}
    print("calibration (12 views, 480 x 360 px, 7x5 points, 12 mm)")
    print(f"{'board':<11}{'value':>6}{'fitted':>12}{'true':>10}{'sd':>10}{'err/sd':>8}")
    for board in ("chessboard", "circles"):
        with tempfile.TemporaryDirectory() as tmp:
            paths = []
            for k in range(len(cb.POSES)):
                grey, _ = cb.render_board(*cb.pose(k), seed=k, board=board)
                paths.append(Path(tmp) / f"{board}_{k:02d}.png")
                cv2.imwrite(str(paths[-1]), np.rint(grey * 255).astype(np.uint8))
            start = time.perf_counter()
            model, _ = calibrate_camera(paths, board, cb.PATTERN, cb.SQUARE_MM)
            seconds = time.perf_counter() - start
        k, sd = model.camera_matrix, model.calibration["sd"]
        fitted = {"fx": k[0, 0], "fy": k[1, 1], "cx": k[0, 2], "cy": k[1, 2],
                  "k1": model.dist_coeffs[0], "k2": model.dist_coeffs[1]}
        for name, true in truth.items():
            print(f"{board:<11}{name:>6}{fitted[name]:>12.4f}{true:>10.4f}{sd[name]:>10.4f}"
                  f"{(fitted[name] - true) / sd[name]:>+8.2f}")
        bows = []
        t = np.linspace(-105.0, 105.0, 40)
        for height in (-72.0, 72.0):
            x, y = cb.project(np.column_stack([t, np.full_like(t, height),
                                               np.full_like(t, 200.0)]))
            bows.append((_bow(x, y), _bow(*undistort_points(model, x, y))))
        print(f"{board:<11}  rms reprojection {model.rms_px:.3f} px; {seconds:.1f} s; lines "
              "near the top and bottom edges bow "
              + ", ".join(f"{a:.2f} -> {b:.3f} px" for a, b in bows))


def rig_table(full):
    cell, n = (28.0, 900) if full else (12.0, 260)
    x, y, z = synthetic.dense_packing(n, cell, seed=3)
    print(f"\nrig photos ({cell:g} mm cell, {n} beads, 24 px per bead, rotated 1.5 degrees)")
    print(f"{'style':<7}{'photo':<34}{'status':<9}{'recall':>7}{'prec.':>7}{'rms [d]':>9}"
          f"{'dphi':>10}{'phi_err':>9}")
    for style in ("ring", "front"):
        for label, k1, with_model in (("no distortion", 0.0, False),
                                      ("barrel k1 -0.02, no model", -0.02, False),
                                      ("barrel k1 -0.02, camera model", -0.02, True)):
            image, truth = synthetic_rig.render_rig(
                x, y, 1.0, z, cell_width_mm=cell, style=style, px_per_mm=24.0,
                rotation_deg=1.5, k1=k1, seed=10, margin_mm=2.0 if not full else 4.0)
            setup = PhotoSetup(camera=synthetic_rig.camera_model(truth)) if with_model else None
            config = ProcessConfig(cell_width_mm=cell, margin_mm=2.0 if not full else 4.0,
                                   setup=setup)
            try:
                r = process_image(image, config)
            except PhotoError as err:
                print(f"{style:<7}{label:<34}error    {str(err)[:60]}")
                continue
            s = synthetic_rig.score_rig(r.x_mm, r.y_mm, truth)
            print(f"{style:<7}{label:<34}{r.status:<9}{s['recall']:>7.3f}{s['precision']:>7.3f}"
                  f"{s['rms_d']:>9.4f}{r.phi - truth['phi']:>+10.1e}{r.phi_err:>9.1e}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--full", action="store_true", help="the paper's 28 mm, 900-bead cell")
    args = parser.parse_args()
    calibration_table(_chessboard_module())
    rig_table(args.full)


if __name__ == "__main__":
    main()
