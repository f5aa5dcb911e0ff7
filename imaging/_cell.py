"""The cell in the photo: inner side walls, floor, and the optical blur.

A wall's inner face is a straight edge running the whole height of the photo,
so the horizontal gradient summed down every column is large and of one sign
there and nowhere else; the floor likewise for the vertical gradient summed
along rows. The summed edge profile gives the edge to a few hundredths of a
pixel (its centroid) and its width gives the blur.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

from ._load import PhotoError

__all__ = ["CellEdges", "find_cell", "refine_edges"]

# An edge is coherent when at least this fraction of its summed absolute
# gradient has one sign (a random texture gives ~0).
MIN_COHERENCE = 0.5
# Half-width of the window the edge centroid is taken over, [px]; covers a
# blur of up to ~2.5 px standard deviation.
EDGE_HALF_WIDTH = 7
# The cell's edges are the outermost coherent edges at least this fraction of
# the strongest in their search range. Beads lie inside the cell, so every
# edge they draw (a crystalline row's tops, a column of beads against a wall)
# lies inside it and may outshine the cell's own edge; outside there is only
# the frame, whose texture, dust and light fall-off change by a few percent
# of its level (under 1/10 of the cell edge's summed step).
OUTER_FRACTION = 0.25


@dataclass(frozen=True)
class CellEdges:
    """Inner edges of the cell in a photo.

    Attributes
    ----------
    left_px, right_px : float, [px]
        Columns of the inner faces of the left and right walls.
    floor_px : float, [px]
        Row of the floor's top face.
    blur_px : float, [px]
        Standard deviation of the optical blur, from the wall edges' width.
    coherence : float
        The weakest of the three edges' coherence (1 = perfectly straight
        and of one sign).
    frame_sign : int
        Sign of the left wall's edge (+1: the inside is brighter than the
        frame).
    """

    left_px: float
    right_px: float
    floor_px: float
    blur_px: float
    coherence: float
    frame_sign: int = 1

    def __post_init__(self):
        if not self.right_px > self.left_px:
            raise ValueError(f"right wall ({self.right_px}) must lie right of the left "
                             f"wall ({self.left_px})")

    def px_per_mm(self, cell_width_mm):
        """Scale from the known distance between the inner walls, [px/mm]."""
        return (self.right_px - self.left_px) / cell_width_mm


def _edge(profile, absolute, lo, hi, half_width=EDGE_HALF_WIDTH, sign=0, pick="strongest"):
    # A coherent edge of a summed gradient profile in [lo, hi), of the given
    # sign if not 0: the strongest (``pick="strongest"``), or the first or
    # last local peak of at least OUTER_FRACTION of the strongest ("first",
    # "last"). Returns its subpixel position (gradient samples sit half-way
    # between pixels), width, coherence and sign.
    coherence = np.abs(profile) / np.maximum(absolute, 1e-12)
    score = np.where(coherence >= MIN_COHERENCE, np.abs(profile), 0.0)
    if sign:
        score[np.sign(profile) != sign] = 0.0
    score[:lo] = 0.0
    score[hi:] = 0.0
    k = int(np.argmax(score))
    if score[k] <= 0.0:
        return None
    if pick != "strongest":
        inner = score[1:-1]
        peaks = np.nonzero((inner >= OUTER_FRACTION * score[k]) & (inner >= score[:-2])
                           & (inner >= score[2:]))[0] + 1
        # The strongest at the profile's very end is no inner peak: it stays
        # the edge when it is the only one.
        if peaks.size:
            k = int(peaks[0] if pick == "first" else peaks[-1])
    sign = np.sign(profile[k])
    a, b = max(0, k - half_width), min(profile.size, k + half_width + 1)
    w = np.clip(sign * profile[a:b], 0.0, None)
    pos = np.arange(a, b) + 0.5
    centre = float((w * pos).sum() / w.sum())
    # The difference of a blurred step is the blur kernel integrated over a
    # pixel: subtract the pixel's own variance (1/12).
    var = float((w * (pos - centre) ** 2).sum() / w.sum()) - 1.0 / 12.0
    return centre, float(np.sqrt(max(var, 0.0))), float(coherence[k]), int(sign)


def find_cell(grey):
    """Find the inner walls and the floor of the cell.

    Parameters
    ----------
    grey : (H, W) float32 ndarray
        The photo.

    Returns
    -------
    CellEdges

    Raises
    ------
    PhotoError
        If no straight wall or floor edge is visible.
    """
    h, w = grey.shape
    grey = np.ascontiguousarray(grey, dtype=np.float32)
    profile, absolute = _column_sums(grey)
    # The outermost edges, not the strongest: beads stacked against a wall
    # draw a frame -> bead edge of the other sign right beside it, as strong
    # as the wall's own where the bed is crystalline.
    left = _edge(profile, absolute, 0, int(0.45 * w), pick="first")
    right = _edge(profile, absolute, int(0.55 * w), w - 1, pick="last")
    if left is None or right is None:
        raise PhotoError("no cell walls found: expected a straight vertical edge in each "
                         "half of the photo (the inner faces of the side walls)")
    # Frame -> inside on the left is inside -> frame on the right: the right
    # wall's edge has the opposite sign, and so (looking down) has the floor.
    if right[3] == left[3]:
        raise PhotoError("no cell walls found: the outermost vertical edges in the two "
                         "halves of the photo have the same sign, so they are not the inner "
                         "faces of two walls of one frame")
    c0, c1 = int(np.ceil(left[0])) + 1, int(np.floor(right[0])) - 1
    # The lowest edge of the floor's sign, not the strongest: the tops of a
    # crystalline row of beads (gap -> bead, the floor's sign) make a
    # straight edge too, stronger than the floor's where the row below a
    # disordered layer faces more gap; the bottom row's own scalloped edge
    # just above the floor has the other sign (bead -> gap).
    floor = _edge(*_row_sums(grey, c0, c1), h // 2, h - 1, sign=-left[3], pick="last")
    if floor is None:
        raise PhotoError("no cell floor found: expected a straight horizontal edge in the "
                         "lower half of the photo between the walls")
    return CellEdges(left_px=left[0], right_px=right[0], floor_px=floor[0],
                     blur_px=0.5 * (left[1] + right[1]),
                     coherence=min(left[2], right[2], floor[2]), frame_sign=left[3])


@njit(cache=True)
def _column_sums(grey):
    # The difference between horizontal neighbours summed down each column,
    # and its absolute value: (W - 1,) each, in one pass over the photo.
    h, w = grey.shape
    total = np.zeros(w - 1)
    absolute = np.zeros(w - 1)
    for row in range(h):
        for col in range(w - 1):
            g = grey[row, col + 1] - grey[row, col]
            total[col] += g
            absolute[col] += abs(g)
    return total, absolute


@njit(cache=True, fastmath={"reassoc"})
def _row_sums(grey, c0, c1):
    # The difference between vertical neighbours summed along each row over
    # columns c0 .. c1 - 1, and its absolute value: (H - 1,) each. Summed in
    # any order (reassoc), so that a row's sum runs several columns at once:
    # in order, each addition waits for the one before. Over the two rows'
    # slices, which numba sees contiguous and vectorises (4x faster than
    # indexing the photo by row and column).
    h = grey.shape[0]
    total = np.zeros(h - 1)
    absolute = np.zeros(h - 1)
    for row in range(h - 1):
        t = 0.0
        a = 0.0
        upper, lower = grey[row, c0:c1], grey[row + 1, c0:c1]
        for col in range(upper.size):
            g = np.float64(lower[col] - upper[col])
            t += g
            a += abs(g)
        total[row] = t
        absolute[row] = a
    return total, absolute


def refine_edges(grey, cell, x_px, y_px, d_px):
    """Re-measure the walls and the floor where no bead comes near them.

    Beads touching a wall or the floor add their own edges next to it; the
    rows between wall-touching beads and above the bed show the wall alone,
    and the columns under the gaps between floor-touching beads the floor.

    Parameters
    ----------
    grey : (H, W) float32 ndarray
        The photo.
    cell : CellEdges
        The first estimate.
    x_px, y_px : (N,) float ndarray, [px]
        Bead centres found.
    d_px : float, [px]
        Bead diameter.

    Returns
    -------
    CellEdges
        The refined edges; an edge keeps its first estimate when fewer than
        20 rows or columns are clean or the new one is more than 2 px away.
    """
    h, w = grey.shape
    # Window the edge is read over: the blurred step out to 2.5 sigma.
    half = int(np.ceil(2.5 * cell.blur_px)) + 1
    r = 0.5 * d_px
    # A bead within `reach` of an edge puts its own gradient into the window.
    reach = half + 1.0
    rows = np.arange(h)
    walls = []
    for wall, lo, hi, sign in ((cell.left_px, 0, int(0.45 * w), cell.frame_sign),
                               (cell.right_px, int(0.55 * w), w - 1, -cell.frame_sign)):
        near = np.abs(x_px - wall) < r + reach
        blocked = np.zeros(h + 1, dtype=np.int64)
        np.add.at(blocked, np.clip(np.floor(y_px[near] - r - reach).astype(np.int64), 0, h), 1)
        np.add.at(blocked, np.clip(np.ceil(y_px[near] + r + reach).astype(np.int64) + 1, 0, h),
                  -1)
        clean = (np.cumsum(blocked[:h]) == 0) & (rows < cell.floor_px - r - reach)
        lo, hi, a, b = _search_window(wall, lo, hi, half, w)
        walls.append(_refined(grey[clean, a:b], a, wall, lo, hi, half, sign)
                     if clean.sum() >= 20 else None)
    cols = np.arange(w)
    clean = (cols > cell.left_px + reach) & (cols < cell.right_px - reach)
    for xb, yb in zip(x_px, y_px):
        lift = cell.floor_px - yb
        if lift - r > reach:
            continue
        u = cols[max(0, int(xb - r)):min(w, int(xb + r) + 2)]
        bottom = lift - np.sqrt(np.clip(r * r - (u - xb) ** 2, 0.0, None))
        clean[u[bottom < reach]] = False
    lo, hi, a, b = _search_window(cell.floor_px, h // 2, h - 1, half, h)
    floor = (_refined(grey[a:b, clean].T, a, cell.floor_px, lo, hi, half, -cell.frame_sign)
             if clean.sum() >= 20 else None)
    left, right = walls
    return CellEdges(
        left_px=cell.left_px if left is None else left[0],
        right_px=cell.right_px if right is None else right[0],
        floor_px=cell.floor_px if floor is None else floor[0],
        blur_px=cell.blur_px if left is None or right is None else 0.5 * (left[1] + right[1]),
        coherence=cell.coherence, frame_sign=cell.frame_sign)


def _search_window(previous, lo, hi, half, n):
    # An edge is searched near its previous estimate only: other coherent
    # edges (a crystalline row of beads) may be stronger on the clean lines
    # than elsewhere. Returns the gradient samples searched, [lo, hi), and
    # the pixels a .. b - 1 the search and the edge's own width read.
    lo = max(lo, int(previous) - half)
    hi = min(hi, int(previous) + half + 1)
    return lo, hi, max(0, lo - half - 1), min(n, hi + half + 2)


def _refined(strips, first, previous, lo, hi, half, sign):
    # The edge across ``strips`` (one line per row, its sample 0 the photo's
    # pixel ``first``), within [lo, hi) and 2 px of the previous estimate.
    g = np.diff(strips, axis=1)
    edge = _edge(g.sum(0, dtype=np.float64), np.abs(g).sum(0, dtype=np.float64), lo - first,
                 hi - first, half, sign)
    if edge is None or abs(edge[0] + first - previous) >= 2.0:
        return None
    return (edge[0] + first,) + edge[1:]
