"""One frame for a run: a camera that stays put sees the cell alike in every tap's photo.

A photo's own walls place the cell to a few hundredths of a px, but the
tilt their convergence gives, and with it the heights' foreshortening, only
to ~0.1 degree at 26 px per bead through JPEG 60 (each 8 x 8 block's
quantisation moves the edge in it by ~0.13 px). Between taps a rig's
camera and cell keep their places, so the walls' edge points of several
of the run's photos fit one frame (`imaging._frame.frame_from_faces`): its
lines, its lens's bow and its tilt are then the photos' mean. Each photo is
placed in it at its own translation (a shaker's table comes to rest a few
um from where it was), which its own walls and floor give; a photo whose own
frame lies further from the run's than those of the photos it was fitted
to do (the camera knocked, the cell moved) is measured in its own frame,
with a warning.
"""

import math
from dataclasses import dataclass, replace

import numpy as np

from ._frame import CellFrame, _apply, frame_from_faces

__all__ = ["RunFrame", "place", "pool_faces"]

# Photos of a run pooled into its frame, and the fewest that make one: the
# tilt's noise falls as 1 / sqrt(photos), and eight take it from ~0.1
# degree (26 px per bead, JPEG 60) to that of an uncompressed photo.
RUN_FRAME_PHOTOS = 8
RUN_FRAME_MIN_PHOTOS = 3

# A photo's own frame and the run's placed at it lie apart by the noise of
# its walls (at the corners of a square the cell's width high: 0.04-0.16 px
# on a 28 mm cell at 26 px per bead through JPEG 60, 0.09-0.37 px on a
# 12 mm one at 24): beyond RUN_FRAME_SIGMAS times the rms distance of the
# photos the frame was fitted to, never less than MISMATCH_FLOOR_PX (a wall's
# edge error, `_frame.WALL_EDGE_ERR_PX`, each way), the photo is measured in
# its own frame. A largest distance of four corners from its rms: beyond
# four of it, about one photo in 10^4 of a rig that stayed put.
RUN_FRAME_SIGMAS = 4.0
MISMATCH_FLOOR_PX = 0.08


@dataclass(frozen=True)
class RunFrame:
    """The cell's frame pooled over photos of one run.

    Attributes
    ----------
    frame : CellFrame
        The frame the photos' faces fit together (`pool_faces`), at their
        mean translation.
    cell_width_mm : float, [mm]
    photos : tuple of str
        The photos it was fitted to.
    spread_px : float, [px]
        The rms distance of those photos' own frames from it (`place`).
    """

    frame: CellFrame
    cell_width_mm: float
    photos: tuple
    spread_px: float

    def __post_init__(self):
        if not isinstance(self.frame, CellFrame):
            raise TypeError(f"frame must be an imaging CellFrame, got {type(self.frame).__name__}")
        if not (math.isfinite(self.cell_width_mm) and self.cell_width_mm > 0):
            raise ValueError(f"cell_width_mm must be > 0 mm, got {self.cell_width_mm!r}")
        if not (math.isfinite(self.spread_px) and self.spread_px >= 0):
            raise ValueError(f"spread_px must be >= 0 px, got {self.spread_px!r}")
        object.__setattr__(self, "photos", tuple(str(p) for p in self.photos))

    def to_dict(self):
        """JSON-ready (the camera model is the setup's, not written)."""
        f = self.frame
        return {"cell_width_mm": self.cell_width_mm, "photos": list(self.photos),
                "spread_px": self.spread_px,
                "homography": f.homography.tolist(), "k1": f.k1,
                "centre_px": list(f.centre_px), "half_diagonal_px": f.half_diagonal_px,
                "px_per_mm": f.px_per_mm, "blur_px": f.blur_px,
                "scale_rel_err": f.scale_rel_err, "face_err_mm": dict(f.face_err_mm),
                "diagnostics": f.diagnostics}

    @classmethod
    def from_dict(cls, data, camera=None):
        """The frame `to_dict` wrote, through ``camera`` (the run's model) if it had one."""
        frame = CellFrame(homography=np.asarray(data["homography"], dtype=float),
                          k1=float(data["k1"]), centre_px=tuple(data["centre_px"]),
                          half_diagonal_px=float(data["half_diagonal_px"]),
                          px_per_mm=float(data["px_per_mm"]), blur_px=float(data["blur_px"]),
                          scale_rel_err=float(data["scale_rel_err"]),
                          face_err_mm=dict(data["face_err_mm"]),
                          diagnostics=data["diagnostics"], camera=camera)
        return cls(frame=frame, cell_width_mm=float(data["cell_width_mm"]),
                   photos=tuple(data["photos"]), spread_px=float(data["spread_px"]))

    @property
    def tolerance_px(self):
        """How far a photo's own frame may lie from the run's, [px] (`place`)."""
        return RUN_FRAME_SIGMAS * max(self.spread_px, MISMATCH_FLOOR_PX)


def pool_faces(faces, cell_width_mm, photos, camera=None, lens=None):
    """The run's frame from several of its photos' faces.

    Parameters
    ----------
    faces : sequence of imaging._frame.Faces
        From `imaging._frame.find_faces`, one per photo, photos of one size.
    cell_width_mm : float, [mm]
    photos : sequence of str
        What the faces came from (said in the frame's record).
    camera, lens :
        The run's calibration or lens (`imaging._frame.find_frame`).

    Returns
    -------
    RunFrame
        With the photos' own frames' rms distance from it.
    """
    frame = frame_from_faces(faces, cell_width_mm, camera=camera, lens=lens)
    k1 = None if camera is not None else frame.k1
    apart = [_moved(frame_from_faces(f, cell_width_mm, k1=k1, camera=camera, lens=lens).homography,
                    frame.homography, cell_width_mm)[2] for f in faces]
    return RunFrame(frame=frame, cell_width_mm=float(cell_width_mm), photos=tuple(photos),
                    spread_px=float(np.sqrt(np.mean(np.square(apart)))))


def _moved(own, run, width):
    # The run's homography `run` moved in the cell's plane to where the
    # photo's own `own` puts the bottom corners (cell mm -> undistorted
    # px, both): it, the move [mm], and the largest distance of the two at
    # the corners of a square `width` high [px].
    bottom = np.array([[0.0, 0.0], [width, 0.0]])
    ox, oy = _apply(own, bottom[:, 0], bottom[:, 1])
    bx, by = _apply(np.linalg.inv(run), ox, oy)
    shift = np.array([np.mean(bx - bottom[:, 0]), np.mean(by - bottom[:, 1])])
    moved = run @ np.array([[1.0, 0.0, shift[0]], [0.0, 1.0, shift[1]], [0.0, 0.0, 1.0]])
    square = np.array([[0.0, 0.0], [width, 0.0], [0.0, width], [width, width]])
    ux, uy = _apply(moved, square[:, 0], square[:, 1])
    vx, vy = _apply(own, square[:, 0], square[:, 1])
    return moved, shift, float(np.max(np.hypot(ux - vx, uy - vy)))


def place(own, run):
    """The run's frame at the translation where this photo shows the cell.

    Parameters
    ----------
    own : CellFrame
        The photo's own frame, found with the run's ``k1`` (or camera
        model), so that both map to the same undistorted px.
    run : RunFrame

    Returns
    -------
    frame : CellFrame
        The run's, moved to where the photo's walls and floor put their
        bottom corners.
    mismatch_px : float, [px]
        The largest distance between it and ``own`` at the corners of a
        square the cell's width high: past ``run.tolerance_px`` the two
        do not agree (the camera or the cell moved, or the photo's own
        walls are off the faces, which then misplace the run's frame too).
    """
    moved, shift, mismatch = _moved(own.homography, run.frame.homography, run.cell_width_mm)
    record = {"photos": len(run.photos), "mismatch_px": mismatch,
              "tolerance_px": run.tolerance_px, "shift_mm": [float(v) for v in shift]}
    diagnostics = dict(run.frame.diagnostics, run_frame=record)
    return replace(run.frame, homography=moved, blur_px=own.blur_px,
                   diagnostics=diagnostics, camera=own.camera), mismatch
