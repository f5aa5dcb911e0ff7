"""The cell's frame in a photo of the whole rig.

A rig photo shows many straight edges: the walls' thickness and outer faces,
clamps, the frame, the table, reflections in the Plexiglass. Only the inner
faces are touched by the beads and bound the bed, so the beads find them:

1. the bead size from the photo's own texture (the autocorrelation of its
   gradient peaks at the distance between touching beads);
2. bead candidates over the whole photo, and the bed as the largest cluster
   of candidates a bead apart;
3. the lines through the centres of the beads lining each wall and the floor
   (the bed's extreme columns and lowest row), in any direction: the inner
   face lies half a bead outside each;
4. each face measured on the photo's edges within a fraction of a bead of
   that prediction, where no bead hides it, as a line in any direction; the
   lens's radial distortion from the faces' straightness when no camera
   model is given;
5. a homography photo -> cell (mm; x from the left inner face, y up from the
   floor) from the three lines, with equal scales across and along the cell
   at the photo's centre (the wall pair gives the perspective along the
   cell; a pinhole with square pixels the rest).
"""

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import cv2
import numpy as np
from numba import njit
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ._beads import (CANDIDATE_SIGMA, CRYSTAL_SEPARATION_D, THREEFOLD_MAX, find_candidates,
                     one_per_bead, pixel_noise, threefold)
from ._camera import distort_points, undistort_points
from ._load import PhotoError

__all__ = ["CellFrame", "Faces", "bead_diameters_px", "find_bed", "find_faces",
           "frame_from_faces", "lattice_aspect", "rectify"]

# Bead diameters the autocorrelation searches, [px]: 8 px is the detector's
# floor; 160 px is beyond any rig's bead (20-100 px per bead in practice).
MIN_D_PX, MAX_D_PX = 8.0, 160.0
# Largest distance of two candidates counted as neighbours in the bed, [d]:
# touching beads sit 0.99-1.01 d apart in projection; 1.25 d leaves room
# for the candidates' ~0.05 d error and loose beads.
LINK_D = 1.25
# Largest distance of a spot from two beads of the bed for it to count as a
# bead touching them, [d]: touching beads 0.99-1.01 d apart, the candidates'
# error ~0.05 d.
RIM_LINK_D = 1.1
# Least part of the bed, as a fraction of its beads, that the faint spots
# below it must add to be taken (`_grown_down`): a crystal the strength cut
# left out is half the bed (seeds 31 and 37 of the back-lit crystals at 48 px
# per bead), the floor bar's reflections a few spots (9 to a bed of 253 in a
# 12 mm ring-lit cell, the floor then found a bead low).
GROWN_PART = 0.1
# A face is searched this far (in d) outward of its prediction from the
# beads lining it, and 0.1 d inward (their centres are off by ~0.05 d at the
# candidate stage; a bead nearer than half a bead to the face would be
# inside it): the next straight edges of a rig (a reflection inside a 4 mm
# wall, its outer face) lie 1 mm and more away.
FACE_SEARCH_D = 0.2


@dataclass(frozen=True)
class CellFrame:
    """Where the cell lies in a photo.

    Attributes
    ----------
    homography : (3, 3) ndarray
        Cell mm -> undistorted photo px (homogeneous).
    k1 : float
        Radial distortion at the half-diagonal (barrel < 0), applied about
        ``centre_px``; 0 when the photo's points are already undistorted.
    centre_px : tuple of 2 float, [px]
        Centre of the distortion (the photo's centre).
    half_diagonal_px : float, [px]
    px_per_mm : float, [px/mm]
        Scale along the floor.
    blur_px : float, [px]
        Optical blur (sd) from the faces' edge width.
    scale_rel_err : float
        One-sigma relative uncertainty of the scale from the faces' fits.
    face_err_mm : dict
        One-sigma uncertainty of each face's position, [mm].
    diagnostics : dict
        Per face: clean samples used, rms of the edge points about the
        line, contrast; the fitted k1 and its one-sigma uncertainty
        ``k1_sigma``; JSON-ready.
    camera : acquisition.CameraModel or None
        The calibrated lens (`imaging._camera`): used instead of ``k1``
        between the photo and the homography's undistorted px.
    """

    homography: np.ndarray
    k1: float
    centre_px: tuple
    half_diagonal_px: float
    px_per_mm: float
    blur_px: float
    scale_rel_err: float
    face_err_mm: dict
    diagnostics: dict = field(default_factory=dict)
    camera: object = None

    def to_photo(self, x_mm, y_mm):
        """Cell mm -> photo px (distorted, as the photo shows it)."""
        u, v = _apply(self.homography, x_mm, y_mm)
        if self.camera is not None:
            return distort_points(self.camera, u, v)
        return distort(u, v, self.k1, self.centre_px, self.half_diagonal_px)

    def to_cell(self, x_px, y_px):
        """Photo px -> cell mm."""
        if self.camera is not None:
            u, v = undistort_points(self.camera, x_px, y_px)
        else:
            u, v = undistort(x_px, y_px, self.k1, self.centre_px, self.half_diagonal_px)
        return _apply(np.linalg.inv(self.homography), u, v)


def _apply(h, x, y):
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    w = h[2, 0] * x + h[2, 1] * y + h[2, 2]
    return (h[0, 0] * x + h[0, 1] * y + h[0, 2]) / w, (h[1, 0] * x + h[1, 1] * y + h[1, 2]) / w


def distort(u, v, k1, centre, half):
    """Radial distortion r -> r (1 + k1 (r / half)^2) about ``centre``, [px]."""
    du, dv = np.asarray(u, dtype=float) - centre[0], np.asarray(v, dtype=float) - centre[1]
    g = 1.0 + k1 * (du * du + dv * dv) / (half * half)
    return centre[0] + du * g, centre[1] + dv * g


def undistort(x, y, k1, centre, half):
    """The inverse of `distort` (fixed point; |k1| <= 0.1 converges in 12 steps to 1e-6 px)."""
    dx, dy = np.asarray(x, dtype=float) - centre[0], np.asarray(y, dtype=float) - centre[1]
    if k1 == 0.0:
        return centre[0] + dx, centre[1] + dy
    pu, pv = dx, dy
    for _ in range(12):
        g = 1.0 + k1 * (pu * pu + pv * pv) / (half * half)
        pu, pv = dx / g, dy / g
    return centre[0] + pu, centre[1] + pv


# Trial bead sizes are this ratio apart: the true size lies within 15% of one,
# where the ring filter still peaks on the beads and their neighbours sit
# within TRIAL_MATCH of it.
TRIAL_RATIO = 1.3
TRIAL_MATCH = 0.2
# Each trial size is scored on TILES x TILES tiles of TILE_D trial sizes a
# side, spread over the photo's central half, where they cover less of it:
# the score is the fraction of the area its beads explain, whatever the
# area, and the small trials, filtered at the photo's full resolution,
# cost 10-100 times less than over the whole central half.
TILE_D = 12.0
TILES = 2
# Trial sizes are filtered on copies of this many px per bead or more: enough
# to rank them and find the beads' spacing to ~1%, and up to four times
# cheaper than the 12 px the detection itself uses.
TRIAL_PX_PER_BEAD = 8


def _trial_boxes(w, h, d):
    # The regions a trial size d [px] is scored on, (left, right, top, bottom)
    # [px]: the photo's central half, or TILES x TILES tiles within it.
    left, right, top, bottom = 0.25 * w, 0.75 * w, 0.25 * h, 0.75 * h
    side = TILE_D * d
    if TILES * side >= min(right - left, bottom - top):
        return [(left, right, top, bottom)]
    boxes = []
    for i in range(TILES):
        for j in range(TILES):
            cx = left + (i + 0.5) * (right - left) / TILES
            cy = top + (j + 0.5) * (bottom - top) / TILES
            boxes.append((cx - 0.5 * side, cx + 0.5 * side, cy - 0.5 * side, cy + 0.5 * side))
    return boxes


def bead_diameters_px(grey):
    """Likely bead diameters from the photo itself, [px], best first.

    Bead candidates are sought in the photo's central part at trial sizes
    from MIN_D_PX to MAX_D_PX, TRIAL_RATIO apart (on tiles of the central
    half a few dozen trial sizes across, `TILE_D`). A candidate counts when
    its nearest neighbour lies within TRIAL_MATCH of the trial size and its
    fourth within 1.3 times it (in a bed, beads touch several others), and
    the trials are ranked by the fraction of the area their consistent
    candidates explain (the sum of their ring strength x size^2 over the
    area searched). Each gives the median
    neighbour distance of its consistent candidates: good to a few percent
    (`find_bed` refines it). The ranking alone can be fooled: under back
    light a crystal's bright interstices and the beads' bright centres form
    a lattice d / sqrt(3) apart that outscores the beads; the cell's width
    in beads tells them apart (`find_faces`).
    """
    h, w = grey.shape
    ranked = []
    n = int(math.log(MAX_D_PX / MIN_D_PX) / math.log(TRIAL_RATIO)) + 1
    for d in MIN_D_PX * TRIAL_RATIO ** np.arange(n):
        if d > 0.25 * min(h, w):
            break
        found, area = [], 0.0
        for box in _trial_boxes(w, h, d):
            x, y, strength, significance, _ = find_candidates(grey, d, box,
                                                              px_per_bead=TRIAL_PX_PER_BEAD)
            clear = significance > CANDIDATE_SIGMA
            found.append(np.column_stack([x[clear], y[clear], strength[clear]]))
            area += (box[1] - box[0]) * (box[3] - box[2])
        found = np.concatenate(found)
        if len(found) < 10:
            continue
        pts, strength = found[:, :2], found[:, 2]
        nn, _ = cKDTree(pts).query(pts, 5)
        # Beads in a bed touch several others: a fourth neighbour within
        # 1.3 d (6 at d in a crystal, 4-5 within 1.2 d in a random dense
        # packing); the interstices of a crystal form a honeycomb d / sqrt(3)
        # apart with only three.
        consistent = (np.abs(nn[:, 1] / d - 1.0) < TRIAL_MATCH) & (nn[:, 4] < 1.3 * d)
        if consistent.sum() >= 10:
            ranked.append((strength[consistent].sum() * d ** 2 / area,
                           float(np.median(nn[consistent, 1]))))
    return [d for _, d in sorted(ranked, reverse=True)]


def pieces(pairs, n):
    """The connected piece each of ``n`` points belongs to, ``(n,)`` int labels, when
    the ``(M, 2)`` index ``pairs`` link them."""
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


class Bed(NamedTuple):
    """The bed's bead candidates in a photo (`find_bed`).

    Attributes
    ----------
    x, y : (N,) float ndarray, [px]
        Candidate centres of the bed's beads (to ~0.05 d).
    polarity : int
        +1 for dark beads, -1 for bright.
    grown : (N,) bool ndarray
        Those taken in growing the bed down (`_grown_down`): beads fainter
        than the bed's, whose ring peaks their interstices may outrank.
    d_px : float, [px]
        The median distance between neighbouring candidates.
    """

    x: np.ndarray
    y: np.ndarray
    polarity: int
    grown: np.ndarray
    d_px: float


def find_bed(grey, d_px):
    """The bed: bead candidates over the whole photo, in their largest cluster.

    Parameters
    ----------
    grey : (H, W) float32 ndarray
    d_px : float, [px]
        Bead diameter to within ~10%.

    Returns
    -------
    Bed
    """
    h, w = grey.shape
    # The beads' contrast is judged in the photo's central part, where the
    # bed is: over the whole photo a table's or frame's texture may outvote
    # them. Searched closer than one per bead, for a crystal's beads beside
    # their interstices (`_grown_down`); the bed itself from one per bead.
    judge = (0.25 * w, 0.75 * w, 0.25 * h, 0.75 * h)
    x, y, strength, significance, polarity = find_candidates(
        grey, d_px, (0.0, w - 1.0, 0.0, h - 1.0), judge=judge,
        separation_d=CRYSTAL_SEPARATION_D)
    clear = significance > CANDIDATE_SIGMA
    # A bead's mirror image in a wall's or the floor bar's face rings as
    # coherently as the bead when the photo's noise is low (coherence does
    # not weigh contrast): ring-lit 12 mm cells at half the rig renderer's
    # shot noise had 26 such spots join the bed, 13 beads wide. Its contrast
    # is a few percent of the bead's (Plexiglass reflects 4% of the light at
    # normal incidence): 6-11% on those photos, where the beads' lay at
    # 0.66-1.2 of the median clear spot's. Such spots are left out after the
    # clear spots' coherence has set the bar below (they are counted in it,
    # as the photos it was set on had them).
    seen = np.ones(x.size, dtype=bool)
    if clear.any():
        cx, cy = x[clear], y[clear]
        contrast = _spot_contrast(grey, cx, cy, d_px)
        central = (cx >= judge[0]) & (cx <= judge[1]) & (cy >= judge[2]) & (cy <= judge[3])
        typical = float(np.median(contrast[central] if central.any() else contrast))
        seen[clear] = contrast >= SPOT_CONTRAST_MIN * typical
    if polarity > 0:
        # Dark beads before their interstices, whatever their strength
        # (`threefold`): one per bead is then the bead.
        interstice = threefold(grey, x, y, d_px, pixel_noise(grey)) > THREEFOLD_MAX
        order = np.argsort(interstice, kind="stable")
        x, y, strength, clear, seen = (v[order] for v in (x, y, strength, clear, seen))
    spots_x, spots_y = x[clear & seen], y[clear & seen]
    one = one_per_bead(x, y, d_px)
    x, y, strength, clear, seen = x[one], y[one], strength[one], clear[one], seen[one]
    # Spots that ring like a bead but less coherently (a bead's shadow or
    # reflection on the floor bar, the gaps under the bottom row): on the
    # rig renderer's photos beads score >= 0.54-0.61 (5th percentile) and
    # such spots 0.41-0.44 (median); the typical bead is the upper quartile
    # of all clear spots.
    if clear.any():
        clear &= strength >= 0.8 * np.percentile(strength[clear], 75)
    clear &= seen
    x, y, strength = x[clear], y[clear], strength[clear]
    if x.size < 10:
        raise PhotoError(f"no bead bed found: {x.size} clear bead-like spots of {d_px:.1f} px")
    pairs = cKDTree(np.column_stack([x, y])).query_pairs(LINK_D * d_px, output_type="ndarray")
    dist = np.hypot(x[pairs[:, 0]] - x[pairs[:, 1]], y[pairs[:, 0]] - y[pairs[:, 1]])
    # Touching beads sit 0.99-1.01 d apart in projection: spots closer to a
    # bead than 0.85 d (a gap under the bottom row, a bead's own highlight)
    # are not its neighbours.
    apart = dist > (2 - LINK_D) * d_px
    pairs, dist = pairs[apart], dist[apart]
    # The 3-core of the neighbour graph: a bead in a bed touches three or
    # more (two below, one beside at least); specks, bolt heads and chains of
    # spots along a reflection do not.
    good = np.ones(x.size, dtype=bool)
    while True:
        live = pairs[good[pairs[:, 0]] & good[pairs[:, 1]]]
        degree = np.bincount(live.ravel(), minlength=x.size)
        weak = good & (degree < 3)
        if not weak.any():
            break
        good &= ~weak
    if not good.any():
        raise PhotoError(f"no bead bed found: none of {x.size} bead-like spots of {d_px:.1f} px "
                         "touches three others")
    # The graph has no faces, which stand for a neighbour: a bead against a
    # wall touching two beads of the bed (its others in the wall's column
    # more than a bead apart) is peeled off with its column, the one the
    # wall's line is read from (a back-lit rig photo's right wall, at the
    # true bead size). Spots touching two beads of the core, each within
    # RIM_LINK_D, are the bed's too; a glint in a wall 1.2 d from two beads
    # beside it is not.
    _, outer = _rim_links(good, pairs, dist < RIM_LINK_D * d_px)
    good |= np.bincount(outer, minlength=x.size) >= 2
    # A row of beads resting on the floor in square stacking touches the bed
    # with one bead each and its own row with two: three in all, and the
    # peeling unravels it from its ends (a 12 mm crystalline bed's bottom row
    # lost, its floor found a bead high and the bed a bead low). Peeled spots
    # below a bead of the core that touches them are the bed's when they
    # touch two of the bed or of each other and ring as clearly as its beads
    # do (the reflections on the floor bar ring less, 0.41-0.44 against
    # >= 0.54). Only below: a top bead let in beside the core raised the
    # bed's top, and two glare spots over the free surface were taken for
    # beads.
    inner, outer = _rim_links(good, pairs, dist < RIM_LINK_D * d_px)
    held = outer[y[outer] - y[inner] > 0.5 * d_px]
    chain = ((np.bincount(held, minlength=x.size) >= 1) & ~good
             & (strength >= np.percentile(strength[good], 25)))
    linked = good | chain
    degree = np.bincount(pairs[linked[pairs[:, 0]] & linked[pairs[:, 1]]].ravel(),
                         minlength=x.size)
    good |= chain & (degree >= 2)
    pairs = pairs[good[pairs[:, 0]] & good[pairs[:, 1]]]
    label = pieces(pairs, x.size)
    label[~good] = -1
    counts = np.bincount(label[good])
    bed = label == np.argmax(counts)
    core = int(bed.sum())
    x, y = _grown_down(x[bed], y[bed], spots_x, spots_y, d_px)
    if x.size < 10:
        raise PhotoError(f"no bead bed found: the largest cluster of bead-like spots of "
                         f"{d_px:.1f} px holds {x.size}")
    nn, _ = cKDTree(np.column_stack([x, y])).query(np.column_stack([x, y]), 2)
    return Bed(x, y, polarity, np.arange(x.size) >= core, float(np.median(nn[:, 1])))


# The least contrast of a bed's spot, in the median contrast of the clear
# spots in the photo's central half: a bead's mirror image has a few
# percent of it, a bead three times dimmer than the median (its albedo, the
# light's unevenness) still a third.
SPOT_CONTRAST_MIN = 0.3


def _spot_contrast(grey, x, y, d_px):
    # The grey's sd over a square about each spot (x, y) [px], as large as
    # a disc of 0.4 d (0.35 d from the spot to each side): a bead's shading,
    # its highlight or its transmitted spot, within its silhouette, clear of
    # a wall's face beside a mirror image 0.4 d into it. Read on a grid of
    # px ~d / 16 apart (100-400 px a square: its sd to a few percent, where
    # a mirror image and a bead differ tenfold), from integral images of
    # the grey and its square, four look-ups a spot: reading each disc's
    # pixels took 12-23 ms a bed search at 26 px per bead, as long as the
    # candidates' own search.
    step = max(1, int(d_px // 16))
    grid = np.ascontiguousarray(grey[::step, ::step])
    half = max(1, int(round(0.354 * d_px / step)))
    h, w = grid.shape
    sums, squares = cv2.integral2(grid, sdepth=cv2.CV_64F, sqdepth=cv2.CV_64F)
    rows, cols = np.rint(y / step).astype(int), np.rint(x / step).astype(int)
    r0, r1 = np.clip(rows - half, 0, h), np.clip(rows + half + 1, 0, h)
    c0, c1 = np.clip(cols - half, 0, w), np.clip(cols + half + 1, 0, w)
    n = np.maximum((r1 - r0) * (c1 - c0), 1)

    def box(table):
        return table[r1, c1] - table[r0, c1] - table[r1, c0] + table[r0, c0]

    mean = box(sums) / n
    return np.sqrt(np.maximum(box(squares) / n - mean * mean, 0.0))


def _grown_down(x, y, spots_x, spots_y, d_px):
    # The bed (x, y) [px] grown down through the clear spots (spots_x,
    # spots_y) that touch two of its beads, one of them above, and lie no
    # nearer to any than beads can, row by row. Under back light a crystal's
    # beads ring as faintly as the spots the strength cut drops (median 0.43
    # against the disordered bed's 0.58, seed 31 of the back-lit crystals at
    # 48 px per bead), while the interstices between three of them ring as
    # strongly as beads: a crystal under a disordered bed was left out whole,
    # the floor found a crystal's height up. An interstice lies 0.58 d from
    # three beads, and a bead's mirror image in the floor bar touches one:
    # neither is taken. A few spots taken are kept out (`GROWN_PART`): a ring
    # lamp's reflections in the floor bar between the bottom row's beads
    # touch two.
    grown_x, grown_y = x, y
    spots = np.column_stack([spots_x, spots_y])
    free = np.ones(spots_x.size, dtype=bool)
    while free.any():
        tree = cKDTree(np.column_stack([grown_x, grown_y]))
        nearest, _ = tree.query(spots[free])
        # Spots of the bed itself and its interstices are no bead's; those
        # further than RIM_LINK_D from it touch none of its beads yet.
        index = np.flatnonzero(free)
        free[index[nearest <= (2 - LINK_D) * d_px]] = False
        candidates = index[(nearest > (2 - LINK_D) * d_px) & (nearest <= RIM_LINK_D * d_px)]
        new = [i for i, near in zip(candidates, tree.query_ball_point(spots[candidates],
                                                                      RIM_LINK_D * d_px))
               if len(near) >= 2 and np.any(grown_y[near] < spots_y[i] - 0.5 * d_px)]
        if not new:
            break
        new = np.asarray(new)
        # Two taken in one round no nearer than beads can be: the first kept.
        keep = np.ones(new.size, dtype=bool)
        for a, b in cKDTree(spots[new]).query_pairs((2 - LINK_D) * d_px):
            keep[max(a, b)] = False
        free[new] = False
        grown_x = np.concatenate([grown_x, spots_x[new[keep]]])
        grown_y = np.concatenate([grown_y, spots_y[new[keep]]])
    if grown_x.size - x.size < GROWN_PART * x.size:
        return x, y
    return grown_x, grown_y


def _rim_links(good, pairs, close):
    # The `close` pairs that join a spot of `good` to one outside it:
    # (inside, outside) index arrays, one entry per pair.
    rim = (good[pairs[:, 0]] != good[pairs[:, 1]]) & close
    first_in = good[pairs[rim, 0]]
    return (np.where(first_in, pairs[rim, 0], pairs[rim, 1]),
            np.where(first_in, pairs[rim, 1], pairs[rim, 0]))


def _envelope(along, across, d_px, side, slope=None, strict=True):
    # The line across = a + b * along through the bed's extreme beads on one
    # side (side -1: least `across`, +1: greatest), one per band a bead wide
    # along the face; bands where no bead touches the face lie inside and
    # are dropped. Returns (slope, intercept, count, along, across of the
    # beads on the line): np.polyval's order first. Not `strict`, the line
    # most extremes lie on with up to one in three beyond it (for a caller
    # that checks the lines against the cell's width).
    band = np.floor((along - along.min()) / d_px).astype(int)
    order = np.lexsort((side * -across, band))
    first = np.r_[True, band[order][1:] != band[order][:-1]]
    t, s = along[order][first], across[order][first]
    if t.size < 6:
        return None
    # Candidate lines through pairs of band extremes at least a quarter of
    # the face apart; a bead within 0.1 d of one touches it.
    if slope is None:
        span = t.max() - t.min()
        i, j = np.triu_indices(t.size, 1)
        far = (t[j] - t[i]) > 0.25 * span
        i, j = i[far], j[far]
        if i.size > 3000:
            pick = np.random.default_rng(0).choice(i.size, 3000, replace=False)
            i, j = i[pick], j[pick]
        slope = (s[j] - s[i]) / np.maximum(t[j] - t[i], 1e-9)
        # Walls and floor run within 10 degrees of the photo's axes.
        slope_ok = np.abs(slope) < 0.18
        i, slope = i[slope_ok], slope[slope_ok]
    else:
        # The slope given (from the other wall): one line through each extreme.
        i = np.arange(t.size)
        slope = np.full(t.size, float(slope))
    if i.size == 0:
        return None
    res = side * (s[None, :] - (s[i, None] + slope[:, None] * (t[None, :] - t[i, None])))
    inliers = np.abs(res) < 0.1 * d_px
    # A face bounds the bed: no more than one extreme bead beyond it (a
    # crystal's row may stand off a wall, the beads touching it lie further
    # out). Among such lines, the one most extremes lie on. Where none is,
    # one in four beyond: glints in a back-lit wall a bead outside its face
    # (two or three, linked to the bed through the beads against it) hid
    # the wall of 3 of 8 back-lit 12 mm cells, and the reflections of three
    # of a ring-lit bed's twelve bottom beads in the floor bar its floor.
    # A line with more than one beyond it must hold a third of the extremes
    # (9-13 of 20-22 on those photos; a ring-lit bed of its gaps gave lines
    # of 4-5 of 28-30, and a cell that was not there).
    beyond = (res > 0.15 * d_px).sum(1)
    # (extremes allowed beyond, extremes the line must hold), in turn.
    held = max(4, t.size / 3)
    rules = ((1, 4), (t.size // 4, held)) if strict else ((t.size // 3, held),)
    for allowed, needed in rules:
        score = np.where(beyond <= allowed, inliers.sum(1), 0)
        best = int(np.argmax(score))
        if score[best] >= needed:
            break
    else:
        return None
    keep = inliers[best]
    if np.ptp(t[keep]) < 0.25 * np.ptp(t) or keep.sum() < 6:
        # Too few or too close together for a slope of their own.
        return (slope[best], float(np.mean(s[keep] - slope[best] * t[keep])), int(keep.sum()),
                t[keep], s[keep])
    coef = np.polyfit(t[keep], s[keep], 1)
    return coef[0], coef[1], int(keep.sum()), t[keep], s[keep]


def _sample_face(grey, line, t_lo, t_hi, inward, bed, r_px, blur, step=1.5,
                 reach_d=(FACE_SEARCH_D, 0.1), polarity=None):
    # Edge points of one face near the predicted line. `line` is (p0, e):
    # a point and the unit vector along it; `inward` the unit normal into
    # the cell; `bed` a cKDTree of the bed's candidates [px]. Returns the
    # points (x, y), the per-point contrast sign, and
    # the mean profile's blur. With the beads' `polarity` (+1 dark, -1
    # bright), profiles with a bead across them beyond their edge are left
    # out (`_bead_across`): for a line placed to a px, whose edges then lie
    # well inside the profiles.
    p0, e = line
    t = np.arange(t_lo, t_hi, step)
    pts = p0[None, :] + t[:, None] * e[None, :]
    half = max(3.0, 2.5 * blur + 1.0)
    # Clean: the profile's inner end is clear of every bead (with the
    # candidates' error of ~0.05 d).
    inner = pts + (half + 1.0) * inward[None, :]
    dist, _ = bed.query(inner)
    clean = dist > r_px * 1.12 + 1.0
    h, w = grey.shape
    clean &= (pts[:, 0] > 4) & (pts[:, 0] < w - 5) & (pts[:, 1] > 4) & (pts[:, 1] < h - 5)
    if clean.sum() < 20:
        return None
    pts = pts[clean]
    # Searched reach_d[0] outward (into the wall) and reach_d[1] inward, in d.
    out_px, in_px = reach_d[0] * 2 * r_px, reach_d[1] * 2 * r_px
    s = np.arange(-out_px - half, in_px + half + 1.0, 0.5)
    prof = _profiles(grey, pts, s, inward)
    g = np.diff(prof, axis=1)
    sg = 0.5 * (s[1:] + s[:-1])
    search = (sg >= -out_px) & (sg <= in_px)
    mean, k, sign, peak = _edge_peaks(g, sg, search)
    if polarity is not None:
        # The level beyond each profile's own edge: a lens bows a face by a
        # few px about the line the profiles are laid across.
        beyond = s[None, :] >= peak[:, None] + half + 0.5
        level = (prof * beyond).sum(1) / np.maximum(beyond.sum(1), 1)
        unseen = _bead_across(level, (pts - p0[None, :]) @ e, polarity) & beyond.any(1)
        if (~unseen).sum() < 20:
            return None
        pts, g = pts[~unseen], g[~unseen]
        mean, k, sign, peak = _edge_peaks(g, sg, search)
    # The mean edge's width gives the blur (the gradient of a blurred step;
    # 0.5 px samples).
    win = np.abs(sg - sg[k]) <= half
    wm = np.clip(sign * mean * win, 0.0, None)
    centre = (wm * sg).sum() / wm.sum()
    blur_fit = math.sqrt(max((wm * (sg - centre) ** 2).sum() / wm.sum() - 1 / 12.0, 0.0))
    # Per point: its strongest edge of that sign in the search; the face is
    # the curve most of them lie along (offset quadratic along the
    # prediction: a lens bows a straight face by up to a few px, fitted with
    # trimming at 3 robust sigmas: a bead's edge seen in a gap, a glint, lie
    # off it), and each point's centroid of its own signed gradient within
    # the edge's width about that curve, then about that centroid (a window
    # off the edge cuts its profile on one side and pulls the centroid
    # toward the window's centre: about a line, a barrel lens's bow came out
    # 20% short).
    t_pts = (pts - p0[None, :]) @ e
    keep = np.ones(peak.size, dtype=bool)
    for _ in range(4):
        coef = np.polyfit(t_pts[keep], peak[keep], 2)
        res = peak - np.polyval(coef, t_pts)
        sigma = 1.4826 * float(np.median(np.abs(res[keep])))
        keep = np.abs(res) <= max(3.0 * sigma, 1.0)
    off = np.polyval(coef, t_pts)
    for _ in range(2):
        wp = np.clip(sign * g * (np.abs(sg[None, :] - off[:, None]) <= half), 0.0, None)
        total = wp.sum(1)
        off = (wp * sg[None, :]).sum(1) / np.maximum(total, 1e-12)
    ok = keep & (total > 0.25 * np.median(total))
    edge = pts[ok] + off[ok, None] * inward[None, :]
    contrast = float(sign * mean[win].sum())
    return edge, contrast, blur_fit


@njit(cache=True)
def _profiles(grey, pts, s, inward):
    # The photo along the normal through each point: grey at pts[i] + s[j]
    # inward, bilinear, the edge's value beyond the photo's; in float32 as
    # grey is. scipy's map_coordinates (order 1, mode "nearest") to the bit,
    # without the (n, m, 2) coordinates it is handed.
    h, w = grey.shape
    out = np.empty((pts.shape[0], s.size), dtype=np.float32)
    for i in range(pts.shape[0]):
        for j in range(s.size):
            cy = min(max(pts[i, 1] + s[j] * inward[1], 0.0), h - 1.0)
            cx = min(max(pts[i, 0] + s[j] * inward[0], 0.0), w - 1.0)
            y0, x0 = int(math.floor(cy)), int(math.floor(cx))
            ty, tx = cy - y0, cx - x0
            y1, x1 = min(y0 + 1, h - 1), min(x0 + 1, w - 1)
            v = grey[y0, x0] * (1.0 - ty) * (1.0 - tx)
            v += grey[y0, x1] * (1.0 - ty) * tx
            v += grey[y1, x0] * ty * (1.0 - tx)
            v += grey[y1, x1] * ty * tx
            out[i, j] = v
    return out


def _edge_peaks(g, sg, search):
    # Of profiles' gradients `g` at `sg` [px]: their mean, the index of its
    # strongest edge within `search` and that edge's sign, and each
    # profile's strongest edge of that sign there [px].
    mean = g.mean(0)
    k = int(np.argmax(np.where(search, np.abs(mean), 0.0)))
    sign = np.sign(mean[k])
    return mean, k, sign, sg[np.argmax(np.where(search[None, :], sign * g, -np.inf), axis=1)]


# The finest noise of the plate's level beside a face, [grey]: 8 bits'
# quantisation (1/255, sd 1.1e-3), a few samples averaged.
PLATE_LEVEL_FLOOR = 1e-3


def _bead_across(level, t, polarity, sigmas=5.0):
    # Which profiles have a bead across them inside the cell, from their
    # level beyond the face's edge (`level`, at `t` along the face;
    # `polarity` +1 for dark beads, -1 for bright): there the plate is one
    # level, varying slowly along the face with the light, and a bead's
    # limb across a profile takes it toward the beads' side. The candidates
    # that decide which profiles are clean miss beads at the walls (a column
    # of them leaning on a 12 mm cell's wall, its bottom corner): beside
    # them the edge points lie up to a px outward. The plate's level, a
    # line along the face, is fitted first to the half of the levels away
    # from the beads' side (beads may be most of the rest), then to those
    # within 3 of its sigmas; a quadratic, fitted where the plate shows
    # (often above the bed alone), strayed from it below. Only the beads'
    # side is told: the other holds the beads' shadows on the plate and a
    # back light's glints, beside which a face's edge is found as well as
    # anywhere.
    z = -polarity * level
    keep = z <= np.median(z)
    for _ in range(4):
        coef = np.polyfit(t[keep], z[keep], 1)
        res = z - np.polyval(coef, t)
        sigma = max(1.4826 * float(np.median(np.abs(res[keep]))), PLATE_LEVEL_FLOOR)
        keep = np.abs(res) <= 3.0 * sigma
    return res > sigmas * sigma


def _fit_line(x, y, iters=3):
    # Total least squares line n . p = c, trimmed; returns (n, c, rms of
    # the points kept, kept).
    keep = np.ones(x.size, dtype=bool)
    for _ in range(iters):
        mx, my = x[keep].mean(), y[keep].mean()
        cov = np.cov(np.vstack([x[keep] - mx, y[keep] - my]))
        vals, vecs = np.linalg.eigh(cov)
        n = vecs[:, 0]
        c = n[0] * mx + n[1] * my
        res = n[0] * x + n[1] * y - c
        rms = float(np.sqrt(np.mean(res[keep] ** 2)))
        # Trimmed at 3 robust sigmas (the median absolute residual's), so a
        # run of points on another edge does not widen the cut.
        sigma = 1.4826 * float(np.median(np.abs(res[keep])))
        keep = np.abs(res) <= max(3.0 * sigma, 0.05)
    return n, c, rms, keep


# The error of a wall's place from its edge points, [px], whatever their
# number: on 14 of the rig renderer's photos (28 mm cells at 26 and 48 px
# per bead, 12 mm front-lit cells at 24) the walls came out 0.081 px rms
# too far or too near apart, 0.057 px a wall (a bead's shadow on the wall
# beside it; the noise the edge's centroid rectifies toward the brighter
# side), where the points' scatter gave 0.006-0.015 px. A back-lit 12 mm
# cell was ok with phi 9e-4 off (its scale 3.6e-4 short) on the scatter
# alone.
WALL_EDGE_ERR_PX = 0.057

# The edge points along a face are 1.5 px apart and their errors correlate
# over the edge profile's width and the plate's texture: the least-squares
# sigma of k1 from them as if independent is scaled up by this (on the rig
# benchmark the fitted k1 lies within 1e-4 to 5e-4 of the truth, 1-3 such
# sigmas).
K1_SIGMA_INFLATION = 3.0


def _fit_k1(faces, centre, half):
    # The radial distortion that makes the faces straightest (|k1| <= 0.1:
    # any lens a rig uses), and its one-sigma uncertainty. Over fixed point
    # sets the residuals about each face's line are nearly linear in k1 and
    # their sum of squares a parabola: three sums give its minimum, about
    # which the points are trimmed again and the parabola taken narrower.
    # Returns (k1, sigma, sum of squares at k1, at 0).
    def ssr(kept, k):
        # About each face's total least squares line, the sum of squares is
        # the smaller eigenvalue of the points' scatter matrix; written as
        # det / larger, it keeps its digits when the face is long and thin.
        total = 0.0
        for pts in kept:
            u, v = undistort(pts[:, 0], pts[:, 1], k, centre, half)
            du, dv = u - u.mean(), v - v.mean()
            a, b, c = du @ du, du @ dv, dv @ dv
            total += (a * c - b * b) / (0.5 * (a + c) + math.hypot(0.5 * (a - c), b))
        return total

    k1, sigma = 0.0, float("inf")
    for span in (0.02, 0.004, 0.001):
        kept = []
        for pts in faces:
            u, v = undistort(pts[:, 0], pts[:, 1], k1, centre, half)
            kept.append(pts[_fit_line(u, v, iters=2)[3]])
        lo, mid, hi = (ssr(kept, k1 + dk) for dk in (-span, 0.0, span))
        curvature = (lo + hi - 2.0 * mid) / span ** 2
        if not curvature > 0:
            break
        k1 = float(np.clip(k1 + 0.5 * span * (lo - hi) / (lo + hi - 2.0 * mid), -0.1, 0.1))
        n = sum(len(pts) for pts in kept)
        sigma = (K1_SIGMA_INFLATION * math.sqrt(2.0 * mid / max(n - 4, 1) / curvature)
                 if n > 4 else float("inf"))
    return k1, sigma, ssr(kept, k1), ssr(kept, 0.0)


def _walls(x, y, d_px, strict=True):
    # The lines through the beads lining the left and right walls (None
    # where there is none). The walls run nearly parallel (a keystone tilts
    # them by well under a degree): the wall more beads touch gives both
    # their slope. The faces' own edges then give each line its exact
    # direction.
    left = _envelope(y, x, d_px, -1, strict=strict)
    right = _envelope(y, x, d_px, +1, strict=strict)
    if left is not None and right is not None:
        if left[2] >= right[2]:
            right = _envelope(y, x, d_px, +1, slope=left[0], strict=strict)
        else:
            left = _envelope(y, x, d_px, -1, slope=right[0], strict=strict)
    return left, right


def _width(left, right, y, d_px):
    # The bed's width in beads between the walls' lines, at its middle.
    ym = np.median(y)
    return (np.polyval(right[:2], ym) - np.polyval(left[:2], ym) + d_px) / d_px


def _bed_lines(grey, d_px, expected=None, tolerance=0.06):
    # The bed at bead size d_px (`Bed`) and the lines through the beads
    # lining its walls and floor, then the bed's width in beads between the
    # walls' lines; a string saying what failed otherwise. A bed whose
    # walls' lines are not `expected` beads apart (to `tolerance`) may have
    # a column of glints in a wall a bead outside its face, linked to the
    # beads against it: the lines most of the bed's extremes lie on are
    # tried too.
    try:
        bed = find_bed(grey, d_px)
        if abs(bed.d_px / d_px - 1.0) > 0.1:
            bed = find_bed(grey, bed.d_px)
    except PhotoError as err:
        return str(err)
    x, y, d_nn = bed.x, bed.y, bed.d_px
    left, right = _walls(x, y, d_nn)
    if (expected is not None and left is not None and right is not None
            and abs(_width(left, right, y, d_nn) / expected - 1.0) > tolerance):
        wide = _walls(x, y, d_nn, strict=False)
        if (None not in wide
                and abs(_width(*wide, y, d_nn) / expected - 1.0) <= tolerance):
            left, right = wide
    # The floor runs square to the walls.
    ref = left if left is not None else right
    floor = _envelope(x, y, d_nn, +1, slope=None if ref is None else -ref[0])
    for name, env in (("left wall", left), ("right wall", right), ("floor", floor)):
        if env is None:
            return f"the bed's {x.size} beads of {d_nn:.1f} px do not line up along a {name}"
    return bed, left, right, floor, _width(left, right, y, d_nn)


class Faces(NamedTuple):
    """A photo's inner faces as edge points, and the bed they were found from (`find_faces`).

    Attributes
    ----------
    points : dict
        Face name (``"left"``, ``"right"``, ``"floor"``) -> (N, 2) float
        ndarray of points on it, [px], as the photo shows them (the floor's
        half a bead below the centres of the beads resting on it).
    info : dict
        Per face: the points' count, the edge's contrast and blur, or where
        the points came from; JSON-ready.
    bed : Bed
    width_beads : float
        The bed's width in bead diameters.
    shape : tuple of 2 int, [px]
        The photo's (height, width).
    """

    points: dict
    info: dict
    bed: Bed
    width_beads: float
    shape: tuple


def find_faces(grey, cell_width_mm, bead_d_mm, guesses=(), tolerance=0.06):
    """The cell's inner faces in one photo, as edge points (`frame_from_faces` fits them).

    Parameters
    ----------
    grey : (H, W) float32 ndarray
        The photo.
    cell_width_mm, bead_d_mm : float, [mm]
        The cell's inner width and the beads' diameter.
    guesses : sequence of (str, float)
        Bead diameters [px] tried in turn before the photo's texture is
        searched for one (`bead_diameters_px`), each with where it came
        from (the camera's scale, the photo's outermost straight edges), said
        in the error when none makes the cell.
    tolerance : float
        Largest relative disagreement between the width found in bead
        diameters and ``cell_width_mm / bead_d_mm``.

    Returns
    -------
    Faces

    Raises
    ------
    PhotoError
        With what was seen, when the cell cannot be established.
    """
    h, w = grey.shape
    expected = cell_width_mm / bead_d_mm
    # What each trial saw: beds of the wrong width first, they say the most.
    seen, wrong_width = [], []
    found = None
    for source, guess in [*guesses, ("the beads' spacing", None)]:
        # The likely sizes largest first. Only a trial near the true size makes a
        # bed the cell's width in beads across, so the order decides what a
        # photo costs, not what it gives; and a wrong trial costs more the
        # smaller it is (filtered at full resolution below 24 px): on back- and
        # ring-lit photos, bright bead centres with the interstices between
        # three beads (a lattice 1 / sqrt(3) of the beads' spacing) and a ring
        # lamp's highlights within each bead (a quarter of it) outrank the beads.
        trials = ([guess] if guess is not None
                  else sorted(bead_diameters_px(grey)[:6], reverse=True))
        for trial in trials:
            if not (trial >= MIN_D_PX):
                continue
            lines = _bed_lines(grey, trial, expected, tolerance)
            if isinstance(lines, str):
                seen.append(f"{source}: {lines}")
                continue
            bed, width_beads = lines[0], lines[-1]
            if abs(width_beads / expected - 1.0) <= tolerance:
                found = lines
                break
            wrong_width.append(f"{source}: the bed is {width_beads:.1f} beads of "
                               f"{bed.d_px:.1f} px wide")
        if found is not None:
            break
    if found is None:
        raise PhotoError(
            f"no cell found: a {cell_width_mm} mm cell of {bead_d_mm} mm beads holds "
            f"{expected:.1f} beads across; " + "; ".join((wrong_width + seen)[:3])
            + ": check cell.width_mm and beads.diameter_mm, and that the cell is in view")
    bed, left, right, floor, width_beads = found
    x, y, polarity, d_px = bed.x, bed.y, bed.polarity, bed.d_px
    r = 0.5 * d_px

    faces, info = {}, {}
    blur = max(0.8, 0.03 * d_px)
    specs = {}
    bed_tree = cKDTree(np.column_stack([x, y]))
    y_floor = np.polyval(floor[:2], 0.5 * w)
    for name, env, side in (("left", left, -1), ("right", right, +1)):
        # Centres on x = a + b y; the face is r further out along the normal.
        b, a = env[0], env[1]
        e = np.array([b, 1.0]) / math.hypot(b, 1.0)
        inward = -side * np.array([e[1], -e[0]])
        specs[name] = (np.array([a, 0.0]) - inward * r, e, inward, 0.0, y_floor - r)
    b, a = floor[0], floor[1]
    e = np.array([1.0, b]) / math.hypot(1.0, b)
    inward = np.array([e[1], -e[0]])
    specs["floor"] = (np.array([0.0, a]) - inward * r, e, inward,
                      np.polyval(left[:2], y_floor) - r, np.polyval(right[:2], y_floor) + r)
    for name, (p0, e, inward, lo, hi) in specs.items():
        if name == "floor":
            # The floor's edge shows only in the cusps between the beads
            # resting on it, beside their shadows and reflections: the
            # beads themselves place it (half a bead below their centres;
            # the refined centres correct it, `_pipeline._rig_cell`).
            pts = np.column_stack([floor[3], floor[4]]) - inward[None, :] * r
            faces[name] = pts
            info[name] = {"points": int(len(pts)), "contrast": float("nan"),
                          "from": "beads resting on it"}
            continue
        t_lo, t_hi = (lo - p0[1]) / e[1], (hi - p0[1]) / e[1]
        got = _sample_face(grey, (p0, e), t_lo, t_hi, inward, bed_tree, r, blur)
        if got is None:
            raise PhotoError(f"no cell found: the {name} {'face' if name == 'floor' else 'wall'}"
                             f"'s inner face is hidden (fewer than 20 clean points beside the "
                             "beads lining it)")
        # Again about the line through the edge points found, within 0.12 d
        # (a barrel lens bows a wall by ~0.1 d): the prediction's direction
        # came from few beads.
        n, c, _, keep = _fit_line(got[0][:, 0], got[0][:, 1])
        e2 = np.array([-n[1], n[0]]) * np.sign(np.dot([-n[1], n[0]], e))
        q0 = np.array(c * n)
        t2 = (p0 + t_lo * e - q0) @ e2, (p0 + t_hi * e - q0) @ e2
        again = _sample_face(grey, (q0, e2), t2[0], t2[1], inward, bed_tree, r, got[2],
                             reach_d=(0.12, 0.12), polarity=polarity)
        got = again if again is not None else got
        faces[name], contrast, blur_fit = got
        info[name] = {"points": int(len(faces[name])), "contrast": contrast,
                      "blur_px": blur_fit}
    return Faces(points=faces, info=info, bed=bed, width_beads=width_beads, shape=(h, w))


def frame_from_faces(faces, cell_width_mm, k1=None, camera=None, lens=None):
    """The cell's frame from one photo's faces, or several photos' of a camera that stays put.

    Parameters
    ----------
    faces : Faces or sequence of Faces
        From `find_faces`. Several photos' points are fitted together, as
        one photo's with more of them: the walls' and the floor's lines, the
        lens's bow, and the tilt their convergence gives, each to the
        square root of the photos' number better where their errors are the
        photos' own (the noise, the JPEG blocks, the beads beside the faces;
        not a lamp's bias they share: the faces' place keeps its floor,
        `WALL_EDGE_ERR_PX`).
    cell_width_mm : float, [mm]
    k1 : float or None
        The lens's radial distortion if known (0 for undistorted points);
        fitted to the faces' straightness when None.
    camera : acquisition.CameraModel or None
        A calibrated lens: the faces' points and the bed are undistorted
        with it (``k1`` is then 0, not fitted).
    lens : imaging.Lens or None
        Without ``camera``, the lens's nominal focal length: a pinhole with
        it at the photo's centre gives a keystone's foreshortening
        (``k1`` still fitted).

    Returns
    -------
    CellFrame
        Its diagnostics say of how many ``photos``.

    Raises
    ------
    PhotoError
        A face shows no edge; photos of different sizes.
    """
    faces = [faces] if isinstance(faces, Faces) else list(faces)
    n_photos = len(faces)
    h, w = faces[0].shape
    if any(f.shape != (h, w) for f in faces):
        raise PhotoError(f"photos of different sizes cannot share a frame: "
                         f"{sorted({f.shape[::-1] for f in faces})} (width, height) px")
    centre = (0.5 * (w - 1), 0.5 * (h - 1))
    half = 0.5 * math.hypot(w, h)
    points = {name: np.vstack([f.points[name] for f in faces]) for name in faces[0].points}
    x = np.concatenate([f.bed.x for f in faces])
    y = np.concatenate([f.bed.y for f in faces])
    d_px = float(np.mean([f.bed.d_px for f in faces]))
    width_beads = float(np.mean([f.width_beads for f in faces]))
    info = {}
    for name, first in faces[0].info.items():
        merged = dict(first, points=int(len(points[name])))
        if "blur_px" in first:
            merged["contrast"] = float(np.mean([f.info[name]["contrast"] for f in faces]))
            merged["blur_px"] = float(np.median([f.info[name]["blur_px"] for f in faces]))
        info[name] = merged
    # A calibrated lens (imaging._camera) replaces the fitted k1: the faces'
    # points and the bed are undistorted with it.
    bed_u, bed_v = x, y
    if camera is not None:
        points = {name: np.column_stack(undistort_points(camera, p[:, 0], p[:, 1]))
                  for name, p in points.items()}
        bed_u, bed_v = undistort_points(camera, x, y)
        k1 = 0.0
    if k1 is None:
        walls = [points["left"], points["right"]]
        k1, k1_sigma, straight, bowed = _fit_k1(walls, centre, half)
        # Kept only when it straightens the walls clearly: the edge points'
        # scatter alone lets a fit wander by ~1e-3.
        if straight > 0.8 * bowed:
            k1 = 0.0
        k1_fitted = True
    else:
        k1_fitted = False
        k1_sigma = 0.0
    lines = {}
    for name, pts in points.items():
        u, v = undistort(pts[:, 0], pts[:, 1], k1, centre, half)
        n, c, rms, keep = _fit_line(u, v)
        lines[name] = np.array([n[0], n[1], -c])
        along = (u[keep] * -n[1] + v[keep] * n[0])
        info[name].update(rms_px=rms, kept=int(keep.sum()),
                          err_px=rms / math.sqrt(max(keep.sum(), 1)),
                          angle_sigma_rad=rms / max(math.sqrt(keep.sum()) * along.std(), 1e-12))
        if name != "floor" and abs(info[name]["contrast"]) < 1e-3:
            raise PhotoError(f"no cell found: the {name} wall's inner face shows no edge")
    frame = _homography(lines, cell_width_mm, centre, bed_u, bed_v, k1, half,
                        None if camera is None else camera.camera_matrix, lens)
    # The walls' convergence: a keystone tilt of the cell (0 when square).
    cos = abs(float(np.dot(lines["left"][:2], lines["right"][:2])))
    info["walls_converge_deg"] = math.degrees(math.acos(min(1.0, cos)))
    if frame["tilt"] is not None:
        # What the walls' directions and the focal length's uncertainty
        # leave of the tilt and of its foreshortening along y, 1 - cos(tilt):
        # the convergence is ~ width_px tan(tilt) / f.
        tilt, (k, focal_rel_err) = frame["tilt"], frame["pinhole"]
        converge_sigma = math.hypot(info["left"]["angle_sigma_rad"],
                                    info["right"]["angle_sigma_rad"])
        tilt_sigma = math.hypot(converge_sigma * k[0][0] / (frame["px_per_mm"] * cell_width_mm),
                                math.sin(tilt) * math.cos(tilt) * focal_rel_err)
        info["focal_px"] = float(k[0][0])
        info["tilt_deg"] = math.degrees(tilt)
        info["tilt_sigma_deg"] = math.degrees(tilt_sigma)
        info["foreshortening_sigma"] = math.sin(tilt) * tilt_sigma + 0.5 * tilt_sigma ** 2
    # Uncertainty: each face's offset from its points' scatter, a wall's no
    # less than its edge fit's own error; the scale from the two walls'.
    s = frame["px_per_mm"]
    face_err = {name: (info[name]["err_px"] if name == "floor"
                       else max(info[name]["err_px"], WALL_EDGE_ERR_PX)) / s for name in lines}
    scale_rel = math.hypot(face_err["left"], face_err["right"]) / cell_width_mm
    blur = float(np.median([info[name]["blur_px"] for name in ("left", "right")]))
    diagnostics = {"faces": info, "k1": k1, "k1_fitted": k1_fitted, "k1_sigma": k1_sigma,
                   "bead_d_px": d_px, "bed_candidates": int(x.size),
                   "width_in_beads": width_beads, "photos": n_photos}
    return CellFrame(homography=frame["h"], k1=float(k1), centre_px=centre,
                     half_diagonal_px=half, px_per_mm=s, blur_px=blur,
                     scale_rel_err=scale_rel, face_err_mm=face_err,
                     diagnostics=diagnostics, camera=camera)


def _homography(lines, width_mm, centre, x_bed, y_bed, k1, half, camera_matrix=None,
                lens=None):
    # H = [h1 h2 h3] (cell mm -> undistorted px): h3 the bottom-left corner,
    # h1 along the floor to the bottom-right corner (its vanishing point at
    # infinity: no tilt about the vertical axis; three lines would read one
    # from the floor's direction, which ~15 beads resting on it give to
    # ~1e-4 rad, 0.05 px across the bed), h2 toward the walls' vanishing
    # point, scaled so that the map is conformal:
    # - without the camera's matrix K, at the photo's centre (a pinhole with
    #   square pixels: exact there for a rotation, 1 - cos(tilt) off for a
    #   keystone tilt);
    # - with K, as the plane's map K [r1 r2 t] is, r1 and r2 of one length:
    #   the walls' convergence and the focal length then give the tilt and
    #   its foreshortening. K is the calibration's (``camera_matrix``,
    #   exact), else a lens's nominal focal length at the photo's centre
    #   (its principal point's offset moves the foreshortening by ~ offset /
    #   distance to the vanishing point). The returned ``pinhole`` is K and
    #   its focal length's relative error, None without either.
    bl = np.cross(lines["left"], lines["floor"])
    br = np.cross(lines["right"], lines["floor"])
    bl, br = bl[:2] / bl[2], br[:2] / br[2]
    vp = np.cross(lines["left"], lines["right"])
    vp = vp / np.linalg.norm(vp)
    h1 = np.r_[(br - bl) / width_mm, 0.0]
    h3 = np.r_[bl, 1.0]
    tilt = None
    s = float(np.linalg.norm(br - bl) / width_mm)
    pinhole = None
    if camera_matrix is not None:
        pinhole = (camera_matrix, 0.0)
    elif lens is not None:
        f = lens.focal_px(s)
        pinhole = ([[f, 0.0, centre[0]], [0.0, f, centre[1]], [0.0, 0.0, 1.0]], lens.rel_err)
    if pinhole is None:
        c = np.asarray(centre)
        lam = np.linalg.norm(h1[:2]) / np.linalg.norm(vp[:2] - vp[2] * c)
    else:
        k_inv = np.linalg.inv(np.asarray(pinhole[0], dtype=float))
        lam = np.linalg.norm(k_inv @ h1) / np.linalg.norm(k_inv @ vp)
        # The plane's tilt from the camera's axis: its normal is r1 x r2.
        normal = np.cross(k_inv @ h1, k_inv @ vp)
        tilt = math.acos(min(1.0, abs(normal[2]) / np.linalg.norm(normal)))
    h = np.column_stack([h1, lam * vp, h3])
    # Up the cell is where the bed is.
    u, v = undistort(np.median(x_bed), np.median(y_bed), k1, centre, half)
    if _apply(np.linalg.inv(h), u, v)[1] < 0:
        h[:, 1] *= -1
    return {"h": h, "px_per_mm": s, "tilt": tilt, "pinhole": pinhole}


# Pairs of beads counted as touching in `lattice_aspect`, [d]: in projection
# touching beads sit 0.99-1.01 d apart (their depths differ by up to 0.15 d
# in a 1.15 d gap), and the centroids add ~0.005 d; 0.93-1.07 d takes in
# the whole peak and few of the next neighbours beyond it.
TOUCH_LO_D, TOUCH_HI_D = 0.93, 1.07
# A packing's own contacts need not be isotropic in projection (beads resting
# in the dips below them overlap their neighbours' projections more than
# those side by side, a crystal's rows are not its diagonals), and the
# centroids' scatter blurs the contacts' peak into the neighbours a hair
# apart beside it (a crystal's rows 0.002 d, more of them side by side than
# one over another). The contacts of settled packings (`imaging.synthetic.
# dense_packing`, seeds 11-30, twenty of 900 beads and twenty of 260), in
# their true positions and with 0.0007-0.0028 d of scatter added along each
# axis, read a stretch whose rms times the square root of the contacts used
# grows with the peak's width w (the fit's robust sigma, [d]) as
# FABRIC_STRETCH + FABRIC_PER_WIDTH w, to within 14% (0.009-0.012 at w =
# 0.001 d, true positions; 0.028 at 0.0048 d, rms 6.1e-4 and mean -5.2e-4
# over the 900-bead packings): the floor of the stretch's uncertainty. At
# 0.012 flat, a 2-degree keystone's phi came out more than one phi_err off
# on 18 of 48 tilted rig benchmark photos and 2.2-2.7 phi_err off on two.
FABRIC_STRETCH = 0.0049
FABRIC_PER_WIDTH = 4.7


def lattice_aspect(x_mm, y_mm, d_mm):
    """The stretch along y the beads' contacts show, and its uncertainty.

    Beads are spheres: two that touch sit one diameter apart whatever the
    direction of their contact. Where a map from the photo stretches the
    cell along y by a relative ``a`` (a keystone tilt that three lines
    cannot see), a contact at angle theta to the floor reads d (1 + a
    sin^2 theta). The fit of that over the touching pairs gives ``a``.

    Parameters
    ----------
    x_mm, y_mm : (N,) ndarray, [mm]
        Bead centres in the cell's frame.
    d_mm : float, [mm]

    Returns
    -------
    a : float
        Relative stretch along y (0 for a true map); multiply y by
        1 / (1 + a) to undo it.
    sigma : float
        One-sigma uncertainty of ``a``: the contacts' scatter and the
        packing's own anisotropy as that scatter shows it
        ((`FABRIC_STRETCH` + `FABRIC_PER_WIDTH` w) / sqrt(n), w the scatter
        in d) in quadrature.
    n : int
        Contacts used.
    """
    pts = np.column_stack([x_mm, y_mm])
    pairs = cKDTree(pts).query_pairs(TOUCH_HI_D * d_mm, output_type="ndarray")
    if len(pairs) < 20:
        return 0.0, float("inf"), 0
    dx = x_mm[pairs[:, 1]] - x_mm[pairs[:, 0]]
    dy = y_mm[pairs[:, 1]] - y_mm[pairs[:, 0]]
    dist = np.hypot(dx, dy)
    near = dist > TOUCH_LO_D * d_mm
    dist, sin2 = dist[near], (dy[near] / np.maximum(dist[near], 1e-12)) ** 2
    design = np.column_stack([np.ones(dist.size), sin2])
    keep = np.ones(dist.size, dtype=bool)
    # Trimmed at 2.5 robust sigmas: the contacts' peak, not the tail of near
    # neighbours that do not touch.
    for _ in range(4):
        if keep.sum() < 20:
            return 0.0, float("inf"), int(keep.sum())
        coef = np.linalg.lstsq(design[keep], dist[keep], rcond=None)[0]
        res = dist - design @ coef
        sigma = 1.4826 * float(np.median(np.abs(res[keep])))
        keep = np.abs(res) < 2.5 * sigma
    spread = float(np.std(sin2[keep]))
    err = sigma / math.sqrt(keep.sum()) / max(spread, 1e-6) / coef[0]
    fabric = (FABRIC_STRETCH + FABRIC_PER_WIDTH * sigma / coef[0]) / math.sqrt(keep.sum())
    return float(coef[1] / coef[0]), float(math.hypot(err, fabric)), int(keep.sum())


def rectify(grey, frame, x_range_mm, y_range_mm, step=16):
    """Resample the photo onto the cell's frame.

    Parameters
    ----------
    grey : (H, W) float32 ndarray
    frame : CellFrame
    x_range_mm, y_range_mm : tuple of 2 float, [mm]
        The span of the cell to resample (x from the left face, y up).

    Returns
    -------
    image : float32 ndarray
        Pixel (i, j) centred at x = x0 + j / s, y = y1 - i / s mm, s the
        frame's scale (``frame.px_per_mm``).
    """
    s = frame.px_per_mm
    x0, x1 = x_range_mm
    y0, y1 = y_range_mm
    nw = int(math.ceil((x1 - x0) * s)) + 1
    nh = int(math.ceil((y1 - y0) * s)) + 1
    # The map exactly every `step` px and bilinear between (its curvature
    # over 16 px moves a point by < 0.001 px for any rig's lens and tilt).
    gc = np.arange(0, nw + step, step, dtype=float)
    gr = np.arange(0, nh + step, step, dtype=float)
    mx, my = frame.to_photo(x0 + gc[None, :] / s, y1 - gr[:, None] / s + 0 * gc[None, :])
    # In single precision, as remap takes the maps: 1e-4 px at 2000 px.
    samples = np.stack([mx, my], axis=-1).astype(np.float32)
    return cv2.remap(grey, _upsample(samples, nh, nw, step), None, cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


@njit(cache=True)
def _upsample(a, nh, nw, step):
    # Bilinear interpolation of the (x, y) samples a[..., :2] every `step`
    # px to every px of an (nh, nw, 2) map, along rows then down columns, in
    # a's float32, into the two-channel map remap takes whole. Each row of
    # samples is interpolated along the row once, not for every map row
    # between it and the next (2.4x faster, the same sums).
    out = np.empty((nh, nw, 2), dtype=a.dtype)
    one = a.dtype.type(1.0)
    k = np.arange(nw) // step
    t = ((np.arange(nw) % step) / step).astype(a.dtype)
    along = np.empty((a.shape[0], nw, 2), dtype=a.dtype)
    for r in range(a.shape[0]):
        for j in range(nw):
            for c in range(2):
                along[r, j, c] = a[r, k[j], c] * (one - t[j]) + a[r, k[j] + 1, c] * t[j]
    for i in range(nh):
        ki = i // step
        ti = a.dtype.type((i % step) / step)
        top, bottom = along[ki], along[ki + 1]
        for j in range(nw):
            for c in range(2):
                out[i, j, c] = top[j, c] * (one - ti) + bottom[j, c] * ti
    return out
