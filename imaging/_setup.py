"""What a lab tells imaging about its rig beyond the cell: lens, region of interest, corners.

``PhotoSetup(camera=None, roi_px=None, corners_px=None, corners_height_mm=None,
corners_err_px=1.0, lens=None, run_frame=None)`` is `ProcessConfig.setup`:

- ``camera``: the calibrated lens (`acquisition.CameraModel`), applied to
  points (`imaging._camera`); the photos must have the model's size.
- ``lens``: without a calibration, the lens's nominal focal length and the
  pixel pitch (`imaging._lens`, from run.toml or the photo's EXIF): what
  makes a keystone's foreshortening known.
- ``roi_px``: a polygon (a rectangle is four vertices) in photo px outside
  which nothing is looked at: `prepare_photo` cuts the photo to the
  region's bounding box and fills the rest outside it with the region's
  median grey, so no bead, edge or clutter there is seen; results come back
  in the photo's px (`Crop.uncrop`). Without a camera model the lens's bow
  is then fitted about the region's centre.
- ``corners_px``: the cell's inner corners by hand (bottom-left,
  bottom-right, top-right, top-left, photo px), the top ones
  ``corners_height_mm`` above the floor: the homography comes from them
  (`frame_from_corners`) instead of from the faces found.
- ``run_frame``: the cell's frame fitted over several photos of the run
  (`imaging._run`), each photo placed in it at its own translation; in
  the px of the photo cut to the region of interest, as its photos were.
"""

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from acquisition import CameraModel, InputError, corners_problem

from ._camera import undistort_points
from ._frame import CellFrame, find_bed
from ._lens import Lens
from ._load import PhotoError
from ._run import RunFrame

__all__ = ["Crop", "PhotoSetup", "check_inside", "frame_from_corners", "prepare_photo"]


def _points(value, name):
    pts = np.asarray(value, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.isfinite(pts).all():
        raise ValueError(f"{name} must be a sequence of (x, y) points in px, got {value!r}")
    return tuple((float(x), float(y)) for x, y in pts)


def check_inside(points, width, height):
    """The first point outside a ``width`` x ``height`` px photo, as a message, or None."""
    for x, y in points:
        if not (-0.5 <= x <= width - 0.5 and -0.5 <= y <= height - 0.5):
            return (f"expected points inside the {width} x {height} px photo (x in [-0.5, "
                    f"{width - 0.5:g}], y in [-0.5, {height - 0.5:g}]), got ({x:g}, {y:g})")
    return None


@dataclass(frozen=True)
class PhotoSetup:
    """The lens, the region of interest and hand-given corners of a run's photos.

    Attributes
    ----------
    camera : acquisition.CameraModel or None
    roi_px : tuple of (x, y) or None, [px]
        Polygon vertices (>= 3) in the photo; nothing outside is looked at.
    corners_px : tuple of 4 (x, y) or None, [px]
        The cell's inner corners: bottom-left, bottom-right, top-right,
        top-left, as the photo shows them (before any lens correction).
    corners_height_mm : float or None, [mm]
        Height of the top corners above the floor (required with them).
    corners_err_px : float, [px]
        One-sigma placement error of each hand-given corner (default 1 px: a
        corner clicked on a zoomed photo); enters phi_err.
    lens : imaging.Lens or None
        The lens's nominal focal length, for a photo without ``camera``.
    run_frame : imaging.RunFrame or None
        The frame the run's photos share (`imaging.fit_run_frame`); not
        with ``corners_px``, which place every photo's frame themselves.
    """

    camera: CameraModel | None = None
    roi_px: tuple | None = None
    corners_px: tuple | None = None
    corners_height_mm: float | None = None
    corners_err_px: float = 1.0
    lens: Lens | None = None
    run_frame: RunFrame | None = None

    def __post_init__(self):
        if self.camera is not None and not isinstance(self.camera, CameraModel):
            raise TypeError(f"camera must be an acquisition.CameraModel, got "
                            f"{type(self.camera).__name__}")
        if self.roi_px is not None:
            roi = _points(self.roi_px, "roi_px")
            if len(roi) < 3 or cv2.contourArea(np.asarray(roi, dtype=np.float32)) == 0:
                raise ValueError(f"roi_px must be a polygon of >= 3 points with an area, "
                                 f"got {self.roi_px!r}")
            object.__setattr__(self, "roi_px", roi)
        if self.corners_px is not None:
            corners = _points(self.corners_px, "corners_px")
            problem = corners_problem(corners)
            if problem:
                raise ValueError(f"corners_px: {problem}")
            if not (self.corners_height_mm is not None and self.corners_height_mm > 0):
                raise ValueError("corners_height_mm must be > 0 mm with corners_px, got "
                                 f"{self.corners_height_mm!r}")
            object.__setattr__(self, "corners_px", corners)
        if self.lens is not None and not isinstance(self.lens, Lens):
            raise TypeError(f"lens must be an imaging.Lens, got {type(self.lens).__name__}")
        if not (math.isfinite(self.corners_err_px) and self.corners_err_px > 0):
            raise ValueError(f"corners_err_px must be > 0 px, got {self.corners_err_px!r}")
        if self.run_frame is not None:
            if not isinstance(self.run_frame, RunFrame):
                raise TypeError(f"run_frame must be an imaging.RunFrame, got "
                                f"{type(self.run_frame).__name__}")
            if self.corners_px is not None:
                raise ValueError("run_frame and corners_px exclude each other: hand-given "
                                 "corners place every photo's frame")


@dataclass(frozen=True)
class Crop:
    """A photo cut to its region of interest: where the cut lies, and the setup for it.

    Attributes
    ----------
    offset : tuple of 2 int, [px]
        The cut's top-left pixel in the photo.
    setup : PhotoSetup
        The setup in the cut's px: no region, the camera's principal point
        and the corners moved by ``-offset``.
    """

    offset: tuple
    setup: PhotoSetup

    def uncrop(self, result):
        """A `PhotoResult` of the cut, in the photo's px."""
        ox, oy = self.offset
        diagnostics = dict(result.diagnostics, roi_offset_px=[ox, oy])
        if "outline_px" in diagnostics:
            diagnostics["outline_px"] = {name: [[x + ox, y + oy] for x, y in line]
                                         for name, line in diagnostics["outline_px"].items()}
        return replace(result, x_px=result.x_px + ox, y_px=result.y_px + oy,
                       diagnostics=diagnostics)


def _moved_camera(camera, ox, oy, size):
    # The same lens seen through a cut: OpenCV's distortion acts on
    # coordinates about the principal point, so moving that point is exact.
    k = camera.camera_matrix.copy()
    k[0, 2] -= ox
    k[1, 2] -= oy
    return CameraModel(camera_matrix=k, dist_coeffs=camera.dist_coeffs, image_size=size,
                       rms_px=camera.rms_px, source=camera.source)


def prepare_photo(grey, setup):
    """Check a photo against the setup; cut it to the region of interest and mask it.

    Parameters
    ----------
    grey : (H, W) float32 ndarray
    setup : PhotoSetup or None

    Returns
    -------
    grey : float32 ndarray
        ``grey`` itself when there is no region; else the region's bounding
        box, filled outside the region with the region's median grey (a
        flat fill: no bead's ring, no edge beyond the region's own border).
        The detector then looks for the bed about the region's centre, not
        the photo's.
    crop : Crop or None
        Where the cut lies (None: not cut).

    Raises
    ------
    PhotoError
        The photo's size is not the camera model's, or the region or the
        corners reach outside it.
    """
    if setup is None:
        return grey, None
    h, w = grey.shape
    if setup.camera is not None:
        try:
            setup.camera.check_size(w, h, "the photo")
        except InputError as err:
            raise PhotoError(str(err)) from None
    for name, pts in (("roi", setup.roi_px), ("roi.corners", setup.corners_px)):
        problem = None if pts is None else check_inside(pts, w, h)
        if problem:
            raise PhotoError(f"run.toml: {name}: {problem}")
    if setup.roi_px is None:
        return grey, None
    poly = np.asarray(setup.roi_px)
    x0, y0 = (max(0, int(math.floor(v))) for v in poly.min(axis=0))
    x1, y1 = min(w - 1, int(math.ceil(poly[:, 0].max()))), min(h - 1,
                                                               int(math.ceil(poly[:, 1].max())))
    cut = grey[y0:y1 + 1, x0:x1 + 1]
    mask = np.zeros(cut.shape, dtype=np.uint8)
    # fillPoly draws on integer pixel centres: 4 bits of subpixel shift
    # place the vertices to 1/16 px.
    shift = 4
    vertices = np.rint((poly - [x0, y0]) * (1 << shift)).astype(np.int32)
    cv2.fillPoly(mask, [vertices], 1, lineType=cv2.LINE_8, shift=shift)
    inside = mask.astype(bool)
    if inside.sum() < 100:
        raise PhotoError("run.toml: roi: the region covers fewer than 100 pixels of the photo")
    out = cut.copy()
    out[~inside] = np.float32(np.median(cut[inside]))
    corners = (None if setup.corners_px is None
               else tuple((x - x0, y - y0) for x, y in setup.corners_px))
    camera = (None if setup.camera is None
              else _moved_camera(setup.camera, x0, y0, (cut.shape[1], cut.shape[0])))
    moved = replace(setup, roi_px=None, corners_px=corners, camera=camera)
    return out, Crop(offset=(x0, y0), setup=moved)


def frame_from_corners(grey, setup, cell_width_mm, bead_d_mm):
    """The cell's frame from hand-given inner corners, and the bed's candidates.

    Parameters
    ----------
    grey : (H, W) float32 ndarray
    setup : PhotoSetup
        With ``corners_px`` (and the camera, if any).
    cell_width_mm, bead_d_mm : float, [mm]

    Returns
    -------
    frame : CellFrame
        The homography from the four corners (undistorted by the camera
        model when there is one); uncertainties from ``corners_err_px``.
    bed : imaging._frame.Bed
        The bed at the corners' scale (`imaging._frame.find_bed`).
    """
    h, w = grey.shape
    corners = np.asarray(setup.corners_px)
    if setup.camera is not None:
        corners = np.column_stack(undistort_points(setup.camera, corners[:, 0], corners[:, 1]))
    height = setup.corners_height_mm
    cell = np.array([[0.0, 0.0], [cell_width_mm, 0.0], [cell_width_mm, height], [0.0, height]])
    homography = cv2.getPerspectiveTransform(cell.astype(np.float32),
                                             corners.astype(np.float32)).astype(float)
    s = float(np.linalg.norm(corners[1] - corners[0]) / cell_width_mm)
    bed = find_bed(grey, s * bead_d_mm)
    left, right = corners[3] - corners[0], corners[2] - corners[1]
    cos = float(np.dot(left, right) / (np.linalg.norm(left) * np.linalg.norm(right)))
    err = setup.corners_err_px
    diagnostics = {"from": "corners given in run.toml",
                   "corners_px": [list(c) for c in setup.corners_px],
                   "faces": {"walls_converge_deg": math.degrees(math.acos(min(1.0, cos)))},
                   "k1": 0.0, "k1_fitted": False, "bead_d_px": s * bead_d_mm,
                   "bed_candidates": int(bed.x.size)}
    frame = CellFrame(
        homography=homography, k1=0.0, centre_px=(0.5 * (w - 1), 0.5 * (h - 1)),
        half_diagonal_px=0.5 * math.hypot(w, h), px_per_mm=s,
        # The blur is not measured here: the detector's guard at the faces
        # takes the larger of this and its own floor.
        blur_px=max(0.8, 0.03 * s * bead_d_mm),
        # Two corners err_px apart each place the width.
        scale_rel_err=math.sqrt(2) * err / (s * cell_width_mm),
        face_err_mm={name: err / s for name in ("left", "right", "floor")},
        diagnostics=diagnostics, camera=setup.camera)
    return frame, bed
