"""One photo -> bead centroids (px and mm) -> packing fraction in the window."""

import contextlib
import math
import time
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order
from scipy.spatial import cKDTree

from acquisition import frame_address

from ._beads import (BEAD_SEPARATION_D, CANDIDATE_SIGMA, CRYSTAL_SEPARATION_D, SYMMETRIC_BELOW,
                     THREEFOLD_MAX, find_candidates, pixel_noise, refine_centres, suppress_close,
                     threefold, threefold_near)
from ._cell import CellEdges, find_cell, refine_edges
from ._frame import (LINK_D, TOUCH_HI_D, TOUCH_LO_D, find_bed, find_faces, frame_from_faces,
                     lattice_aspect, pieces, rectify)
from ._lens import read_lens
from ._load import PhotoError, load_photo, to_grey
from ._run import RUN_FRAME_MIN_PHOTOS, RUN_FRAME_PHOTOS, RUN_FRAME_SIGMAS, place, pool_faces
from ._setup import PhotoSetup, frame_from_corners, prepare_photo
from ._window import SURFACE_COLUMN_D, measurement_window, packing_fraction

__all__ = ["PhotoResult", "ProcessConfig", "fit_run_frame", "process_image", "process_photo"]


@dataclass(frozen=True)
class ProcessConfig:
    """How to read photos of one cell.

    Attributes
    ----------
    cell_width_mm : float, [mm]
        Distance between the inner walls (28 mm in the lab's cell); sets the
        scale.
    bead_d_mm : float, [mm]
        Bead diameter phi is counted with (the paper's d = 1 mm).
    margin_mm : float, [mm]
        Distance of the window from the walls, the floor and the free
        surface (the paper's 4 mm).
    px_per_mm : float or None, [px/mm]
        The camera's calibrated scale, if known; the scale from the walls
        must agree with it within `scale_tolerance`.
    scale_tolerance : float
        Largest relative disagreement between the wall scale and
        `px_per_mm` (default 1%: a wall found one bead off in a 28 mm cell is
        3.6% off; a few pixels of lens distortion stay well inside 1%).
    bead_size_tolerance : float
        Largest relative disagreement between the median nearest-neighbour
        distance of the beads found and `bead_d_mm` (default 6%: in a settled
        bed most beads touch a neighbour, so the median sits within ~2% of
        d; a wrong cell width or bead size moves it by more).
    min_quality : float
        Smallest fraction of a bead's pixel variance the mean bead must
        explain for a candidate to count as a bead.
    centroid_err_d : float or None, [d]
        Centroids' rms error (over both axes) assumed in ``phi_err``; None for the
        detector's own on the path the photo takes (`SQUARE_CENTROID_ERR_D`
        for a photo cropped to a cell square to the camera,
        `RIG_CENTROID_ERR_D` for the whole rig in view).
    touch_tolerance_d : float, [d]
        The faces found must be touched by the beads: the bead nearest each
        wall and the floor must sit half a bead from it within this
        (default 0.15 d: a wall found on the wall's outer face or a frame's
        edge lies a millimetre or more away; in a settled bed beads rest on
        the floor and lean on the walls). Half of it gives a warning.
    setup : PhotoSetup or None
        The rig's camera model, region of interest and hand-given corners
        (`imaging._setup`); None: none of them.
    bead_count : int or None
        Beads in the cell (run.toml ``beads.count``), the whole bed in view.
        A photo on which another number is found is a warning, and phi_err
        counts the difference's share of the window (each bead in a 20 mm
        window of the lab's cell is ~1.6e-3 of phi). None: not checked.
    phi_err_max : float
        The largest ``phi_err`` (one sigma) of a photo marked ok; above it,
        and where an ambiguous free surface alone moves phi by more, the
        photo is a warning. Default 5e-4; the paper states its phi to
        +-0.001.
    """

    cell_width_mm: float
    bead_d_mm: float = 1.0
    margin_mm: float = 4.0
    px_per_mm: float | None = None
    scale_tolerance: float = 0.01
    bead_size_tolerance: float = 0.06
    min_quality: float = 0.5
    centroid_err_d: float | None = None
    touch_tolerance_d: float = 0.15
    setup: PhotoSetup | None = None
    bead_count: int | None = None
    phi_err_max: float = 5e-4

    def __post_init__(self):
        if self.bead_count is not None and not (isinstance(self.bead_count, int)
                                                and self.bead_count > 0):
            raise ValueError(f"bead_count must be a whole number > 0 or None, "
                             f"got {self.bead_count!r}")
        if self.setup is not None and not isinstance(self.setup, PhotoSetup):
            raise ValueError(f"setup must be a PhotoSetup or None, got {self.setup!r}")
        for name in ("cell_width_mm", "bead_d_mm"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a length > 0 mm, got {value!r}")
        if not (math.isfinite(self.margin_mm) and self.margin_mm >= 0):
            raise ValueError(f"margin_mm must be >= 0 mm, got {self.margin_mm!r}")
        if self.px_per_mm is not None and not (self.px_per_mm > 0):
            raise ValueError(f"px_per_mm must be > 0 or None, got {self.px_per_mm!r}")
        for name in ("scale_tolerance", "bead_size_tolerance"):
            if not 0 < getattr(self, name) < 1:
                raise ValueError(f"{name} must lie in (0, 1), got {getattr(self, name)!r}")
        if not 0 <= self.min_quality < 1:
            raise ValueError(f"min_quality must lie in [0, 1), got {self.min_quality!r}")
        for name in ("centroid_err_d", "touch_tolerance_d", "phi_err_max"):
            if name == "centroid_err_d" and self.centroid_err_d is None:
                continue
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class PhotoResult:
    """What one photo gave.

    Attributes
    ----------
    status : str
        ``"ok"``, ``"warning"`` (measured with low confidence, the reason in
        ``error``) or ``"error"``.
    error : str
        Why the photo failed or what makes it doubtful ("" when ok).
    x_px, y_px : (N,) float ndarray, [px]
        Bead centroids, x = column, y = row, pixel (0, 0) centred at 0.
    x_mm, y_mm : (N,) float ndarray, [mm]
        The same from the left inner wall, y up from the floor.
    quality : (N,) float ndarray
        Fraction of each bead's pixel variance the mean bead explains.
    px_per_mm : float, [px/mm]
        Scale from the walls (NaN when unknown).
    window_mm : tuple of 4 float or None, [mm]
        ``(xmin, xmax, ymin, ymax)``.
    phi : float
        Packing fraction in the window (NaN on error).
    phi_err : float
        One-sigma uncertainty of phi from the centroids' scatter, the
        scale's uncertainty and the window's placement (NaN on error).
    diagnostics : dict
        Cell edges, blur, candidates and rejections by reason, apparent bead
        size, timings; JSON-ready.
    """

    status: str
    error: str = ""
    x_px: np.ndarray = field(default_factory=lambda: np.empty(0))
    y_px: np.ndarray = field(default_factory=lambda: np.empty(0))
    x_mm: np.ndarray = field(default_factory=lambda: np.empty(0))
    y_mm: np.ndarray = field(default_factory=lambda: np.empty(0))
    quality: np.ndarray = field(default_factory=lambda: np.empty(0))
    px_per_mm: float = float("nan")
    window_mm: tuple | None = None
    phi: float = float("nan")
    phi_err: float = float("nan")
    diagnostics: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.status not in ("ok", "warning", "error"):
            raise ValueError(f"status must be 'ok', 'warning' or 'error', got {self.status!r}")
        n = len(self.x_px)
        for name in ("y_px", "x_mm", "y_mm", "quality"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{name} has {len(getattr(self, name))} entries, x_px {n}")

    @property
    def n_beads(self):
        """Number of beads found in the whole photo."""
        return len(self.x_px)


def _reject_duplicates(x, y, quality, min_dist):
    # Two candidates that converged onto one bead: keep the better match.
    keep = np.ones(x.size, dtype=bool)
    for i, j in cKDTree(np.column_stack([x, y])).query_pairs(min_dist):
        if keep[i] and keep[j]:
            keep[j if quality[i] >= quality[j] else i] = False
    return keep


# The fit runs on copies binned b x b, b the largest integer that leaves at
# least so many px per bead, less FIT_BIN_SLACK. The first two rounds only
# bring the candidates from ~0.05 d to a few thousandths of d and map the
# light, which a copy with 12 px per bead does as well at a quarter of the
# pixels of 24. The last round gives the centres: 26 px per bead at full
# resolution give them to 0.0025 d, a binned copy with at least 24 resolves
# the edge as well and averages the noise of the b^2 pixels it merges (at
# 48 px per bead 2x2 binning costs 0.0005 d of rms and halves the time per
# photo).
COARSE_FIT_PX = 12.0
MIN_FIT_PX = 24.0
# A rig's keystone and lens take a few tenths of a percent off the scale in
# the photo's middle (47.9 px per bead on a 48 px rig): with no slack such a
# photo was fitted on 4x the pixels of one at 48.0 (2x its time), for
# 0.0001-0.0003 d less rms (benchmark photos at 46.8 and 47.6 px per bead,
# the last round binned 2x2 or not).
FIT_BIN_SLACK = 0.02


def _refine(grey, x0, y0, strength, d_px, bounds, min_quality, min_px, **kw):
    b = max(1, int(d_px / ((1.0 - FIT_BIN_SLACK) * min_px)))
    if b == 1:
        x, y, quality, anchor = refine_centres(grey, x0, y0, d_px, bounds, strength,
                                               min_quality, **kw)
        return x, y, quality, dict(anchor, binned=1)
    h, w = grey.shape[0] // b, grey.shape[1] // b
    binned = cv2.resize(grey[:h * b, :w * b], (w, h), interpolation=cv2.INTER_AREA)

    # Binned pixel k covers original pixels k b .. k b + b - 1: its centre is
    # at (k + 0.5) b - 0.5.
    def down(v):
        return (np.asarray(v) + 0.5) / b - 0.5

    x, y, quality, anchor = refine_centres(binned, down(x0), down(y0), d_px / b,
                                           tuple(down(v) for v in bounds), strength,
                                           min_quality, **kw)
    anchor = dict(anchor, d_silhouette_px=anchor["d_silhouette_px"] * b, binned=b)
    return (x + 0.5) * b - 0.5, (y + 0.5) * b - 0.5, quality, anchor


def _holes(x, y, d_px, centre_bounds):
    """The bed's bead-sized holes: where they are and their depth, and what finds them.

    The deepest points of the distance to the beads found (its local maxima
    within 0.6 d, on a 0.1 d grid) more than 0.9 d from every bead, below
    the bed's top (the least y: y runs down, as in a photo). Returns
    ``(pit_x, pit_y, pit_depth)`` in the units of x and y, and ``(depth,
    rows, cols, nearest)``: the distance map, its grid and the grid index
    of a coordinate.
    """
    step = 0.1 * d_px
    cols = np.arange(centre_bounds[0], centre_bounds[1], step)
    rows = np.arange(y.min(), centre_bounds[3], step)
    # The distance to the beads by an exact Euclidean distance transform from
    # the grid points nearest the centres: <= 0.07 d off, far inside the
    # 0.3 d a hole candidate may move when fitted, in ~0.01 s where a k-d
    # tree query per grid point took ~0.1 s per photo at 26 px per bead.
    def nearest(v, axis):
        # Index of the grid point nearest each coordinate, clipped to the grid.
        return np.clip(np.rint((v - axis[0]) / step).astype(int), 0, axis.size - 1)

    seeds = np.ones((rows.size, cols.size), dtype=np.uint8)
    seeds[nearest(y, rows), nearest(x, cols)] = 0
    depth = cv2.distanceTransform(seeds, cv2.DIST_L2, cv2.DIST_MASK_PRECISE) * np.float32(step)
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (13, 13))
    pit_row, pit_col = np.nonzero((depth > 0.9 * d_px) & (depth == cv2.dilate(depth, disc)))
    return ((cols[pit_col], rows[pit_row], depth[pit_row, pit_col].astype(float)),
            (depth, rows, cols, nearest))


def _hole_candidates(x, y, hx, hy, d_px, centre_bounds, peaks_near=None):
    # Beads the first rounds missed (dim ones under low-contrast light) leave
    # a bead-sized hole in the bed. Candidates for them: any ring response
    # (hx, hy: every peak, however faint) that falls in such a hole below
    # the top of the bed, and where the ring finds no peak at all, the
    # deepest points of the hole itself. `peaks_near(x, y)` gives the ring's
    # peaks around the holes' deepest points that a stronger peak within
    # 0.6 d hid (hx, hy keep one per 0.6 d): a crystal's interstice, 0.58 d
    # from three beads, may ring as they do and hide all three.
    if x.size < 10:
        return np.empty(0), np.empty(0), 0.0
    tree = cKDTree(np.column_stack([x, y]))
    (pit_x, pit_y, pit_depth), (depth, rows, cols, nearest) = _holes(x, y, d_px, centre_bounds)
    # The deepest hole a bead or more under the bed's top, [px]: beads found
    # only make it shallower.
    under = _under_top(pit_y, y, d_px)
    deepest = float(pit_depth[under].max()) if under.any() else 0.0
    # The candidates and the distance within which a bead found must touch
    # two of them, [d]: a hole in the bed has beads around it (a settled bead
    # rests on at least two and touches more), an empty stretch of cell does
    # not. The peaks a stronger one hid must touch two found beads (<= 1.1
    # d; touching beads are 0.99-1.01 d apart in projection): a crystal's
    # interstice whose three beads are all missed has none nearer than 1.15
    # d and was taken for a bead (a back-lit 12 mm crystal: 2 false beads
    # at 0.55 d from true ones, phi 0.037 low with a phi_err of 0.002).
    sources = [(hx, hy, 1.3), (pit_x, pit_y, 1.3)]
    if peaks_near is not None and pit_x.size:
        sources[1:1] = [(*peaks_near(pit_x, pit_y), 1.1), (*_cradles(x, y, d_px), 1.1)]
    kept_x, kept_y = [], []
    for cx, cy, touch_d in sources:
        # Most ring peaks sit on beads found: the depth at a peak's grid
        # point (within 0.14 d of its distance to the beads: both ends
        # snapped to the grid) sets those aside before the exact distance
        # is asked.
        maybe = depth[nearest(cy, rows), nearest(cx, cols)] > 0.6 * d_px
        cx, cy = cx[maybe], cy[maybe]
        if cx.size == 0:
            continue
        dist, _ = tree.query(np.column_stack([cx, cy]))
        far = (dist > 0.8 * d_px) & (cy > y.min())
        cx, cy = cx[far], cy[far]
        around = tree.query_ball_point(np.column_stack([cx, cy]), touch_d * d_px,
                                       return_length=True)
        kept_x.append(cx[around >= 2])
        kept_y.append(cy[around >= 2])
    if not kept_x:
        return np.empty(0), np.empty(0), deepest
    hx, hy = np.concatenate(kept_x), np.concatenate(kept_y)
    # A ring peak and a pit in one hole are one candidate, the peak first.
    keep = suppress_close(hx, hy, 0.3 * d_px)
    return hx[keep], hy[keep], deepest


def _cradles(x, y, d_px):
    # Where a bead touching two touching beads (x, y) [px] would sit, on
    # either side of them: the third corner of the equilateral triangle on
    # their bond. Every bead a crystal's patch lost at its edge sits in such
    # a cradle, where no ring peak need be.
    pairs = cKDTree(np.column_stack([x, y])).query_pairs(1.1 * d_px, output_type="ndarray")
    x0, y0 = x[pairs[:, 0]], y[pairs[:, 0]]
    bx, by = x[pairs[:, 1]] - x0, y[pairs[:, 1]] - y0
    touching = np.hypot(bx, by) >= 0.9 * d_px
    x0, y0, bx, by = x0[touching], y0[touching], bx[touching], by[touching]
    tall = 0.5 * math.sqrt(3.0)
    return (np.r_[x0 + 0.5 * bx - tall * by, x0 + 0.5 * bx + tall * by],
            np.r_[y0 + tall * bx + 0.5 * by, y0 - tall * bx + 0.5 * by])


def _missed_in_holes(x_mm, y_mm, config):
    # The holes the beads found leave in the bed that are deeper than one
    # bead, with beads around them (as the hole search's candidates must
    # have), and the beads each may hold. A hole whose deepest point lies
    # ~d from the beads around holds one bead, or none: a crystal's vacancy
    # (the benchmark's packings have 2%) looks the same, and is not counted.
    # A deeper one is a cluster of beads missed, about 2.3 (depth / d)^2 of
    # them on a triangular lattice (3 around an interstice 1.15 d deep, 7
    # around a bead 1.73 d deep), which no settled bed leaves empty.
    # Returns [[x, y, beads], ...] [mm].
    d = config.bead_d_mm
    # Where a bead's centre may lie, in the frame `_holes` takes (y down
    # from the bed's top: y = -y_mm).
    bounds = (0.5 * d, config.cell_width_mm - 0.5 * d, -np.inf, -0.5 * d)
    px, py, depth_d = _deep_holes(x_mm, -y_mm, d, bounds)
    return [[float(a), float(-b), int(np.rint(2.3 * k ** 2))]
            for a, b, k in zip(px, py, depth_d)]


# A hole whose deepest point lies this far from the beads round it, [d], has
# room for a bead (`_missed_in_holes`).
DEEP_HOLE_D = 1.1


def _deep_holes(x, y, d, centre_bounds):
    # The holes of `_holes` deeper than DEEP_HOLE_D with two beads or more within
    # 1.3 d of their deepest point, one point per hole: (x, y, depth [d]).
    none = np.empty(0), np.empty(0), np.empty(0)
    if x.size < 10:
        return none
    (px, py, depth), _ = _holes(x, y, d, centre_bounds)
    if px.size == 0:
        return none
    # One per hole: a flat-bottomed hole has several deepest points.
    order = np.argsort(-depth, kind="stable")
    one = order[suppress_close(px[order], py[order], 0.6 * d)]
    px, py, depth = px[one], py[one], depth[one] / d
    around = cKDTree(np.column_stack([x, y])).query_ball_point(
        np.column_stack([px, py]), 1.3 * d, return_length=True)
    deep = (depth >= DEEP_HOLE_D) & (around >= 2)
    return px[deep], py[deep], depth[deep]


def _under_top(pit_y, y, d):
    # Holes whose deepest point lies a bead or more under the bed's top: a
    # dip of the free surface is as deep as a hole. [y down]
    return pit_y > y.min() + d


def _rung_hole(x, y, peak_x, peak_y, d_px, centre_bounds):
    # Whether a hole deeper than a bead lies under the bed's top
    # (`_under_top`) with a clear ring peak (peak_x, peak_y) within 0.65 d
    # of its deepest point: a crystal's three beads round an interstice that
    # rang for them (its peak 0.58 d from each hid theirs), or seven round
    # the middle one's interstices (0.58 d from its centre; no bead found
    # within 1.3 d of it, as `_deep_holes` asks), not an arch's empty void
    # against a wall, whose deepest point lies 1.1 d or more from every bead
    # and interstice. [px, y down]
    (pit_x, pit_y, depth), _ = _holes(x, y, d_px, centre_bounds)
    deep = (depth >= DEEP_HOLE_D * d_px) & _under_top(pit_y, y, d_px)
    if not deep.any() or peak_x.size == 0:
        return False
    dist, _ = cKDTree(np.column_stack([peak_x, peak_y])).query(
        np.column_stack([pit_x[deep], pit_y[deep]]))
    return bool((dist < 0.65 * d_px).any())


def _inside(holes_mm, window):
    # The holes ([x, y, beads], [mm]) whose deepest point lies in the window.
    xmin, xmax, ymin, ymax = window
    return [h for h in holes_mm if xmin < h[0] < xmax and ymin < h[1] < ymax]


# Rounds of the hole search: each recovers the beads at the edges of a patch
# the first match turned down (a back-lit 12 mm crystal: 35, 17, 13, 11, 7
# and 5 beads in turn), until one recovers none. They follow a first round
# that recovered HOLE_PATCH beads or more: on the rig benchmark's seed-11
# photos at 48 px per bead it recovers 0-6 (dim beads here and there), on
# the back-lit crystals 35-240, and each further round costs a refit of
# every bead (+10-15% of a back-lit photo's time when it finds nothing).
HOLE_ROUNDS = 12
HOLE_PATCH = 10
# Smallest contrast, relative to the typical bead's, of a match. On the
# benchmark's photos (5 seeds, every style, 26 and 48 px per bead: 433 hole
# candidates) an empty hole fits a gain within 0.06 of zero (the background's
# own structure) and the dimmest bead 0.41 (a ring-lit bead deep in the gap):
# 0.2 is 3x clear of the one and 2x of the other. A glare line's spots above
# the bed of a front-lit rig photo, matched well enough (quality 0.55-0.69)
# in a chain of three 0.95 d apart that held each other up, have 0.06.
MIN_GAIN = 0.2
# Closest two beads may sit in projection, [d]. Two touching in a gap of
# 1.15 d are 0.99 d apart, and 0.85 d allows a gap of 1.5 d: of two matches
# nearer, one is the background between beads (0.6 d from three beads, on a
# back-lit rig photo, phi 1.7e-3 high).
MIN_SPACING_D = 0.85


def _last_round(grey, x, y, hx, hy, d_px, bounds, min_quality, light, interior_r=None):
    # The last round refines the beads found, with a mean bead stacked from
    # them alone and the light the first rounds mapped divided out, and
    # tries the hole candidates (hx, hy) beside them.
    n = x.size
    strength = np.r_[np.ones(n), np.zeros(hx.size)]
    ax, ay, aq, info = _refine(grey, np.r_[x, hx], np.r_[y, hy], strength, d_px, bounds,
                               min_quality, MIN_FIT_PX, rounds=1, iters=(2,), light=light,
                               interior_r=interior_r)
    # A bead in a hole may be dim (lit from its depth in the gap, its own
    # albedo): it needs the sign of a bead and a contrast g of at least
    # MIN_GAIN of the typical one, and to match half as well as a bead
    # must once its lower contrast is allowed for. The quality is the share
    # of the pixels' variance the match explains, S / (S + N); a bead of
    # contrast g has g^2 the signal S of a typical one over the same noise N.
    g = info["gain"][n:] / np.median(info["gain"][:n])
    q_min = 0.5 * min_quality
    signal_to_noise = g ** 2 * q_min / (1.0 - q_min)
    good = ((g >= MIN_GAIN) & (aq[n:] >= signal_to_noise / (1.0 + signal_to_noise))
            & (np.hypot(ax[n:] - hx, ay[n:] - hy) <= 0.3 * d_px))
    # Best matches first; one that converged onto a bead already kept, or
    # that would overlap one, is none.
    kept = list(range(n))
    for k in sorted(np.nonzero(good)[0] + n, key=lambda i: -aq[i]):
        if np.hypot(ax[kept] - ax[k], ay[kept] - ay[k]).min() > MIN_SPACING_D * d_px:
            kept.append(k)
    kept = np.asarray(kept)
    return ax[kept], ay[kept], aq[kept], info, kept.size - n


def _touch_check(x_mm, y_mm, config, diagnostics):
    # The faces found are the inner faces only if the beads touch them: the
    # bead nearest each wall and the floor sits half a bead from it. A face
    # found too far out (an outer face, the frame) leaves a gap; one found
    # inside the bed leaves beads beyond it. Raises PhotoError past the
    # tolerance; returns warnings past half of it.
    d = config.bead_d_mm
    r = 0.5 * d
    gaps = {"left wall": float(x_mm.min()) - r,
            "right wall": config.cell_width_mm - float(x_mm.max()) - r,
            "floor": float(y_mm.min()) - r}
    diagnostics["face_gaps_d"] = {k: v / d for k, v in gaps.items()}
    warnings = []
    for name, gap in gaps.items():
        if abs(gap) > config.touch_tolerance_d * d:
            raise PhotoError(
                f"the {name} found is not the face the beads touch: the nearest bead's edge "
                f"is {gap / d:+.2f} d from it (tolerance {config.touch_tolerance_d:g} d); "
                "the cell's inner faces were not established")
        if abs(gap) > 0.5 * config.touch_tolerance_d * d:
            warnings.append(f"the nearest bead's edge is {gap / d:+.2f} d from the {name}")
    return warnings


# The centroids' rms error (both axes, the benchmarks' figure) phi_err
# assumes when the configuration gives none, [d]. Photos cropped to a square
# cell: 0.0005-0.0026 d rms on the plain benchmark (every style and size),
# 0.0015-0.0027 d on the bundled sample experiment. The whole rig in view:
# 0.001-0.005 d on the photos the rig benchmark marks ok.
SQUARE_CENTROID_ERR_D = 0.0025
RIG_CENTROID_ERR_D = 0.004


# The loosest phi a settled bed of beads shows: frictional disks jam no
# looser than random loose packing, ~0.77 in 2D; the bundled DEM runs and
# the sample experiment settle at 0.80-0.91. A window this loose has beads
# missed (a back-lit crystal whose silhouettes hide each other: a quarter of
# its beads turned down, phi 0.56 against 0.89).
PHI_LOOSEST = 0.75


def phi_uncertainty(x_mm, y_mm, config, window, phi, scale_rel_err, face_err_mm,
                    look_rel_err=0.0, centroid_err_d=None, stretch_rel_err=0.0, holes_mm=()):
    """One-sigma uncertainty of phi and its parts.

    Parameters
    ----------
    x_mm, y_mm : (N,) ndarray, [mm]
        Bead centres in the cell's frame.
    config : ProcessConfig
    window : tuple of 4 float, [mm]
        The window phi was measured in.
    phi : float
    scale_rel_err : float
        Relative one-sigma uncertainty of the scale.
    face_err_mm : float, [mm]
        One-sigma uncertainty of each face's position (it places the
        window).
    look_rel_err : float
        Relative change of lengths a centring bias of the bead look may
        bring where it varies across the bed, beyond ``scale_rel_err``: what
        the beads beside the walls, disagreeing with the edges on the
        scale, add to it in quadrature (0 when not measured).
    centroid_err_d : float or None, [d]
        The centroids' rms error (over both axes, as the benchmarks give
        it); ``config.centroid_err_d`` when None (and `RIG_CENTROID_ERR_D`
        when that is None too).
    stretch_rel_err : float
        Relative one-sigma uncertainty of a stretch along y applied to the
        heights (a keystone's foreshortening from the contacts; 0 for none).
    holes_mm : sequence of (x, y, beads), [mm]
        Holes in the bed deeper than a bead where no bead matched, and the
        beads each may hold (`_missed_in_holes`).

    Returns
    -------
    phi_err : float
    parts : dict
        ``centroids``, ``scale``, ``window``, ``look``, ``surface`` (an
        ambiguous free surface's change of the window's top), and where they
        apply ``stretch``, ``loose`` (phi short of `PHI_LOOSEST`),
        ``count`` (beads found other than ``config.bead_count``, their share
        of the window as the beads found have it) and ``holes`` (the beads
        the holes in the window may hold): the terms added in quadrature.
    """
    d = config.bead_d_mm
    xmin, xmax, ymin, ymax = window
    # Centroids: a bead's area inside the window changes by its chord on
    # the window's edge per unit of displacement across it.
    chord = np.zeros(x_mm.size)
    for edge, coord, lo, hi, other in ((xmin, x_mm, ymin, ymax, y_mm),
                                       (xmax, x_mm, ymin, ymax, y_mm),
                                       (ymin, y_mm, xmin, xmax, x_mm),
                                       (ymax, y_mm, xmin, xmax, x_mm)):
        off = np.abs(coord - edge)
        cut = (off < 0.5 * d) & (other > lo) & (other < hi)
        chord[cut] += 2.0 * np.sqrt(0.25 * d * d - off[cut] ** 2)
    area = (xmax - xmin) * (ymax - ymin)
    if centroid_err_d is None:
        centroid_err_d = (RIG_CENTROID_ERR_D if config.centroid_err_d is None
                          else config.centroid_err_d)
    # The rms error is over both axes; an edge of the window sees the part
    # along its normal, one axis's.
    across_mm = centroid_err_d * d / math.sqrt(2.0)
    centroids = float(np.sqrt(np.sum(chord ** 2)) * across_mm / area)
    # Scale: every length in mm scales, the beads' d = 1 mm does not.
    scale = 2.0 * phi * scale_rel_err
    # Window: shifted with its faces, over beads that stay.
    shifted = []
    for dx, dy in ((face_err_mm, 0.0), (0.0, face_err_mm)):
        moved = (xmin + dx, xmax + dx, ymin + dy, ymax + dy)
        shifted.append(packing_fraction(x_mm, y_mm, d, moved) - phi)
    place = float(np.hypot(*shifted))
    look = 2.0 * phi * look_rel_err
    surface = _surface_ambiguity(x_mm, y_mm, config, window, phi, across_mm)
    parts = {"centroids": centroids, "scale": scale, "window": place, "look": look,
             "surface": surface}
    if stretch_rel_err > 0:
        # Heights alone: phi x stretch, half what the scale both ways gives.
        parts["stretch"] = phi * stretch_rel_err
    if phi < PHI_LOOSEST:
        # At least that much of the bed was not found.
        parts["loose"] = PHI_LOOSEST - phi
    missed = sum(n for _, _, n in _inside(holes_mm, window))
    if missed:
        parts["holes"] = missed * math.pi / 4 * d * d / area
    if config.bead_count is not None and x_mm.size != config.bead_count:
        inside = np.mean((x_mm > xmin) & (x_mm < xmax) & (y_mm > ymin) & (y_mm < ymax))
        parts["count"] = float(abs(x_mm.size - config.bead_count) * inside * math.pi / 4
                               * d * d / area)
    return float(np.sqrt(sum(v * v for v in parts.values()))), parts


# Centroid sigmas a bead may be off across a free-surface column's edge and
# still be taken as lying on either side of it.
SURFACE_SHIFT_SIGMA = 3.0


def _surface_ambiguity(x_mm, y_mm, config, window, phi, sigma_mm):
    # The window's top is the lowest of the columns' highest beads: a bead
    # within a few centroid errors of a column's edge may belong to either
    # column, and the top may jump by a bead's height with it (0.3 mm,
    # phi by 2.7e-3, on one photo of the sample experiment). The largest
    # change of phi in the window the centroids give moved by
    # +-SURFACE_SHIFT_SIGMA sigma across; 0 when the surface is clear.
    change = 0.0
    for dx in (-SURFACE_SHIFT_SIGMA * sigma_mm, SURFACE_SHIFT_SIGMA * sigma_mm):
        try:
            other = measurement_window(x_mm + dx, y_mm, config.bead_d_mm, config.cell_width_mm,
                                       config.margin_mm)
        except ValueError:
            continue
        if other[3] != window[3]:
            moved = (window[0], window[1], window[2], other[3])
            change = max(change, abs(packing_fraction(x_mm, y_mm, config.bead_d_mm, moved)
                                     - phi))
    return change


def process_image(image, config):
    """Find the beads in one photo and measure phi in the window.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) ndarray
        The photo: uint8/uint16 (any channels) or grey float in [0, 1].
    config : ProcessConfig
        The cell and the tolerances.

    Returns
    -------
    PhotoResult
        With ``status == "ok"``, or ``"warning"`` and why.

    Raises
    ------
    PhotoError
        When the photo cannot give phi: no cell, no beads, a scale or bead
        size that disagrees with the configuration, no room for the window.
    """
    clock = {"start": time.perf_counter()}
    grey, crop = prepare_photo(to_grey(image), config.setup)
    if crop is not None:
        # Cut to the region of interest (`imaging._setup`): measured there, in the photo's px.
        return crop.uncrop(process_image(grey, replace(config, setup=crop.setup)))
    # The photo's outermost straight edges: the walls and the floor of a photo
    # cropped to a cell square to the camera, else first guesses at the bead
    # size. A camera model and hand-given corners are for the cell's frame
    # (the rig path) only.
    setup = config.setup or PhotoSetup()
    found, square_err, guesses = None, None, []
    if setup.corners_px is None:
        try:
            edges = find_cell(grey)
            guesses.append(_edges_guess(edges, config))
            if setup.camera is None:
                found = _square_cell(grey, edges, config, clock)
            else:
                # A lens rules the square path out; the spots' spacing at the
                # edges' scale still gives the rig path its first bead size.
                _check_edges_scale(grey, edges, config)
        except _OffScale as err:
            # The spots' spacing at the edges' scale is the bed's own bead size
            # to the candidates' ~5%: tried first, it spares the rig path a
            # search of the whole photo at the edges' wrong size.
            guesses.insert(0, ("the bead-like spots' spacing within the outermost edges",
                               err.spacing_px))
            square_err = err if setup.camera is None else None
        except PhotoError as err:
            square_err = err
    path = "square"
    if found is None:
        # Anything else: the cell found from its beads, in any direction,
        # through the lens (`_frame`).
        clock = {"start": clock["start"]}
        try:
            found = _rig_cell(grey, guesses, config, clock)
        except PhotoError as rig_err:
            found = _rig_cell_unguessed(grey, guesses, config, clock)
            if found is None:
                found = _rig_cell_unmoved(grey, config, clock, rig_err)
            if found is None:
                if square_err is None:
                    raise
                raise PhotoError(f"{rig_err} (as a photo cropped to the cell: {square_err})") from None
        path = "rig"
    (x, y, x_mm, y_mm, quality, scale, diagnostics, scale_rel_err, face_err_mm,
     to_photo) = found
    alone = _touching_none(x_mm, y_mm, config.bead_d_mm)
    diagnostics["rejected"]["touching_none"] = int(alone.sum())
    x, y, x_mm, y_mm, quality = (v[~alone] for v in (x, y, x_mm, y_mm, quality))
    look_rel_err = diagnostics.pop("look_rel_err", 0.0)
    stretch_rel_err = diagnostics.pop("stretch_rel_err", 0.0)
    diagnostics["geometry"] = path
    if config.px_per_mm is not None:
        mismatch = scale / config.px_per_mm - 1.0
        diagnostics["camera_px_per_mm"] = config.px_per_mm
        if abs(mismatch) > config.scale_tolerance:
            raise PhotoError(
                f"scale from the walls, {scale:.3f} px/mm for a {config.cell_width_mm} mm cell, "
                f"disagrees with camera.px_per_mm = {config.px_per_mm} by {100 * mismatch:+.2f}% "
                f"(tolerance {100 * config.scale_tolerance:g}%)")
    warnings = list(diagnostics.pop("warnings", []))
    try:
        window = measurement_window(x_mm, y_mm, config.bead_d_mm, config.cell_width_mm,
                                    config.margin_mm)
    except ValueError as err:
        raise PhotoError(str(err)) from None
    phi = packing_fraction(x_mm, y_mm, config.bead_d_mm, window)
    centroid_err_d = config.centroid_err_d
    if centroid_err_d is None:
        centroid_err_d = SQUARE_CENTROID_ERR_D if path == "square" else RIG_CENTROID_ERR_D
    holes = _missed_in_holes(x_mm, y_mm, config)
    diagnostics["holes_mm"] = holes
    phi_err, parts = phi_uncertainty(x_mm, y_mm, config, window, phi, scale_rel_err,
                                     face_err_mm, look_rel_err, centroid_err_d,
                                     stretch_rel_err, holes)
    if "loose" in parts:
        warnings.append(f"phi {phi:.3f} is looser than a settled bed ({PHI_LOOSEST:g}): beads "
                        f"were missed ({x_mm.size} found)")
    if "holes" in parts:
        warnings.append(f"{len(_inside(holes, window))} hole(s) in the window deeper than a "
                        f"bead, where no bead matched: phi uncertain by {parts['holes']:.1e}")
    if "count" in parts:
        warnings.append(f"{x_mm.size} beads found of the {config.bead_count} in the cell "
                        f"(beads.count): phi uncertain by {parts['count']:.1e}")
    diagnostics["phi_err_parts"] = parts
    # A phi_err past the run's phi_err_max is a warning whatever its part:
    # a 10 mm cell's rig photo was once marked ok with phi 2.5e-3 off and a
    # phi_err of 2.5e-3, mostly the look's contraction between the walls,
    # which had no warning of its own.
    if parts["surface"] > config.phi_err_max:
        warnings.append(f"the bed's free surface is ambiguous: a bead at the edge of a "
                        f"{SURFACE_COLUMN_D:g} d column moves the window's top and phi by "
                        f"{parts['surface']:.1e}")
    if phi_err > config.phi_err_max and not warnings:
        main = max(parts, key=parts.get)
        warnings.append(f"phi uncertain by {phi_err:.1e} (its {main} part {parts[main]:.1e}), "
                        f"more than {config.phi_err_max:g} (window.phi_err_max)")
    diagnostics["outline_px"] = _outlines(to_photo, window, config.cell_width_mm,
                                          float(y_mm.max()) + config.bead_d_mm)
    clock["end"] = time.perf_counter()
    diagnostics["seconds"] = {
        "cell": clock["cell"] - clock["start"],
        "candidates": clock["candidates"] - clock["cell"],
        "refine": clock["refine"] - clock["candidates"],
        "total": clock["end"] - clock["start"],
    }
    return PhotoResult(status="warning" if warnings else "ok", error="; ".join(warnings),
                       x_px=x, y_px=y, x_mm=x_mm, y_mm=y_mm, quality=quality,
                       px_per_mm=scale, window_mm=window, phi=phi, phi_err=phi_err,
                       diagnostics=diagnostics)


def _camera_guess(config):
    # The bead size run.toml's camera.px_per_mm gives, [px], and its source.
    return ("the camera's scale", config.px_per_mm * config.bead_d_mm)


def _edges_guess(edges, config):
    # The bead size the photo's outermost straight edges give, [px], and
    # where it came from: the walls and floor of a photo cropped to a cell.
    return ("the photo's outermost straight edges",
            edges.px_per_mm(config.cell_width_mm) * config.bead_d_mm)


def _outlines(to_photo, window, width_mm, top_mm, n=24):
    # The window and the cell's faces as polylines in the photo, px (curved
    # where the lens bends them): {"window": [[x, y], ...], "faces": ...}.
    xmin, xmax, ymin, ymax = window
    t = np.linspace(0.0, 1.0, n)
    box = (np.r_[xmin + (xmax - xmin) * t, np.full(n, xmax), xmax - (xmax - xmin) * t,
                 np.full(n, xmin)],
           np.r_[np.full(n, ymin), ymin + (ymax - ymin) * t, np.full(n, ymax),
                 ymax - (ymax - ymin) * t])
    faces = (np.r_[np.zeros(n), width_mm * t, np.full(n, width_mm)],
             np.r_[top_mm * (1 - t), np.zeros(n), top_mm * t])
    return {name: np.column_stack(to_photo(*pts)).tolist()
            for name, pts in (("window", box), ("faces", faces))}


class _OffScale(PhotoError):
    """Candidates spaced unlike beads at the scale of the edges found.

    ``spacing_px`` is their median spacing [px]: the beads' own size, seen
    through a ring filter of the wrong size.
    """

    def __init__(self, spacing_px, message):
        super().__init__(message)
        self.spacing_px = spacing_px


def _centre_bounds(cell, d_px):
    # Where a bead's centre may lie in `cell`, [px]: 0.3 d inside its faces.
    return (cell.left_px + 0.3 * d_px, cell.right_px - 0.3 * d_px, 0.0,
            cell.floor_px - 0.3 * d_px)


def _check_spacing(x, y, d_px, config):
    # Raises _OffScale when the candidates (x, y) [px] are spaced unlike
    # beads of d_px (a scale from edges that are not the inner faces).
    if x.size < 10:
        return
    nn, _ = cKDTree(np.column_stack([x, y])).query(np.column_stack([x, y]), 2)
    spacing = float(np.median(nn[:, 1])) / d_px
    # Touching beads sit 0.99-1.01 d apart; candidates are good to 0.05 d.
    if abs(spacing - 1.0) > 0.15:
        raise _OffScale(
            spacing * d_px,
            f"no beads found at the edges' scale: beads look "
            f"{spacing * config.bead_d_mm:.3f} mm across (median spacing of "
            f"the bead-like spots) at the scale of a {config.cell_width_mm} mm cell, "
            f"expected {config.bead_d_mm} mm: check cell.width_mm and beads.diameter_mm")


def _check_edges_scale(grey, cell, config):
    # The candidates' spacing at the scale of the edges `cell`, checked
    # (`_check_spacing`) without the fit that follows on the square path.
    d_px = cell.px_per_mm(config.cell_width_mm) * config.bead_d_mm
    if d_px >= 8:
        x, y, _, significance, _ = find_candidates(grey, d_px, _centre_bounds(cell, d_px))
        clear = significance > CANDIDATE_SIGMA
        _check_spacing(x[clear], y[clear], d_px, config)


def _detect(grey, cell, d_px, config, clock, spacing_check=False, interior_r=None,
            polarity=None, seeds=None):
    # The beads inside `cell` (axis-aligned inner faces in this image):
    # candidates, the coarse rounds, the hole search, the last round.
    # Returns x, y, quality (px of `grey`) and diagnostics. With
    # `spacing_check`, candidates spaced unlike beads of d_px (a scale from
    # edges that are not the inner faces) end it before the fit; with
    # `polarity` (+1 dark beads, -1 bright) the candidates have that sign;
    # `seeds` (x, y) [px] are candidates found before (the beads of a
    # back-lit crystal, `_frame._grown_down`), taken before the ring peaks
    # within one bead's separation of them (their interstices).
    # Pixels a blurred wall edge reaches belong to no bead.
    guard = 1.0 + 2.5 * cell.blur_px
    bounds = (cell.left_px + guard, cell.right_px - guard, 0.0, cell.floor_px - guard)
    centre_bounds = _centre_bounds(cell, d_px)
    x_ring, y_ring, strength, significance, polarity = find_candidates(grey, d_px, centre_bounds,
                                                                       polarity=polarity)
    # The clear peaks, interstices and all: those that rang for a crystal's
    # beads say where a closer look may find them (`_rung_hole`).
    rung = x_ring[significance > CANDIDATE_SIGMA], y_ring[significance > CANDIDATE_SIGMA]
    noise = pixel_noise(grey) if polarity > 0 else 0.0
    x_ring, y_ring, strength, significance = _bead_like(grey, d_px, polarity, noise, x_ring,
                                                        y_ring, strength, significance)
    clear = significance > CANDIDATE_SIGMA
    x0, y0, strength = x_ring[clear], y_ring[clear], strength[clear]
    if seeds is not None and seeds[0].size and x0.size:
        sx, sy = seeds
        near, _ = cKDTree(np.column_stack(seeds)).query(np.column_stack([x0, y0]))
        apart = near > BEAD_SEPARATION_D * d_px
        # Faint: none shapes the first mean bead (`refine_centres`).
        x0, y0 = np.r_[sx, x0[apart]], np.r_[sy, y0[apart]]
        strength = np.r_[np.zeros(sx.size), strength[apart]]
    clock["candidates"] = time.perf_counter()
    if x0.size == 0:
        raise PhotoError("no beads found in the cell")
    if spacing_check:
        _check_spacing(x0, y0, d_px, config)
    x, y, quality, coarse = _refine(grey, x0, y0, strength, d_px, bounds, config.min_quality,
                                    COARSE_FIT_PX, symmetric_below=4 * SYMMETRIC_BELOW,
                                    interior_r=interior_r)

    rejected = {}
    weak = quality < config.min_quality
    gain = coarse["gain"]
    faint = ~weak & (gain < MIN_GAIN * (np.median(gain[~weak]) if (~weak).any() else 1.0))
    drifted = np.hypot(x - x0, y - y0) > 0.3 * d_px
    outside = ((x < centre_bounds[0]) | (x > centre_bounds[1]) | (y > centre_bounds[3])
               | (y < -0.5 * d_px))
    rejected["weak_match"] = int(weak.sum())
    rejected["faint"] = int(faint.sum())
    weak |= faint
    rejected["drifted"] = int((drifted & ~weak).sum())
    rejected["outside_cell"] = int((outside & ~weak & ~drifted).sum())
    keep = ~(weak | drifted | outside)
    x, y, quality = x[keep], y[keep], quality[keep]
    unique = _reject_duplicates(x, y, quality, 0.5 * d_px)
    rejected["duplicate"] = int((~unique).sum())
    x, y, quality = x[unique], y[unique], quality[unique]
    if x.size < 3:
        raise PhotoError(f"no beads found in the cell ({x0.size} candidates, none matched "
                         "the mean bead)")

    def peaks_near(px, py):
        # Every peak within a bead and a half of each point, kept down to
        # CRYSTAL_SEPARATION_D apart.
        xs, ys = [np.empty(0)], [np.empty(0)]
        reach = 1.5 * d_px
        for cx, cy in zip(px, py):
            box = (max(centre_bounds[0], cx - reach), min(centre_bounds[1], cx + reach),
                   max(centre_bounds[2], cy - reach), min(centre_bounds[3], cy + reach))
            near = _bead_like(grey, d_px, polarity, noise, *find_candidates(
                grey, d_px, box, polarity=polarity, separation_d=CRYSTAL_SEPARATION_D)[:2])
            xs.append(near[0])
            ys.append(near[1])
        return np.concatenate(xs), np.concatenate(ys)

    # The first round tries the ring's peaks and the holes' deepest points;
    # only where it finds a patch of beads the first match turned down do
    # the next ones look closer, until one finds none (whose refit is not
    # kept). A few dim beads here and there, as most photos have, start none.
    recovered = 0
    refused = np.empty((0, 2))
    rejected["interstice"] = 0
    for round_ in range(HOLE_ROUNDS):
        hx, hy, deepest = _hole_candidates(x, y, x_ring, y_ring, d_px, centre_bounds,
                                           peaks_near if round_ else None)
        if len(refused) and hx.size:
            # Not tried again where a match was an interstice.
            away = cKDTree(refused).query(np.column_stack([hx, hy]))[0] > 0.3 * d_px
            hx, hy = hx[away], hy[away]
        if round_ and hx.size == 0:
            break
        again = _last_round(grey, x, y, hx, hy, d_px, bounds, config.min_quality,
                            coarse["light"], interior_r)
        if round_ and again[-1] == 0:
            # Nothing more found: the beads as the round before left them.
            break
        before = np.column_stack([x, y])
        x, y, quality, anchor, found = again
        # A hole's match on a back-lit crystal's interstice, whose three beads
        # were all missed, fills the hole they would be found in (it is
        # dropped at the end as touching none: a 26 px photo lost six beads
        # round two such). Dropped, its hole is searched again.
        interstice = _new_interstices(grey, before, x, y, d_px, cell.floor_px, polarity, noise)
        refused = np.vstack([refused, np.column_stack([x[interstice], y[interstice]])])
        x, y, quality = x[~interstice], y[~interstice], quality[~interstice]
        found -= int(interstice.sum())
        rejected["interstice"] += int(interstice.sum())
        recovered += found
        if interstice.any():
            continue
        # After the first round, the closer look also where a crystal's
        # beads may hide round a rung interstice (`_rung_hole`), or where the
        # first round found any bead while a hole deeper than a bead lay
        # under the bed's top: a patch it may have begun and not emptied (a
        # back-lit crystal's seven, the first round finding five). The bead
        # found need not lie in that hole: a photo with an arch's void and a
        # dim bead elsewhere pays one round more. The hole, which beads found
        # only make shallower, says when there can be none.
        if (round_ == 0 and found < HOLE_PATCH and deepest >= DEEP_HOLE_D * d_px
                and (found or _rung_hole(x, y, *rung, d_px, centre_bounds))):
            continue
        if found == 0 or (round_ == 0 and found < HOLE_PATCH):
            break
    # Refined, two matches closer than beads can be: keep the better.
    apart = _reject_duplicates(x, y, quality, MIN_SPACING_D * d_px)
    rejected["overlapping"] = int((~apart).sum())
    x, y, quality = x[apart], y[apart], quality[apart]
    clock["refine"] = time.perf_counter()
    diagnostics = {
        "image_shape": list(grey.shape),
        "polarity": "dark beads" if polarity > 0 else "bright beads",
        "n_candidates": int(x0.size), "rejected": rejected,
        "recovered_in_second_pass": recovered,
        "template_anchor": anchor["anchor"], "template_asymmetry": anchor["asymmetry"],
        "silhouette_d_px": anchor["d_silhouette_px"],
        "fit_binning": anchor["binned"],
    }
    return x, y, quality, diagnostics


def _new_interstices(grey, before, x, y, d_px, floor_px, polarity, noise):
    # Of the beads (x, y) [px, the floor at row floor_px] after a hole
    # round, those of dark beads that are new (none of the beads before it,
    # `before` (M, 2), within 0.3 d), touch none of the others
    # (`_touching_none`: the three beads round an interstice were all
    # missed) and lie at a crystal's interstice (`threefold_near`; through
    # JPEG 60 up to 3% of back-lit beads at 48 px per bead score so too,
    # each touching its neighbours).
    out = np.zeros(x.size, dtype=bool)
    if polarity < 0 or x.size < 2 or len(before) == 0:
        return out
    new = cKDTree(before).query(np.column_stack([x, y]))[0] > 0.3 * d_px
    if new.any():
        new &= _touching_none(x / d_px, (floor_px - y) / d_px, 1.0)
    if new.any():
        out[new] = threefold_near(grey, x[new], y[new], d_px, noise) > THREEFOLD_MAX
    return out


def _bead_like(grey, d_px, polarity, noise, x, y, *more):
    # The spots (x, y) [px] and their other arrays (`more`) but those of
    # dark beads that are a crystal's interstices (`threefold`, the pixel
    # noise `noise`): back-lit, an interstice rings as the three beads round
    # it do, and a match there (or on two beads' contact beside it) kept the
    # beads it overlaps out.
    if polarity < 0:
        return (x, y) + more
    keep = threefold(grey, x, y, d_px, noise) <= THREEFOLD_MAX
    return tuple(v[keep] for v in (x, y) + more)


def _bead_size_check(x_mm, y_mm, config, diagnostics):
    nn, _ = cKDTree(np.column_stack([x_mm, y_mm])).query(np.column_stack([x_mm, y_mm]), 2)
    d_apparent = float(np.median(nn[:, 1]))
    diagnostics["bead_d_apparent_mm"] = d_apparent
    if abs(d_apparent / config.bead_d_mm - 1.0) > config.bead_size_tolerance:
        raise PhotoError(
            f"beads look {d_apparent:.3f} mm across (median neighbour distance) at the scale "
            f"of a {config.cell_width_mm} mm cell, expected {config.bead_d_mm} mm within "
            f"{100 * config.bead_size_tolerance:g}%: check cell.width_mm and beads.diameter_mm")


# Largest slope of the line through the beads resting on the floor for a
# photo to be taken as square to the camera: 0.1 degree moves a bead 0.05 mm
# over a 30 mm bed.
SQUARE_SLOPE = 0.0017


def _square_cell(grey, cell, config, clock):
    # The cell as the outermost straight edges (`find_cell`) of a photo cropped
    # to it and square to the camera; checked to be the faces the beads touch
    # and lie square along.
    scale = cell.px_per_mm(config.cell_width_mm)
    d_px = scale * config.bead_d_mm
    if d_px < 8:
        raise PhotoError(f"beads would be {d_px:.1f} px across at the scale the walls give "
                         f"({scale:.2f} px/mm); expected at least 8 px per bead")
    clock["cell"] = time.perf_counter()
    x, y, quality, diagnostics = _detect(grey, cell, d_px, config, clock, spacing_check=True)
    cell = refine_edges(grey, cell, x, y, d_px)
    scale = cell.px_per_mm(config.cell_width_mm)
    diagnostics.update({
        "cell_left_px": cell.left_px, "cell_right_px": cell.right_px,
        "floor_px": cell.floor_px, "blur_px": cell.blur_px,
        "edge_coherence": cell.coherence,
        "silhouette_d_mm": diagnostics["silhouette_d_px"] / scale,
    })
    x_mm = (x - cell.left_px) / scale
    y_mm = (cell.floor_px - y) / scale
    _bead_size_check(x_mm, y_mm, config, diagnostics)
    diagnostics["warnings"] = _touch_check(x_mm, y_mm, config, diagnostics)
    # The faces bound the whole bed: beads rest on the floor across most of
    # the cell and lean on both walls.
    lining = _lining(x_mm, y_mm, config)
    floor_span = np.ptp(lining["floor"][0]) if lining["floor"][0].size else 0.0
    if (floor_span < 0.6 * config.cell_width_mm or lining["left wall"][0].size < 3
            or lining["right wall"][0].size < 3):
        raise PhotoError(
            f"the faces found do not bound the bed: beads rest on {floor_span:.1f} mm of the "
            f"floor and {lining['left wall'][0].size} and {lining['right wall'][0].size} touch "
            "the walls")
    # The beads resting on the floor (a whole row, centres to ~0.003 d)
    # show a turn of the cell; the few leaning on a wall are too few.
    t, gap = lining["floor"]
    tilt = float(np.polyfit(t, gap, 1)[0]) if t.size >= 4 else 0.0
    diagnostics["floor_slope"] = tilt
    if abs(tilt) > SQUARE_SLOPE:
        raise PhotoError(f"the beads resting on the floor are not square to the photo "
                         f"(slope {tilt:+.4f})")
    y_mm, below = _floor_from_beads(x_mm, y_mm, config, diagnostics)
    x, y, x_mm, y_mm, quality = (v[~below] for v in (x, y, x_mm, y_mm, quality))
    # On the benchmark's photos (every style, 26 px per bead) the walls come
    # out within 0.006-0.019 px of the truth (scale within 1.5e-5) and the
    # floor within 0.08-0.11 px: 0.02 px a wall for the scale, 0.1 px for
    # the window's placement.
    face_err_mm = 0.1 / scale
    scale_rel_err = math.sqrt(2) * 0.02 / (scale * config.cell_width_mm)

    def to_photo(u, v):
        return cell.left_px + np.asarray(u) * scale, cell.floor_px - np.asarray(v) * scale

    return (x, y, x_mm, y_mm, quality, scale, diagnostics, scale_rel_err, face_err_mm,
            to_photo)


def _floor_from_beads(x_mm, y_mm, config, diagnostics):
    # The floor from the beads resting on it: their centres (to ~0.003 d)
    # lie half a bead above it, where the floor's edge places it to ~0.1 px
    # (a cropped sample photo's 0.23 px low put phi 5.0e-4 off, 2.6 of its
    # phi_err). Returns the heights from it [mm] and the matches under it.
    # The bottom row: beads within 0.1 d of the lowest.
    d = config.bead_d_mm
    low = y_mm < np.percentile(y_mm, 1) + 0.1 * d
    t, gap = x_mm[low], y_mm[low] - 0.5 * d
    diagnostics["rejected"]["below_floor"] = 0
    if t.size < 4:
        return y_mm, np.zeros(y_mm.size, dtype=bool)
    # Trimmed at 0.1 d: a match a bead under the bottom row (a glint in the
    # floor bar below a frozen crystal, sample nu50hz_g03.0) tilted the
    # floor and the cell was an error.
    keep = np.ones(t.size, dtype=bool)
    for _ in range(3):
        coef = np.polyfit(t[keep], gap[keep], 1 if np.ptp(t[keep]) > 5 * d else 0)
        near = np.abs(gap - np.polyval(coef, t)) < 0.1 * d
        if near.sum() < 4 or np.array_equal(near, keep):
            break
        keep = near
    y_mm = y_mm - np.polyval(coef, x_mm)
    diagnostics["floor_from_beads_mm"] = [float(c) for c in coef]
    # Under the floor lies no bead.
    below = y_mm < (0.5 - config.touch_tolerance_d) * d
    diagnostics["rejected"]["below_floor"] = int(below.sum())
    return y_mm, below


def _lining(x_mm, y_mm, config):
    # The beads touching each face (centre within 0.1 d of half a bead from
    # it): {face: (along, across-from-face)} in mm.
    r = 0.5 * config.bead_d_mm
    near = 0.1 * config.bead_d_mm
    out = {}
    for name, along, across in (("left wall", y_mm, x_mm),
                                ("right wall", y_mm, config.cell_width_mm - x_mm),
                                ("floor", x_mm, y_mm)):
        touch = np.abs(across - r) < near
        out[name] = (along[touch], across[touch])
    return out


# How many times further off than the walls' edges a back-lit bead's
# silhouette beside a wall is taken to be, in the disagreement of the two
# on the scale: on the rig benchmark's 144 photos through the lens the
# edges kept were off by 2-4e-5 where the beads beside the walls read a
# contraction of 1-3e-4 (the back-lit phi errors followed -0.24 times it);
# a quarter of the disagreement (1 / hypot(1, 4)) stays in phi_err.
SILHOUETTE_WALL_ERR_RATIO = 4.0


# Half the difference of the centring bias at the two walls (measured on
# the beads leaning on them) above which a look is reported, [d]: under 0.003
# d under front and ring light on the rig benchmark, 0.012-0.028 d under back
# light whose spots move with parallax if the beads' interiors are fitted,
# 0.002-0.005 d if they are left out.
LOOK_BIAS_WARN_D = 0.008
# Largest rms displacement of the beads that the uncertainty of a fitted
# lens distortion may bring for the photo to be ok, [d] (the issue's
# centroid goal).
K1_WARN_D = 0.005
# Part of a back-lit bead's radius left out of its fit, [radius]. A glass
# bead before a diffuser is a ball lens: inside its dark silhouette it shows
# the diffuser as a bright spot, which moves off centre with the bead's
# angle from the camera's axis (parallax) and pulled the centres 0.01-0.03 d
# toward the photo's middle. On the rig benchmark (back light, 26 and 48 px
# per bead) leaving out 0.7-0.8 of the radius takes the rms from 0.010-0.032
# d to 0.001-0.004 d; 0.9 leaves too few pixels to fit at 26 px per bead.
BACK_LIT_INTERIOR_R = 0.7
# The cell's span above the bed's highest candidate, [d]. The bed is the
# 3-core of the candidates' neighbour graph (`_frame.find_bed`), which peels
# a top bead with fewer than three neighbours, a wall's column of them with
# it: on a front-lit rig photo the highest bead stood 1.44 d above the bed's
# top and was fitted on the half of it the span held. A match within
# TOP_CLEAR_D of the span's top (its bead reaching a template's footprint,
# 1.3 r, past it) has the span raised and the beads found again.
TOP_MARGIN_D = 1.5
TOP_CLEAR_D = 1.0
# Convergence of the walls above which a keystone is reported, [degree]: the
# walls' directions are measured to ~0.002 degrees (300 edge points each).
KEYSTONE_WARN_DEG = 0.03
# A stretch along y the contacts show is taken as real past so many of its
# sigmas when the walls do not converge (3: about 1.9e-3 for 900 beads, what
# a 3.5-degree tilt gives, 3.5e-3 for 260).
STRETCH_SIGNIFICANT = 3.0
# Largest error of the heights, at the bed's top, that the contacts' fit of
# a keystone's foreshortening may leave for the photo to be ok, [d]: the
# stretch is good to ~6e-4 for 900 beads (the packing's own anisotropy as
# the centroids' scatter shows it), 0.018 d at the top of a 30 mm bed, so a
# tilted camera is a warning unless the bed is under ~8 mm high.
STRETCH_WARN_D = 0.005


def _k1_displacement(x, y, centre, half):
    # Rms displacement of the points (x, y) [px] per unit of k1, less the
    # shift and scale the walls and floor, placed through the same lens,
    # take up.
    dx, dy = np.asarray(x) - centre[0], np.asarray(y) - centre[1]
    g = (dx * dx + dy * dy) / (half * half)
    design = np.zeros((2 * dx.size, 3))
    design[:dx.size, 0] = 1.0
    design[dx.size:, 1] = 1.0
    design[:, 2] = np.r_[dx, dy]
    move = np.r_[dx * g, dy * g]
    res = move - design @ np.linalg.lstsq(design, move, rcond=None)[0]
    return float(np.sqrt(2.0 * np.mean(res ** 2)))


# Most matches a rig photo may hold apart from the bed, as a fraction of all:
# specks and a glare line's spots are a few; more is a bed that fell apart
# into pieces (beads missed along a line), which is not to be cut.
DETACHED_MAX = 0.02


def _detached(x, y, d_px):
    """Matches apart from the bed (``(N,)`` bool).

    A settled bead rests on others or on the floor: the bed is one network
    of beads a bead apart (links up to `_frame.LINK_D`). Matches in other
    pieces of it (a speck, or a glare line's spots a bead or two above the
    free surface, where one would raise a column's top and the window with
    it) are none, unless those pieces hold more than DETACHED_MAX of all.
    """
    pairs = cKDTree(np.column_stack([x, y])).query_pairs(LINK_D * d_px, output_type="ndarray")
    label = pieces(pairs, x.size)
    apart = label != np.argmax(np.bincount(label))
    return apart if apart.sum() <= DETACHED_MAX * x.size else np.zeros(x.size, dtype=bool)


# A bead with another above it within so many d is inside the bed, not on top
# (`imaging.synthetic.dense_packing` of 260 and 900 beads: at 1.5 d, two
# beads with a gap above them were taken for floating).
COVER_D = 2.0


def _floating_tops(x_mm, y_mm, d_mm, width_mm=None):
    """Matches that rest on nothing held up, directly or through others (``(N,)`` bool).

    Under gravity every bead rests on the floor or on beads below it, ones it
    touches: 0.93-1.07 d away in projection (`_frame.TOUCH_LO_D`). Held up
    are the bottom row, every match resting on one held up, and every match
    with one held up above it within COVER_D: inside the bed a bead whose
    support was missed still holds up those above it, and a bead leaning on
    a wall may rest on one barely below it. A match rests on a bead whose
    centre is at least a quarter bead lower, or on one lower at all where
    it is braced on its other side by another lower bead it touches or by a
    wall (``width_mm``, [mm]; friction holds such an arch: 5 of the bundled
    sample's 150 photos had a surface bead wedged so, its contacts 0.06-0.24
    d lower, taken for floating). The rest is none: spots above the free
    surface, alone or in a chain (two spots of a glare line 0.95 d apart,
    the lower 1.2 d from the bed's top bead, the upper resting on it, on a
    front-lit rig photo: 902 beads of 900). Of 46400 beads in 80 settled
    packings none is taken for floating, 3 with 1% of them missed at random,
    12 with 3%.
    """
    if x_mm.size == 0:
        return np.zeros(0, dtype=bool)
    n = x_mm.size
    pairs = cKDTree(np.column_stack([x_mm, y_mm])).query_pairs(COVER_D * d_mm,
                                                               output_type="ndarray")
    # Both ways round: (i, j) with j's place from i's and whether they touch.
    i, j = np.r_[pairs[:, 0], pairs[:, 1]], np.r_[pairs[:, 1], pairs[:, 0]]
    dx, dy = x_mm[j] - x_mm[i], y_mm[j] - y_mm[i]
    dist = np.hypot(dx, dy)
    touch = (dist > TOUCH_LO_D * d_mm) & (dist < TOUCH_HI_D * d_mm)
    lower = touch & (dy < 0)
    # Braced on the left (right): a lower bead it touches there, or the wall.
    left, right = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    left[i[lower & (dx < 0)]] = True
    right[i[lower & (dx > 0)]] = True
    if width_mm is not None:
        reach = 0.5 * TOUCH_HI_D * d_mm
        left |= x_mm < reach
        right |= x_mm > width_mm - reach
    # j holds i up: i rests on j, or j stands above i.
    holds = ((touch & (dy < -0.25 * d_mm)) | (lower & left[i] & right[i])
             | (dy > 0.25 * d_mm))
    # On the floor: the bottom row, which the floor's fit (after this) puts
    # at half a bead; before it, the frame's floor may be 0.1 d off.
    floor = np.nonzero(y_mm < max(0.6 * d_mm, float(np.percentile(y_mm, 1)) + 0.25 * d_mm))[0]
    # Held up is what the floor (node n) reaches along those links.
    src = np.r_[np.full(floor.size, n), j[holds]]
    dst = np.r_[floor, i[holds]]
    graph = csr_matrix((np.ones(src.size, dtype=np.int8), (src, dst)), shape=(n + 1, n + 1))
    held = np.zeros(n + 1, dtype=bool)
    held[breadth_first_order(graph, n, directed=True, return_predecessors=False)] = True
    return ~held[:n]


def _touching_none(x_mm, y_mm, d_mm):
    """Matches off the floor that touch no other (``(N,)`` bool).

    A bead at rest touches a bead or the floor: in projection its nearest
    neighbour sits within `_frame.TOUCH_HI_D` (an empty gap under the free
    surface of a JPEG'd rig photo, 1.1-1.3 d from the three beads round it,
    matched the mean bead). Of 34800 beads in 60 settled packings
    (`imaging.synthetic.dense_packing`, 260 and 900 beads) one is that far
    from all others.
    """
    if x_mm.size < 2:
        return np.zeros(x_mm.size, dtype=bool)
    pts = np.column_stack([x_mm, y_mm])
    nearest, _ = cKDTree(pts).query(pts, 2)
    return (nearest[:, 1] > TOUCH_HI_D * d_mm) & (y_mm > 0.6 * d_mm)


def _rig_cell_unguessed(grey, guesses, config, clock):
    # The rig path again without the first guesses at the bead size, or None.
    # A guess from the photo's outermost edges may give a bed of the gaps
    # between the beads that spans the cell (a front-lit 12 mm cell's dark
    # gaps at 28 px against beads of 24): the beads found in its frame then
    # fail the checks (no bead within 3.3 d of a wall found). The bead sizes
    # the photo's own spots give are tried then.
    if not guesses or config.px_per_mm is not None:
        return None
    try:
        return _rig_cell(grey, [], config, clock)
    except PhotoError:
        return None


def _rig_cell_unmoved(grey, config, clock, err):
    # The rig path again in the run's frame, unmoved (`_unmoved`), where the
    # photo's own faces failed (`err`: none found, or a wall found on another
    # edge and the beads then not touching it), or None without a run's
    # frame or where that fails too.
    if config.setup is None or config.setup.run_frame is None:
        return None
    try:
        return _rig_cell(grey, [], config, clock, unmoved=err)
    except PhotoError:
        return None


def _own_or_run_frame(faces, setup, config, lens):
    # The photo's own frame from its faces or, with the run's frame, that
    # placed where its walls and floor put the cell: (frame, warning or
    # None).
    run = setup.run_frame
    # With a run's frame, found through its lens bow, to map to the px it does.
    run_k1 = None if run is None or setup.camera is not None else run.frame.k1
    frame = frame_from_faces(faces, config.cell_width_mm, k1=run_k1, camera=setup.camera,
                             lens=lens)
    if run is None:
        return frame, None
    placed, mismatch = place(frame, run)
    if mismatch["sigmas"] <= RUN_FRAME_SIGMAS:
        return placed, None
    # The run's frame is placed by this photo's own walls and floor, which
    # then cannot be told from a moved camera's.
    warning = (f"the cell lies {mismatch['px']:.2f} px from where the run's frame puts it, "
               f"{mismatch['sigmas']:.1f} times as far as the {len(run.photos)} photos it was "
               "fitted to lie: the camera or the cell moved, or this photo's walls are off the "
               "faces; measured in its own frame")
    return frame, warning


def _unmoved(grey, run, config, err):
    # A photo of a run whose camera stays put, its own faces not found or
    # not the cell's (`err`: a wall hidden, a glare along it, a wall found
    # on another edge): the cell lies where the run's frame puts it,
    # unmoved, to the scatter of its photos' translations, which the faces'
    # places (phi_err's window part) take in. The beads leaning on the walls
    # and resting on the floor place the cell again, and a frame they do not
    # fit is an error. Returns (frame, bed, warning).
    frame = run.frame
    shake_mm = run.shake_px / frame.px_per_mm
    face_err = {name: math.hypot(err_mm, shake_mm) for name, err_mm in frame.face_err_mm.items()}
    record = {"photos": len(run.photos), "unmoved": True, "shake_px": run.shake_px}
    frame = replace(frame, face_err_mm=face_err,
                    diagnostics=dict(frame.diagnostics, run_frame=record))
    warning = (f"this photo's own cell faces were not established ({err}); measured in the "
               f"run's frame where its {len(run.photos)} photos lie, to {run.shake_px:.2f} px rms")
    return frame, find_bed(grey, frame.px_per_mm * config.bead_d_mm), warning


def _rig_cell(grey, guesses, config, clock, unmoved=None):
    # The cell found from its beads (`_frame.find_faces`, the bead sizes in
    # `guesses` tried first), the photo resampled onto the cell's frame, the
    # beads found there. With `unmoved` (why the photo's own faces failed),
    # in the run's frame as the run's photos lie.
    if config.px_per_mm is not None:
        guesses = [_camera_guess(config)]
    setup = config.setup or PhotoSetup()
    # The lens's nominal focal length serves where no calibration or corners do.
    lens = setup.lens if setup.camera is None and setup.corners_px is None else None
    run_warning = None
    if setup.corners_px is not None:
        frame, bed = frame_from_corners(grey, setup, config.cell_width_mm, config.bead_d_mm)
    elif unmoved is not None:
        frame, bed, run_warning = _unmoved(grey, setup.run_frame, config, unmoved)
    else:
        faces = find_faces(grey, config.cell_width_mm, config.bead_d_mm, guesses=guesses,
                           tolerance=config.bead_size_tolerance)
        bed = faces.bed
        frame, run_warning = _own_or_run_frame(faces, setup, config, lens)
    s = frame.px_per_mm
    d_px = s * config.bead_d_mm
    if d_px < 8:
        raise PhotoError(f"beads are {d_px:.1f} px across at the scale the walls give "
                         f"({s:.2f} px/mm); expected at least 8 px per bead")
    # The cell's span in view: the faces plus a guard, up to the bed's top
    # (its highest candidate) and TOP_MARGIN_D above.
    guard = max(0.5 * config.bead_d_mm, 3.0 * frame.blur_px / s)
    _, bed_y = frame.to_cell(bed.x, bed.y)
    top = float(bed_y.max()) + TOP_MARGIN_D * config.bead_d_mm
    # Dark beads on a bright plate are back-lit glass: fitted on their
    # silhouettes alone.
    interior_r = BACK_LIT_INTERIOR_R if bed.polarity > 0 else None
    gx, gy = frame.to_cell(bed.x[bed.grown], bed.y[bed.grown])
    for attempt in range(2):
        rect = rectify(grey, frame, (-guard, config.cell_width_mm + guard), (-guard, top))
        cell = CellEdges(left_px=guard * s, right_px=(guard + config.cell_width_mm) * s,
                         floor_px=top * s, blur_px=frame.blur_px, coherence=1.0)
        clock["cell"] = time.perf_counter()
        # The beads' polarity is the bed's, judged over the bed where it
        # found the cell: within the cell alone a front lamp's shadows on the
        # plate, dark spots a bead apart, may outvote the beads.
        # The beads the bed was grown by are the first candidates there.
        seeds = ((np.asarray(gx) + guard) * s, (top - np.asarray(gy)) * s)
        xr, yr, quality, diagnostics = _detect(rect, cell, d_px, config, clock,
                                               interior_r=interior_r, polarity=bed.polarity,
                                               seeds=seeds)
        highest = top - float(yr.min()) / s
        if attempt or highest < top - TOP_CLEAR_D * config.bead_d_mm:
            break
        # A match that close to the span's top was fitted on the part of its
        # bead the span holds: the span raised over it and the beads found
        # again.
        top = highest + TOP_MARGIN_D * config.bead_d_mm
    diagnostics["span_raised"] = bool(attempt)
    alone = _detached(xr, yr, d_px)
    diagnostics["rejected"]["isolated"] = int(alone.sum())
    xr, yr, quality = xr[~alone], yr[~alone], quality[~alone]
    x_mm = xr / s - guard
    y_mm = top - yr / s
    floating = _floating_tops(x_mm, y_mm, config.bead_d_mm, config.cell_width_mm)
    diagnostics["rejected"]["floating"] = int(floating.sum())
    xr, yr, quality = xr[~floating], yr[~floating], quality[~floating]
    x_mm, y_mm = x_mm[~floating], y_mm[~floating]
    if x_mm.size < 3:
        # A frame from a wrong bead size can leave nothing that rests on the
        # bed: an error, so the next size is tried.
        raise PhotoError(f"no beads found in the cell's frame: {int(alone.sum())} matches apart "
                         f"from the bed, {int(floating.sum())} resting on nothing")
    x_px, y_px = frame.to_photo(x_mm, y_mm)
    y_mm, below = _floor_from_beads(x_mm, y_mm, config, diagnostics)
    x_px, y_px, x_mm, y_mm, quality = (v[~below] for v in (x_px, y_px, x_mm, y_mm, quality))
    d = config.bead_d_mm
    # A look's centring bias across, from the beads leaning on the walls,
    # whose faces the edges placed: a touching sphere's centre lies half a
    # bead from the face at any depth. A lamp to one side draws every bead's
    # highlight and shadow the same way: the same offset at both walls,
    # corrected. A part that differs between the walls is a second reading
    # of the faces' place, and the two readings disagree on the scale.
    # Bright beads, fitted whole, show beside a face what they show in the
    # bulk: either the edges are off where the beads say (front and ring
    # light on the rig benchmark's 28 mm cell: the bulk's contraction across
    # matches the walls' to 1e-5) or the beads leaning on a wall are off
    # where the bulk is not. Neither known the better, the scale is taken
    # halfway, along x and y alike. A back-lit bead's silhouette, its
    # interior left out, meets the wall's edge on one side: the beads leaning
    # on the walls show a contraction the bulk has not (1-3e-4 against 2-4e-5
    # on the same benchmark, 7.8e-4 against 1e-4 in a 12 mm cell), and the
    # edges' scale is kept. Bright beads' two readings are taken as good as
    # each other: each off by at least the edges' own error and by at least
    # the disagreement shared between them, |slope| / sqrt(2) (with its
    # statistical error). The scale found, halfway, is good to
    # sqrt((1 - w)^2 + w^2) = 1 / sqrt(2) times that: to half the
    # difference, what it is off by where one reading is right. The edges
    # kept under back light carry SILHOUETTE_WALL_ERR_RATIO times less of it
    # than the silhouettes. The disagreement is counted once, not again
    # beside the edges' error (through the lens, on the rig benchmark's 144
    # photos, phi_err came out 3.3 times the rms phi error that way; 2.4
    # with back light's shared alike; front-lit photos' errors followed
    # -0.47 times the disagreement, half of it, their edges being off).
    r = 0.5 * d
    lining = _lining(x_mm, y_mm, config)
    offsets = {"left": lining["left wall"][1] - r, "right": r - lining["right wall"][1]}
    bias, bias_err = {}, {}
    for side, off in offsets.items():
        if off.size >= 3:
            bias[side] = float(np.median(off))
            # The median's sd: 1.25 sd / sqrt(n), the sd from the MAD.
            spread = 1.4826 * float(np.median(np.abs(off - bias[side])))
            bias_err[side] = 1.25 * max(spread, 1e-4 * config.bead_d_mm) / math.sqrt(off.size)
    shift = float(np.mean(list(bias.values()))) if bias else 0.0
    span = config.cell_width_mm - config.bead_d_mm
    slope = (bias["right"] - bias["left"]) / span if len(bias) == 2 else 0.0
    beads_weight = 0.5 if interior_r is None and len(bias) == 2 else 0.0
    taken = beads_weight * slope
    # About the cell's middle across and the bottom row's centres, which
    # the floor's fit placed, up.
    x_mm = x_mm - shift - taken * (x_mm - 0.5 * config.cell_width_mm)
    y_mm = y_mm - taken * (y_mm - r)
    # look_rel_err: what the disagreement adds to the edges' error (in
    # quadrature, `phi_uncertainty`). One wall alone cannot tell a
    # contraction: its offset may be one by up to all of it.
    share = math.hypot(1.0 - beads_weight, beads_weight)
    if len(bias) == 2:
        # The part of the disagreement each reading is taken to carry.
        carried = (1.0 / math.sqrt(2.0) if interior_r is None
                   else 1.0 / math.hypot(1.0, SILHOUETTE_WALL_ERR_RATIO))
        each = max(frame.scale_rel_err,
                   math.hypot(slope, math.hypot(*bias_err.values()) / span) * carried)
        look_rel_err = share * math.sqrt(each ** 2 - frame.scale_rel_err ** 2)
    else:
        look_rel_err = abs(shift) / config.cell_width_mm
    diagnostics["bias_across_mm"] = shift
    diagnostics["bias_at_walls_mm"] = bias
    diagnostics["look_contraction_x"] = -slope
    diagnostics["look_scale_applied"] = -taken
    diagnostics["look_rel_err"] = look_rel_err
    # Along y a stretch the walls cannot see: a keystone tilt foreshortens
    # the cell by 1 - cos(tilt) (it depends on the camera's distance, not
    # in the three lines), and a back light's parallax contracts heights as
    # it does widths. The beads' contacts, one diameter long in every
    # direction, measure it against the widths the walls fixed.
    # With the lab's camera model or the lens's focal length the frame is
    # the cell plane's own: the tilt follows from the walls' convergence and
    # the focal length (`_frame._homography`), its foreshortening good to a
    # few 1e-5 for a 2-degree keystone. The contacts then correct only a
    # back light's parallax, past their noise: under a lamp in front the
    # walls leave nothing for a stretch to be, and one past the noise is the
    # packing's own fabric (a settled bed's contacts lean toward the
    # vertical: a front-lit 12 mm sample photo's read -1.5e-3 at 3.1 sigmas
    # and, applied, put phi 1.8e-3 off).
    faces = frame.diagnostics["faces"]
    converge = faces["walls_converge_deg"]
    # None unless the frame measured the tilt itself (a camera model or a
    # lens, no hand-given corners).
    foreshortening_sigma = faces.get("foreshortening_sigma")
    stretch, stretch_err, contacts = lattice_aspect(x_mm, y_mm, config.bead_d_mm)
    keystone = converge > KEYSTONE_WARN_DEG and foreshortening_sigma is None
    # What the frame cannot see: a tilt without the focal length, a back
    # light's parallax.
    unseen = foreshortening_sigma is None or interior_r is not None
    applied = (math.isfinite(stretch_err)
               and (keystone or (unseen and abs(stretch) > STRETCH_SIGNIFICANT * stretch_err)))
    diagnostics["contacts_stretch_y"] = {"value": stretch, "sigma": stretch_err,
                                         "contacts": contacts, "applied": bool(applied)}
    to_photo = frame.to_photo
    if applied:
        y_mm = y_mm / (1.0 + stretch)

        def to_photo(u, v):
            return frame.to_photo(u, np.asarray(v) * (1.0 + stretch))
    height = float(np.percentile(y_mm, 99)) + 0.5 * config.bead_d_mm
    if lens is not None:
        diagnostics["lens"] = {"focal_length_mm": lens.focal_length_mm,
                               "pixel_pitch_um": 1e3 * lens.pixel_pitch_mm,
                               "focal_px": faces["focal_px"], "rel_err": lens.rel_err,
                               "source": lens.source}
    diagnostics.update({"frame": frame.diagnostics, "blur_px": frame.blur_px,
                        "homography": frame.homography.tolist(), "k1": frame.k1,
                        "silhouette_d_mm": diagnostics["silhouette_d_px"] / s})
    _bead_size_check(x_mm, y_mm, config, diagnostics)
    warnings = _touch_check(x_mm, y_mm, config, diagnostics)
    if applied:
        # The heights' error from the stretch's uncertainty, at the bed's top.
        height_err = stretch_err * height
        if height_err > STRETCH_WARN_D * config.bead_d_mm:
            warnings.append(f"the beads' contacts fix the cell's scale along y (stretched "
                            f"{stretch:+.1e}; walls converge {converge:.2f} degrees) only to "
                            f"{height_err / config.bead_d_mm:.4f} d at the bed's top")
        elif stretch > STRETCH_SIGNIFICANT * stretch_err:
            # A tilt and a parallax only ever shorten heights: a stretch
            # the other way is something the camera's model lacks.
            warnings.append(f"the beads' contacts are {stretch:+.1e} longer along y than "
                            "across (a keystone or a back light's parallax shortens them)")
    elif math.isfinite(stretch_err) and abs(stretch) > STRETCH_SIGNIFICANT * stretch_err:
        # Left as the packing's own, but a focal length off (a zoom lens's
        # EXIF, a calibration of another lens) would leave one too: a tilt
        # read through twice the focal length foreshortens a 2-degree
        # keystone's cell by 2.4e-3 instead of 6e-4.
        source = "the camera model" if lens is None else lens.source
        warnings.append(f"the beads' contacts are {stretch:+.1e} longer along y than across "
                        f"({abs(stretch) / stretch_err:.1f} sigma) where the walls' tilt through "
                        f"the focal length ({source}) leaves none: the packing's own fabric, or "
                        "that focal length off; not corrected")
    # A bias the same at both walls (a lamp's) is corrected in full; one that
    # varies across the cell halfway for bright beads, not for silhouettes.
    varying_d = 0.5 * abs(slope) * span / config.bead_d_mm
    if varying_d > LOOK_BIAS_WARN_D or (len(bias) < 2 and abs(shift) > LOOK_BIAS_WARN_D
                                        * config.bead_d_mm):
        warnings.append(f"the beads leaning on the walls sit {bias.get('left', 0.0):+.3f} and "
                        f"{bias.get('right', 0.0):+.3f} mm off half a bead from the faces: the "
                        f"walls' edges and the bead look disagree on the scale by {-slope:+.1e} "
                        f"({-taken:+.1e} taken)")
    # A lens's distortion fitted to the walls' bow: doubtful where its
    # uncertainty moves the beads by more than K1_WARN_D rms.
    if frame.diagnostics["k1_fitted"]:
        k1_move_d = (frame.diagnostics["k1_sigma"]
                     * _k1_displacement(bed.x, bed.y, frame.centre_px, frame.half_diagonal_px) / d_px)
        diagnostics["k1_move_d"] = k1_move_d
        if k1_move_d > K1_WARN_D:
            warnings.append(f"lens distortion k1 = {frame.k1:+.4f} fitted to the walls' bow, "
                            f"+-{frame.diagnostics['k1_sigma']:.4f}: the beads uncertain by "
                            f"{k1_move_d:.4f} d rms; a camera calibration would make it exact")
    if run_warning:
        warnings.append(run_warning)
    diagnostics["warnings"] = warnings
    face_err = max(frame.face_err_mm.values())
    if applied:
        # Applied on its significance alone, the stretch may be the packing's
        # own, at 3 sigmas about one photo in 400: a chance one undone costs
        # phi all of it. Half the correction, the two readings' half
        # difference, is taken in (a ring-lit 12 mm cell's packing read
        # -2.0e-3 at 3.1 sigmas, phi 1.9e-3 off: 2.4 phi_err without it).
        fluke = 0.0 if keystone else 0.5 * abs(stretch)
        diagnostics["stretch_rel_err"] = min(math.hypot(stretch_err, fluke), 1.0)
    elif foreshortening_sigma is not None:
        diagnostics["stretch_rel_err"] = foreshortening_sigma
    # The beads' reading of the scale taken as good as the edges' (in a 12 mm
    # ring-lit cell both were off alike by 2.6e-4).
    scale_rel_err = share * frame.scale_rel_err
    return (x_px, y_px, x_mm, y_mm, quality, s, diagnostics, scale_rel_err, face_err,
            to_photo)


def process_photo(path, config):
    """Read and process one photo; a photo that fails gives an error result.

    Parameters
    ----------
    path : path-like
        PNG, TIFF (8/16-bit) or JPEG.
    config : ProcessConfig
        Without a camera model or a lens in its setup, the lens the photo's
        EXIF states (`imaging._lens.read_lens`) is used.

    Returns
    -------
    PhotoResult
        ``status == "error"`` with the reason in ``error`` when the photo
        is unreadable or gives no phi; never raises for a bad photo.
    """
    try:
        grey, bit_depth = load_photo(path)
        result = process_image(grey, _with_stated_lens(path, grey.shape, config))
    except PhotoError as err:
        message = str(err)
        if str(path) not in message:
            message = f"{path}: {message}"
        return PhotoResult(status="error", error=message)
    result.diagnostics["bit_depth"] = bit_depth
    return result


def _with_stated_lens(path, shape, config):
    # The config with the lens the photo's EXIF states, where its setup
    # names neither a camera model nor a lens.
    setup = config.setup or PhotoSetup()
    if setup.camera is None and setup.lens is None and frame_address(path) is None:
        lens = read_lens(path, shape)
        if lens is not None:
            return replace(config, setup=replace(setup, lens=lens))
    return config


def _faces_of(path, config):
    # One photo's faces as the rig path finds them: through the lens its
    # EXIF states, in its region of interest, the bead size tried first
    # the camera's scale or the photo's outermost straight edges'. Returns
    # them, the setup the cut sees and the photo's (height, width).
    grey, _ = load_photo(path)
    setup = _with_stated_lens(path, grey.shape, config).setup or PhotoSetup()
    shape = grey.shape
    grey, crop = prepare_photo(grey, setup)
    if crop is not None:
        setup = crop.setup
    guesses = []
    if config.px_per_mm is not None:
        guesses = [_camera_guess(config)]
    else:
        with contextlib.suppress(PhotoError):
            guesses = [_edges_guess(find_cell(grey), config)]
    faces = find_faces(grey, config.cell_width_mm, config.bead_d_mm, guesses,
                       config.bead_size_tolerance)
    return faces, setup, shape


def fit_run_frame(paths, config, photos=RUN_FRAME_PHOTOS):
    """The cell's frame of a run whose camera stays put, fitted over several of its photos.

    Parameters
    ----------
    paths : sequence of path-like
        The run's photos in tap order; the first ``photos`` of them are used
        (as ``tapbed process`` does: a run followed as it is written then
        ends with the frame the finished run gives).
    config : ProcessConfig
        The run's, its setup without a ``run_frame``; the lens each photo's
        EXIF states where the setup names none (as `process_photo`).
    photos : int
        How many photos to fit together.

    Returns
    -------
    run_frame : imaging.RunFrame or None
        None with fewer than `imaging._run.RUN_FRAME_MIN_PHOTOS` photos
        whose faces were found, with hand-given corners (they place every
        photo's frame), or when the photos state different lenses.
    problems : list of str
        Why photos were left out, or why there is no frame.
    """
    if config.setup is not None and config.setup.corners_px is not None:
        return None, ["the corners given in run.toml place every photo's frame"]
    paths = list(paths)[:photos]
    found, names, shapes, lenses, problems = [], [], [], {}, []
    for path in paths:
        try:
            faces, setup, shape = _faces_of(path, config)
        except PhotoError as err:
            message = str(err)
            problems.append(message if str(path) in message else f"{path}: {message}")
            continue
        if shapes and shape != shapes[0]:
            return None, problems + [
                f"photos of different sizes cannot share a frame: {path} is {shape[1]} x "
                f"{shape[0]} px, {names[0]} {shapes[0][1]} x {shapes[0][0]}"]
        found.append(faces)
        names.append(str(path))
        shapes.append(shape)
        # One lens stated alike by each photo (its source names the photo).
        lens = setup.lens
        lenses.setdefault(None if lens is None else replace(lens, source=""), lens)
        # The camera model as the cut to the region of interest sees it.
        camera = setup.camera
    if len(found) < RUN_FRAME_MIN_PHOTOS:
        return None, problems + [f"{len(found)} of {len(paths)} photos gave the cell's faces, "
                                 f"fewer than {RUN_FRAME_MIN_PHOTOS}: each photo its own frame"]
    if len(lenses) > 1:
        return None, problems + ["the photos state different lenses: each photo its own frame"]
    lens = None if camera is not None else next(iter(lenses.values()))
    try:
        frame = pool_faces(found, config.cell_width_mm, names, camera=camera, lens=lens)
    except PhotoError as err:
        return None, problems + [f"no frame from the faces of {len(found)} photos: {err}"]
    left_out = frame.frame.diagnostics.get("photos_left_out", [])
    return frame, problems + [f"{path}: left out of the run's frame, its walls off the line of "
                              f"the other {len(frame.photos)} photos' (a wall found on another "
                              "edge, or the camera moved)" for path in left_out]
