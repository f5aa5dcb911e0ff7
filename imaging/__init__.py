"""imaging: tap photos -> subpixel bead centroids -> packing fraction in a window.

Conventions (DESIGN section 3): x = column, y = row, the centre of the
top-left pixel at (0, 0); millimetre coordinates have x from the left inner
wall and y pointing up from the cell floor.

Detection
---------
``process_photo(path, config) -> PhotoResult``
    Read a PNG / TIFF (8/16-bit) / JPEG and process it; a photo that fails
    gives ``status == "error"`` and the reason, never an exception.
``process_image(image, config) -> PhotoResult``
    The same on an array; raises `PhotoError` when the photo gives no phi.
    ``status`` is ``"ok"``, ``"warning"`` (measured with low confidence,
    why in ``error``) or ``"error"``; ``phi_err`` is phi's one-sigma
    uncertainty (centroid scatter, scale, window placement). A photo cropped
    to a cell square to the camera is read from its outermost straight
    edges, accepted only when its beads touch those faces and rest square on
    the floor; any other photo (the whole rig in view, turned, tilted, through
    a lens) has its cell found from the beads lining the inner faces, a
    homography to the cell's frame and the lens's bow fitted to the walls
    (`imaging._frame`), and is measured on the photo resampled onto that frame.
``ProcessConfig(cell_width_mm, bead_d_mm=1.0, margin_mm=4.0, px_per_mm=None,
scale_tolerance=0.01, bead_size_tolerance=0.06, min_quality=0.5,
centroid_err_d=None, touch_tolerance_d=0.15, setup=None, bead_count=None,
phi_err_max=5e-4)``
    The cell and the tolerances of the scale checks; ``setup`` the rig's
    camera model, region of interest and corners (`PhotoSetup`);
    ``bead_count`` the beads in the cell (run.toml ``beads.count``), any other
    number found a warning; ``phi_err_max`` the largest ``phi_err`` of a
    photo marked ok (run.toml ``window.phi_err_max``).
``PhotoSetup(camera=None, roi_px=None, corners_px=None, corners_height_mm=None,
corners_err_px=1.0, lens=None, run_frame=None)``, ``ProcessConfig(..., setup=PhotoSetup(...))``
    A calibrated lens (`acquisition.CameraModel`, applied to points), a
    region of interest and hand-given inner corners (`imaging._setup`), or
    without a calibration the lens's nominal focal length
    (``Lens(focal_length_mm, pixel_pitch_mm)``, `imaging._lens`: what makes
    a keystone's foreshortening known); ``tapbed process`` builds it from
    run.toml's ``[camera]`` and ``[roi]``, and `process_photo` reads the lens
    from the photo's EXIF tags where the setup names none.
``fit_run_frame(paths, config, photos=8) -> (RunFrame or None, problems)``,
``PhotoSetup(..., run_frame=RunFrame)``
    The cell's frame of a run whose camera stays put, fitted over several of
    its photos' walls and floor together (`imaging._run`: a keystone's tilt,
    which the JPEG blocks move by ~0.1 degree in each photo, is their mean),
    and each photo measured in it, placed at its own translation; a photo
    further from it than the run's photos lie is measured in its own frame,
    with a warning, and one whose own faces are not found or not the cell's
    in the run's frame, unmoved, with a warning. Photos of a cell shifted
    among them are fitted moved back; one far off the others is left out.
    ``tapbed process`` does so where run.toml's ``camera.fixed`` holds (the
    default).
``calibrate_camera(paths, board, pattern, square_mm) -> (CameraModel, report)``,
``undistort_points(model, x, y)``, ``distort_points(model, u, v)``
    OpenCV's calibration from board photos, and the model on points, [px].
``load_photo(path) -> (grey float32 in [0, 1], bit_depth)``
``draw_overlay(image, result, max_width=1600)`` / ``write_overlay(path, ...)``
    Centroids, window and cell edges over the photo.
``measurement_window(x_mm, y_mm, d_mm, cell_width_mm, margin_mm)`` and
``packing_fraction(x_mm, y_mm, d_mm, window)``
    The window rule and phi (exact disc-rectangle areas from `acquisition`),
    shared by the detector and the synthetic ground truth.

Batch
-----
``process_run(run_dir, out_dir=None, *, workers=1, overlays=3, progress=False)
-> DataFrame``
    Every photo of a run folder -> the phi table (`acquisition.PHI_COLUMNS`),
    with centroids, overlays and per-photo records in ``out_dir``; resumes.
``process_runs(run_dirs, out_dir, ...) -> summary dict``
    The same for several runs into one folder (``tapbed process``).

Synthetic photos (`imaging.synthetic`, public)
----------------------------------------------
``synthetic.render(x_mm, y_mm, d_mm, cell_width_mm, *, cell_height_mm=150.0,
z_mm=None, style="front", px_per_mm=26.0, bit_depth=8, seed=0, margin_mm=4.0,
nominal_d_mm=None, blur_px=None, noise=1.0, n_dust=None, gradient=0.12,
vignetting=0.15, jpeg_quality=None, border_mm=2.5, headroom_mm=5.0,
albedo_spread=0.04) -> (image ndarray, truth dict)``
``synthetic.write_photo(path, image, truth, truth_path=None) -> Path``
``synthetic.dense_packing(n_beads, cell_width_mm, d_mm=1.0, *, gap_mm=None,
crystal_fraction=0.5, vacancy_fraction=0.02, seed=0) -> (x_mm, y_mm, z_mm)``
``synthetic.score_detection(x_px, y_px, truth, match_d=0.25) -> dict``

Rig photos (`imaging.synthetic_rig`, public)
--------------------------------------------
A second renderer, written apart from the first and from the detector: the
whole cell as a lab camera sees it (walls with their outer faces, frame,
clamps, table; rotation, keystone, lens distortion, JPEG, glare, specks).
``synthetic_rig.render_rig(x_mm, y_mm, d_mm, z_mm=None, *, style="front",
px_per_mm=26.0, rotation_deg=0.0, keystone_deg=0.0, k1=0.0, jpeg_quality=None,
...) -> (image, truth)``, ``synthetic_rig.cell_to_photo``,
``synthetic_rig.photo_to_cell``, ``synthetic_rig.score_rig``.
"""

from . import synthetic, synthetic_rig
from ._batch import process_run, process_runs
from ._camera import calibrate_camera, distort_points, undistort_points
from ._lens import Lens
from ._load import PhotoError, load_photo, to_grey
from ._overlay import draw_overlay, write_overlay
from ._pipeline import PhotoResult, ProcessConfig, fit_run_frame, process_image, process_photo
from ._run import RunFrame
from ._setup import PhotoSetup
from ._warm import warm_up
from ._window import measurement_window, packing_fraction

__all__ = [
    "Lens",
    "PhotoError",
    "PhotoResult",
    "PhotoSetup",
    "ProcessConfig",
    "RunFrame",
    "calibrate_camera",
    "distort_points",
    "draw_overlay",
    "fit_run_frame",
    "load_photo",
    "measurement_window",
    "packing_fraction",
    "process_image",
    "process_photo",
    "process_run",
    "process_runs",
    "synthetic",
    "synthetic_rig",
    "to_grey",
    "undistort_points",
    "warm_up",
    "write_overlay",
]
