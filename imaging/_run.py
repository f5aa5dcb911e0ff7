"""One frame for a run: a camera that stays put sees the cell alike in every tap's photo.

A photo's own walls place the cell to a few hundredths of a px, but the
tilt their convergence gives, and with it the heights' foreshortening, only
to ~0.07 degree at 26 px per bead through JPEG 60: each 8 x 8 block keeps
its mean to a step of 1.6 grey levels (0.47 rms), which moves the edge of a
wall 30 levels brighter than the plate by ~0.13 px. Between taps a rig's
camera and cell keep their places, so the walls' edge points of several of
the run's photos fit one frame (`imaging._frame.frame_from_faces`): its
lines, its lens's bow and its tilt are then the photos' mean. Each photo is
placed in it at its own translation (a shaker's table comes to rest a few
um from where it was), which its own walls and floor give; a photo whose own
frame lies further from the run's than those of the photos it was fitted
to do (the camera knocked, the cell moved, or its own walls misread) is
measured in its own frame, with a warning. Photos of a cell shifted among
them are fitted together moved back by their own translations, and one
whose own frame lies far off the others' is left out of the fit.
"""

import math
from dataclasses import dataclass, replace

import numpy as np

from ._frame import WALL_EDGE_ERR_PX, CellFrame, _apply, frame_from_faces
from ._load import PhotoError

__all__ = ["RunFrame", "place", "pool_faces"]

# Photos of a run pooled into its frame, and the fewest that make one: the
# tilt's noise falls as 1 / sqrt(photos), and eight take it from 0.074
# degree rms (eight packings at 26 px per bead through JPEG 60) to 0.026,
# that of one uncompressed photo (0.03).
RUN_FRAME_PHOTOS = 8
RUN_FRAME_MIN_PHOTOS = 3

# A photo's own frame and the run's placed at it lie apart by the noise of
# the photo's walls (`_moved`: across at the corners of a square the cell's
# width high, and that square's height at each wall, which the walls'
# convergence gives, the most), each offset measured as its rms over the
# photos the frame was fitted to, never less than a wall's edge error
# (`_frame.WALL_EDGE_ERR_PX`). A photo with an offset beyond RUN_FRAME_SIGMAS
# of those is measured in its own frame, with a warning. On the bundled
# sample (each run's frame from its first 8 photos) 148 of the 149 photos
# whose own faces are found lie within 3.1 rms; a wall misread on another
# edge comes to 353. A camera turned by 0.1 degree (tests' 12 mm cell at 24
# px per bead) reads 8.4, its phi 5.6e-4 off in the run's frame, and one
# turned by 0.05 degree 4.2.
RUN_FRAME_SIGMAS = 6.0

# A photo left out of the run's frame: its own frame's largest offset from
# the frame the photos fit together, in the rms of the other photos'
# offsets (`_outlying`), past this. A wall found on another edge lies
# hundreds off (tap 27 of the bundled sample's nu50hz_g30.0 with the run's
# first 7: 349); the photos of a still camera's runs up to 5.8 (the rig
# benchmark's 48 runs of 8 of seed 11, without a lens; back light at 26 px
# per bead the most) and 3.6 (the bundled sample's runs, their first 8).
LEAVE_OUT_SIGMAS = 20.0

# How much more a wall's edge points may scatter about the line fitted to
# the photos together than one photo's about its own, for the photos to
# share a frame: a camera that stays put puts them on one line (0.97-1.14 on
# the bundled sample's runs, their first 8 photos; at most 1.09 on the rig
# benchmark's 48 runs of 8 of seed 23, every light, size and effect). On the
# tests' 12 mm cell (four taps, front light, 24 px per bead): photos of a
# cell shifted by 2 px after the second give 9.7-11 (their mean frame would
# put every photo ~1 px off, within the offsets they themselves set), and
# 1.02-1.05 moved back by their own frames' translations (1.0-1.1 for 5 px
# across, or 1 px across and 1 down); a camera turned by 0.1 degree after
# the second gives 2.3-2.8, and 3.6-4.6 so moved back.
CONSISTENT_SCATTER = 1.5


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
    spread_px : tuple of 6 float, [px]
        The rms over those photos of their own frames' offsets from it
        (`place`): across at each corner of a square the cell's width high
        (bottom-left, bottom-right, top-left, top-right), and that square's
        height at the left and the right wall.
    shake_px : float, [px]
        The rms distance of those photos' own frames from their mean
        translation: how far a photo of the run lies from where the frame
        puts it, unmoved.
    """

    frame: CellFrame
    cell_width_mm: float
    photos: tuple
    spread_px: tuple
    shake_px: float = 0.0

    def __post_init__(self):
        if not isinstance(self.frame, CellFrame):
            raise TypeError(f"frame must be an imaging CellFrame, got {type(self.frame).__name__}")
        if not (math.isfinite(self.cell_width_mm) and self.cell_width_mm > 0):
            raise ValueError(f"cell_width_mm must be > 0 mm, got {self.cell_width_mm!r}")
        spread = tuple(float(v) for v in self.spread_px)
        if len(spread) != 6 or not all(math.isfinite(v) and v >= 0 for v in spread):
            raise ValueError(f"spread_px must be 6 numbers >= 0 px, got {self.spread_px!r}")
        object.__setattr__(self, "spread_px", spread)
        if not (math.isfinite(self.shake_px) and self.shake_px >= 0):
            raise ValueError(f"shake_px must be >= 0 px, got {self.shake_px!r}")
        object.__setattr__(self, "photos", tuple(str(p) for p in self.photos))

    def to_dict(self):
        """JSON-ready (the camera model is the setup's, not written)."""
        f = self.frame
        return {"cell_width_mm": self.cell_width_mm, "photos": list(self.photos),
                "spread_px": list(self.spread_px), "shake_px": self.shake_px,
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
                   photos=tuple(data["photos"]), spread_px=tuple(data["spread_px"]),
                   shake_px=float(data["shake_px"]))

    def sigmas(self, apart_px):
        """A photo's own frame's offsets from this one (`place`) in their rms, the largest."""
        return float(_in_spread(apart_px, self.spread_px))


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
        The run's calibration or lens (`imaging._frame.frame_from_faces`).

    Returns
    -------
    RunFrame
        With the rms offsets of the photos' own frames from it. Where the
        photos' walls lie on no one line (`CONSISTENT_SCATTER`), each photo's
        faces are moved back by the translation its own frame shows from the
        photos' mean, and the frame's diagnostics hold the moves,
        ``photo_shifts_px``. Where they still do, or a photo's own frame
        lies further off than LEAVE_OUT_SIGMAS times the others' rms offsets,
        the photo lying furthest off is left out, one at a time, while more
        than `RUN_FRAME_MIN_PHOTOS` remain (``photos_left_out``).

    Raises
    ------
    PhotoError
        The photos' walls lie on no one line, moved or not, however many are
        left out.
    """
    faces = list(faces)
    frame, own = _pooled(faces, cell_width_mm, camera, lens)
    shifts = _shifts(own, cell_width_mm)
    kept, moved_back = list(range(len(faces))), False
    while True:
        off = _off_line(frame, own)
        apart = np.array([_moved(o.homography, frame.homography, cell_width_mm)[2]
                          for o in own])
        far = _outlying(apart)
        if off is None and (far.max() <= LEAVE_OUT_SIGMAS or len(kept) <= RUN_FRAME_MIN_PHOTOS):
            break
        if off is not None and not moved_back:
            # A cell shifted between taps (a shaker's table at rest a px from
            # where it was, a clamp that crept) or a camera slid parallel to
            # it sees the same cell through the same lens: moved back, its
            # photos' walls lie on one line again. A photo whose wall was
            # found on another edge does not, nor a turn, a tilt or a
            # refocus among them.
            moved_back = True
        elif len(kept) > RUN_FRAME_MIN_PHOTOS:
            del kept[int(np.argmax(far))]
        else:
            wall, together, alone = off
            raise PhotoError(
                f"the {len(own)} photos' {wall} walls lie on no one line: their edge points "
                f"scatter {together:.2f} px about it, one photo's {alone:.2f} about its own, "
                f"each photo moved by its own translation or not, and with "
                f"{len(faces) - len(kept)} left out; the camera or the cell turned or tilted "
                "among them")
        mean = shifts[kept].mean(axis=0) if moved_back else np.zeros(2)
        frame, own = _pooled([_shifted(faces[i], *(mean - shifts[i])) if moved_back
                              else faces[i] for i in kept], cell_width_mm, camera, lens)
    shifts = shifts[kept] - shifts[kept].mean(axis=0)
    left_out = [str(photos[i]) for i in range(len(faces)) if i not in kept]
    record = {**({"photo_shifts_px": shifts.tolist()} if moved_back else {}),
              **({"photos_left_out": left_out} if left_out else {})}
    frame = replace(frame, diagnostics={**frame.diagnostics, **record})
    return RunFrame(frame=frame, cell_width_mm=float(cell_width_mm),
                    photos=tuple(photos[i] for i in kept),
                    spread_px=tuple(np.sqrt(np.mean(np.square(apart), axis=0))),
                    shake_px=float(np.sqrt(np.mean(np.sum(np.square(shifts), axis=1)))))


def _outlying(apart):
    # Each photo's largest offset from the frame (`_moved`, one row per
    # photo) in the rms of the other photos' offsets, never less than a
    # wall's edge error; past LEAVE_OUT_SIGMAS the photo is left out. In the
    # rms of all the photos' offsets a photo whose wall was found on another
    # edge would hide itself: it pulls the frame and the spread its way
    # (with it, the bundled sample's nu50hz_g30.0 has a spread of 10 px in
    # the square's height), and no photo lies further than sqrt(n) of it.
    n = len(apart)
    if n < 2:
        return np.zeros(n)
    square = np.square(apart)
    others = (square.sum(axis=0)[None, :] - square) / (n - 1)
    return _in_spread(apart, np.sqrt(others))


def _in_spread(apart, spread):
    # Offsets (`_moved`, along the last axis) in their spread, never less
    # than a wall's edge error: the largest.
    return np.max(np.abs(apart) / np.maximum(spread, WALL_EDGE_ERR_PX), axis=-1)


def _pooled(faces, width, camera, lens):
    # The photos' faces fitted together, and each photo's alone through the
    # lens bow they fit together.
    frame = frame_from_faces(faces, width, camera=camera, lens=lens)
    k1 = None if camera is not None else frame.k1
    return frame, [frame_from_faces(f, width, k1=k1, camera=camera, lens=lens) for f in faces]


def _off_line(frame, own):
    # The first wall whose edge points scatter about the line fitted to all
    # the photos more than CONSISTENT_SCATTER times as much as one photo's
    # about its own: (wall, that scatter, one photo's median) [px]; None
    # when both lie on one line.
    for wall in ("left", "right"):
        alone = float(np.median([o.diagnostics["faces"][wall]["rms_px"] for o in own]))
        together = frame.diagnostics["faces"][wall]["rms_px"]
        if together > CONSISTENT_SCATTER * alone:
            return wall, together, alone
    return None


def _shifts(own, width):
    # Each photo's translation from the photos' mean, [px] (undistorted):
    # where its own frame puts the floor's corners (the walls place them
    # across to a few hundredths of a px, the floor's beads along to ~1 px).
    corners = np.array([np.column_stack(_apply(o.homography, np.array([0.0, width]),
                                               np.zeros(2))).mean(axis=0) for o in own])
    return corners - corners.mean(axis=0)


def _shifted(faces, du, dv):
    # A photo's faces moved by (du, dv) px: its edge points and its bed.
    points = {name: p + np.array([du, dv]) for name, p in faces.points.items()}
    bed = faces.bed._replace(x=faces.bed.x + du, y=faces.bed.y + dv)
    return faces._replace(points=points, bed=bed)


def _moved(own, run, width):
    # The run's homography `run` moved in the cell's plane to where the
    # photo's own `own` puts the bottom corners (cell mm -> undistorted
    # px, both): it, the move [mm], and its offsets from `own` [px]: across
    # (photo x) at the corners of a square `width` high (bottom-left,
    # bottom-right, top-left, top-right), and the square's height at the
    # left and the right wall (photo y). The floor's own direction is left
    # out: its line comes from the bottom row's beads, which the photo's
    # beads place again whatever frame it is measured in (a bottom row
    # lifted at one end turned one photo's floor by 0.26 degree, and put
    # its bottom corners 0.7 px up and down, with walls that agreed to 0.1).
    bottom = np.array([[0.0, 0.0], [width, 0.0]])
    ox, oy = _apply(own, bottom[:, 0], bottom[:, 1])
    bx, by = _apply(np.linalg.inv(run), ox, oy)
    shift = np.array([np.mean(bx - bottom[:, 0]), np.mean(by - bottom[:, 1])])
    moved = run @ np.array([[1.0, 0.0, shift[0]], [0.0, 1.0, shift[1]], [0.0, 0.0, 1.0]])
    square = np.array([[0.0, 0.0], [width, 0.0], [0.0, width], [width, width]])
    ux, uy = _apply(moved, square[:, 0], square[:, 1])
    vx, vy = _apply(own, square[:, 0], square[:, 1])
    dx, dy = ux - vx, uy - vy
    return moved, shift, np.r_[dx, dy[2:] - dy[:2]]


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
    mismatch : dict
        Its largest offset from ``own`` (across at the corners of a square
        the cell's width high, and that square's height at each wall),
        ``px``, and in the rms of the run's photos' offsets, ``sigmas``:
        past `RUN_FRAME_SIGMAS` the two do not agree
        (the camera or the cell moved, or the photo's own walls are off the
        faces, which then misplace the run's frame too).
    """
    moved, shift, apart = _moved(own.homography, run.frame.homography, run.cell_width_mm)
    mismatch = {"px": float(np.max(np.abs(apart))), "sigmas": run.sigmas(apart)}
    record = {"photos": len(run.photos), "mismatch_px": mismatch["px"],
              "mismatch_sigmas": mismatch["sigmas"], "shift_mm": [float(v) for v in shift]}
    diagnostics = dict(run.frame.diagnostics, run_frame=record)
    return replace(run.frame, homography=moved, blur_px=own.blur_px,
                   diagnostics=diagnostics, camera=own.camera), mismatch
