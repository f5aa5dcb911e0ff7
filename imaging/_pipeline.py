"""One photo -> bead centroids (px and mm) -> packing fraction in the window."""

import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.spatial import cKDTree

from ._beads import CANDIDATE_SIGMA, SYMMETRIC_BELOW, find_candidates, refine_centres, suppress_close
from ._cell import find_cell, refine_edges
from ._load import PhotoError, load_photo, to_grey
from ._window import measurement_window, packing_fraction

__all__ = ["PhotoResult", "ProcessConfig", "process_image", "process_photo"]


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
    """

    cell_width_mm: float
    bead_d_mm: float = 1.0
    margin_mm: float = 4.0
    px_per_mm: float | None = None
    scale_tolerance: float = 0.01
    bead_size_tolerance: float = 0.06
    min_quality: float = 0.5

    def __post_init__(self):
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


@dataclass(frozen=True)
class PhotoResult:
    """What one photo gave.

    Attributes
    ----------
    status : str
        ``"ok"`` or ``"error"``.
    error : str
        Why the photo failed ("" when ok).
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
    diagnostics: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.status not in ("ok", "error"):
            raise ValueError(f"status must be 'ok' or 'error', got {self.status!r}")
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
# least so many px per bead. The first two rounds only bring the candidates
# from ~0.05 d to a few thousandths of d and map the light, which a copy with
# 12 px per bead does as well at a quarter of the pixels of 24. The last
# round gives the centres: 26 px per bead at full resolution give them to
# 0.0025 d, a binned copy with at least 24 resolves the edge as well and
# averages the noise of the b^2 pixels it merges (at 48 px per bead 2x2
# binning costs 0.0005 d of rms and halves the time per photo).
COARSE_FIT_PX = 12.0
MIN_FIT_PX = 24.0


def _refine(grey, x0, y0, strength, d_px, bounds, min_quality, min_px, **kw):
    b = max(1, int(d_px // min_px))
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


def _hole_candidates(x, y, hx, hy, d_px, centre_bounds):
    # Beads the first rounds missed (dim ones under low-contrast light) leave
    # a bead-sized hole in the bed. Candidates for them: any ring response
    # (hx, hy: every peak, however faint) that falls in such a hole below
    # the top of the bed, and where the ring finds no peak at all, the
    # deepest points of the hole itself.
    if x.size < 10:
        return np.empty(0), np.empty(0)
    tree = cKDTree(np.column_stack([x, y]))
    # The deepest points of the distance to the beads found: the local
    # maxima of that distance within 0.6 d (on a 0.1 d grid).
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
    # Most ring peaks sit on beads found: the depth at a peak's grid point
    # (within 0.14 d of its distance to the beads: both ends snapped to the
    # grid) sets those aside before the exact distance is asked.
    maybe = depth[nearest(hy, rows), nearest(hx, cols)] > 0.6 * d_px
    hx = np.r_[hx[maybe], cols[pit_col]]
    hy = np.r_[hy[maybe], rows[pit_row]]
    if hx.size == 0:
        return hx, hy
    dist, _ = tree.query(np.column_stack([hx, hy]))
    far = (dist > 0.8 * d_px) & (hy > y.min())
    hx, hy = hx[far], hy[far]
    # A hole in the bed has beads around it (a settled bead rests on at
    # least two and touches more): an empty stretch of cell does not.
    around = tree.query_ball_point(np.column_stack([hx, hy]), 1.3 * d_px, return_length=True)
    hx, hy = hx[around >= 2], hy[around >= 2]
    # A ring peak and a pit in one hole are one candidate.
    keep = suppress_close(hx, hy, 0.3 * d_px)
    return hx[keep], hy[keep]


# Smallest contrast, relative to the typical bead's, of a bead recovered in a
# hole. On the benchmark's photos (5 seeds, every style, 26 and 48 px per
# bead: 433 hole candidates) an empty hole fits a gain within 0.06 of zero
# (the background's own structure) and the dimmest bead 0.41 (a ring-lit bead
# deep in the gap): 0.2 is 3x clear of the one and 2x of the other.
HOLE_MIN_GAIN = 0.2


def _last_round(grey, x, y, hx, hy, d_px, bounds, min_quality, light):
    # The last round refines the beads found, with a mean bead stacked from
    # them alone and the light the first rounds mapped divided out, and
    # tries the hole candidates (hx, hy) beside them.
    n = x.size
    strength = np.r_[np.ones(n), np.zeros(hx.size)]
    ax, ay, aq, info = _refine(grey, np.r_[x, hx], np.r_[y, hy], strength, d_px, bounds,
                               min_quality, MIN_FIT_PX, rounds=1, iters=(2,), light=light)
    # A bead in a hole may be dim (lit from its depth in the gap, its own
    # albedo): it needs the sign of a bead and a contrast g of at least
    # HOLE_MIN_GAIN of the typical one, and to match half as well as a bead
    # must once its lower contrast is allowed for. The quality is the share
    # of the pixels' variance the match explains, S / (S + N); a bead of
    # contrast g has g^2 the signal S of a typical one over the same noise N.
    g = info["gain"][n:] / np.median(info["gain"][:n])
    q_min = 0.5 * min_quality
    signal_to_noise = g ** 2 * q_min / (1.0 - q_min)
    good = ((g >= HOLE_MIN_GAIN) & (aq[n:] >= signal_to_noise / (1.0 + signal_to_noise))
            & (np.hypot(ax[n:] - hx, ay[n:] - hy) <= 0.3 * d_px))
    # Best matches first; one that converged onto a bead already kept is a
    # duplicate.
    kept = list(range(n))
    for k in sorted(np.nonzero(good)[0] + n, key=lambda i: -aq[i]):
        if np.hypot(ax[kept] - ax[k], ay[kept] - ay[k]).min() > 0.5 * d_px:
            kept.append(k)
    kept = np.asarray(kept)
    return ax[kept], ay[kept], aq[kept], info, kept.size - n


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
        With ``status == "ok"``.

    Raises
    ------
    PhotoError
        When the photo cannot give phi: no cell, no beads, a scale or bead
        size that disagrees with the configuration, no room for the window.
    """
    clock = {"start": time.perf_counter()}
    grey = to_grey(image)
    cell = find_cell(grey)
    scale = cell.px_per_mm(config.cell_width_mm)
    d_px = scale * config.bead_d_mm
    if d_px < 8:
        raise PhotoError(f"beads would be {d_px:.1f} px across at the scale the walls give "
                         f"({scale:.2f} px/mm); expected at least 8 px per bead")
    clock["cell"] = time.perf_counter()
    # Pixels a blurred wall edge reaches belong to no bead.
    guard = 1.0 + 2.5 * cell.blur_px
    bounds = (cell.left_px + guard, cell.right_px - guard, 0.0, cell.floor_px - guard)
    centre_bounds = (cell.left_px + 0.3 * d_px, cell.right_px - 0.3 * d_px,
                     0.0, cell.floor_px - 0.3 * d_px)
    x_ring, y_ring, strength, significance, polarity = find_candidates(grey, d_px, centre_bounds)
    clear = significance > CANDIDATE_SIGMA
    x0, y0, strength = x_ring[clear], y_ring[clear], strength[clear]
    clock["candidates"] = time.perf_counter()
    if x0.size == 0:
        raise PhotoError("no beads found in the cell")
    x, y, quality, coarse = _refine(grey, x0, y0, strength, d_px, bounds, config.min_quality,
                                    COARSE_FIT_PX, symmetric_below=4 * SYMMETRIC_BELOW)

    rejected = {}
    weak = quality < config.min_quality
    drifted = np.hypot(x - x0, y - y0) > 0.3 * d_px
    outside = ((x < centre_bounds[0]) | (x > centre_bounds[1]) | (y > centre_bounds[3])
               | (y < -0.5 * d_px))
    rejected["weak_match"] = int(weak.sum())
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
    hx, hy = _hole_candidates(x, y, x_ring, y_ring, d_px, centre_bounds)
    x, y, quality, anchor, recovered = _last_round(grey, x, y, hx, hy, d_px, bounds,
                                                   config.min_quality, coarse["light"])
    clock["refine"] = time.perf_counter()

    cell = refine_edges(grey, cell, x, y, d_px)
    scale = cell.px_per_mm(config.cell_width_mm)
    diagnostics = {
        "image_shape": list(grey.shape),
        "cell_left_px": cell.left_px, "cell_right_px": cell.right_px,
        "floor_px": cell.floor_px, "blur_px": cell.blur_px,
        "edge_coherence": cell.coherence,
        "polarity": "dark beads" if polarity > 0 else "bright beads",
        "n_candidates": int(x0.size), "rejected": rejected,
        "recovered_in_second_pass": recovered,
        "template_anchor": anchor["anchor"], "template_asymmetry": anchor["asymmetry"],
        "silhouette_d_mm": anchor["d_silhouette_px"] / scale,
        "fit_binning": anchor["binned"],
    }
    if config.px_per_mm is not None:
        mismatch = scale / config.px_per_mm - 1.0
        diagnostics["camera_px_per_mm"] = config.px_per_mm
        if abs(mismatch) > config.scale_tolerance:
            raise PhotoError(
                f"scale from the walls, {scale:.3f} px/mm for a {config.cell_width_mm} mm cell, "
                f"disagrees with camera.px_per_mm = {config.px_per_mm} by {100 * mismatch:+.2f}% "
                f"(tolerance {100 * config.scale_tolerance:g}%)")
    nn, _ = cKDTree(np.column_stack([x, y])).query(np.column_stack([x, y]), 2)
    d_apparent = float(np.median(nn[:, 1])) / scale
    diagnostics["bead_d_apparent_mm"] = d_apparent
    if abs(d_apparent / config.bead_d_mm - 1.0) > config.bead_size_tolerance:
        raise PhotoError(
            f"beads look {d_apparent:.3f} mm across (median neighbour distance) at the scale "
            f"of a {config.cell_width_mm} mm cell, expected {config.bead_d_mm} mm within "
            f"{100 * config.bead_size_tolerance:g}%: check cell.width_mm and beads.diameter_mm")

    x_mm = (x - cell.left_px) / scale
    y_mm = (cell.floor_px - y) / scale
    try:
        window = measurement_window(x_mm, y_mm, config.bead_d_mm, config.cell_width_mm,
                                    config.margin_mm)
    except ValueError as err:
        raise PhotoError(str(err)) from None
    phi = packing_fraction(x_mm, y_mm, config.bead_d_mm, window)
    clock["end"] = time.perf_counter()
    diagnostics["seconds"] = {
        "cell": clock["cell"] - clock["start"],
        "candidates": clock["candidates"] - clock["cell"],
        "refine": clock["refine"] - clock["candidates"],
        "total": clock["end"] - clock["start"],
    }
    return PhotoResult(status="ok", x_px=x, y_px=y, x_mm=x_mm, y_mm=y_mm, quality=quality,
                       px_per_mm=scale, window_mm=window, phi=phi, diagnostics=diagnostics)


def process_photo(path, config):
    """Read and process one photo; a photo that fails gives an error result.

    Parameters
    ----------
    path : path-like
        PNG, TIFF (8/16-bit) or JPEG.
    config : ProcessConfig

    Returns
    -------
    PhotoResult
        ``status == "error"`` with the reason in ``error`` when the photo
        is unreadable or gives no phi; never raises for a bad photo.
    """
    try:
        grey, bit_depth = load_photo(path)
        result = process_image(grey, config)
    except PhotoError as err:
        message = str(err)
        if str(path) not in message:
            message = f"{path}: {message}"
        return PhotoResult(status="error", error=message)
    result.diagnostics["bit_depth"] = bit_depth
    return result
