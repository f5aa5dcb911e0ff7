"""The cell found in photos of the whole rig (imaging._frame and the rig path)."""

import dataclasses
import functools
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import ndimage
from scipy.spatial import cKDTree

from imaging import (PhotoError, PhotoSetup, ProcessConfig, process_image, process_photo,
                     synthetic, synthetic_rig)
from imaging._frame import (FABRIC_PER_WIDTH, FABRIC_STRETCH, WALL_EDGE_ERR_PX, _bead_across,
                            _bed_lines, _envelope, distort, find_bed, lattice_aspect,
                            undistort)
from imaging._load import to_grey
from imaging import _frame, _pipeline
from imaging._pipeline import (KEYSTONE_WARN_DEG, SILHOUETTE_WALL_ERR_RATIO, _detached,
                               _floating_tops, _touching_none)

CELL_MM = 12.0


@functools.lru_cache(maxsize=None)
def _rig_photo(style, rotation_deg, seed=3, **effects):
    # A 12 mm cell of 260 beads (~20 rows) at 24 px per bead, the whole
    # rig in view: walls with their outer faces, frame, clamps, table,
    # glare and specks.
    x, y, z = synthetic.dense_packing(260, CELL_MM, seed=seed)
    return synthetic_rig.render_rig(x, y, 1.0, z, cell_width_mm=CELL_MM, style=style,
                                    px_per_mm=24.0, rotation_deg=rotation_deg, seed=seed + 7,
                                    margin_mm=2.0, **effects)


def _paper_rig_photo(style, seed, **effects):
    # The paper's cell, 28 mm and 900 beads of sd 1%, at 26 px per bead, as
    # the rig benchmark draws it (benchmarks/imaging_accuracy.py).
    x, y, z = synthetic.dense_packing(900, 28.0, seed=seed)
    d = 1.0 + 0.01 * np.random.default_rng(seed).standard_normal(900)
    return synthetic_rig.render_rig(x, y, d, z, cell_width_mm=28.0, style=style, px_per_mm=26.0,
                                    seed=seed + 1000, **effects)


@pytest.mark.parametrize("style,rotation", [("ring", 3.0), ("front", -2.0)])
def test_rig_photo_measured_in_the_cell_frame(style, rotation, walls_alone_in_doubt):
    # The rig renderer is written apart from the detector. Rotated by up to
    # 3 degrees, the walls and the floor found, the beads are found in the
    # cell's frame to within the 0.005 d (ring and front light give
    # 0.002-0.004 d on the 28 mm benchmark cell); phi is counted in the true
    # window within 5e-4.
    image, truth = _rig_photo(style, rotation)
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))
    # A lamp to one side biases every front-lit bead the same way: measured
    # on the beads leaning on the walls, corrected on average and reported.
    assert walls_alone_in_doubt(result.status, result.error) or (
        style == "front" and result.status == "warning" and "bead look" in result.error), \
        result.error
    assert result.diagnostics["geometry"] == "rig"
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert score["rms_d"] < 0.005
    assert abs(result.phi - truth["phi"]) < 5e-4
    # phi_err is the sum in quadrature of its parts, each > 0 but that of
    # an ambiguous free surface (0 where the surface is clear) and the
    # look's (0 where the beads beside the walls and the edges agree on the
    # scale to within the edges' own error).
    parts = result.diagnostics["phi_err_parts"]
    assert all(v > 0 for k, v in parts.items() if k not in ("surface", "look"))
    assert parts["surface"] >= 0 and parts["look"] >= 0
    # The scale taken halfway between the two readings is good to no less
    # than half their difference (what it is off by where one is right).
    half = 0.5 * abs(result.diagnostics["look_contraction_x"])
    assert np.hypot(parts["scale"], parts["look"]) >= 2.0 * result.phi * half
    assert result.phi_err == pytest.approx(np.sqrt(sum(v * v for v in parts.values())))
    # The centroids in px are the same beads as those in mm.
    back = synthetic_rig.photo_to_cell(truth, result.x_px, result.y_px)
    assert np.max(np.hypot(back[0] - result.x_mm, back[1] - result.y_mm)) < 0.05


def test_face_profiles_are_scipys_bilinear_samples():
    # The faces' profiles (`_frame._profiles`) stand for scipy's order-1
    # map_coordinates with mode "nearest", point by point along each normal,
    # beyond the photo's edge included: the same arithmetic, so the same
    # float32 values to the bit.
    rng = np.random.default_rng(5)
    grey = rng.random((120, 150)).astype(np.float32)
    pts = np.column_stack([rng.uniform(-4, 154, 300), rng.uniform(-4, 124, 300)])
    s = np.arange(-20.0, 8.0, 0.5)
    inward = np.array([0.6, -0.8])
    coords = pts[:, None, :] + s[None, :, None] * inward[None, None, :]
    expected = ndimage.map_coordinates(grey, [coords[..., 1].ravel(), coords[..., 0].ravel()],
                                       order=1, mode="nearest").reshape(coords.shape[:2])
    assert np.array_equal(_frame._profiles(grey, pts, s, inward), expected)


@pytest.mark.parametrize("d_px", [26.0, 48.0])
def test_spot_contrast_is_the_greys_sd_over_the_square_about_each_spot(d_px):
    # `_frame._spot_contrast` reads the sd from integral images; it is the
    # sd of the grid's pixels in the square (cut at the photo's edge),
    # computed directly, to float64 rounding of sums over ~1e5 pixels.
    rng = np.random.default_rng(8)
    grey = rng.random((400, 500)).astype(np.float32)
    x, y = rng.uniform(-3, 503, 200), rng.uniform(-3, 403, 200)
    step = max(1, int(d_px // 16))
    half = int(round(0.354 * d_px / step))
    grid = grey[::step, ::step].astype(np.float64)
    expected = [grid[max(r - half, 0):r + half + 1, max(c - half, 0):c + half + 1].std()
                for r, c in zip(np.rint(y / step).astype(int), np.rint(x / step).astype(int))]
    assert np.allclose(_frame._spot_contrast(grey, x, y, d_px), expected, rtol=0, atol=1e-9)


def test_rectifying_map_is_bilinear_between_its_samples():
    # rectify samples the photo -> cell map every `step` px and fills the
    # two-channel map remap takes by bilinear interpolation: the samples
    # themselves at the nodes, their plain averages halfway between (to
    # float32's rounding, 3e-5 an operation at 500 px).
    rng = np.random.default_rng(2)
    step, ny, nx = 16, 4, 5
    samples = rng.uniform(0, 500, (ny, nx, 2)).astype(np.float32)
    out = _frame._upsample(samples, (ny - 1) * step, (nx - 1) * step, step)
    assert out.shape == ((ny - 1) * step, (nx - 1) * step, 2) and out.dtype == np.float32
    assert np.array_equal(out[::step, ::step], samples[:-1, :-1])
    half = step // 2
    middle = 0.25 * (samples[:-1, :-1] + samples[1:, :-1] + samples[:-1, 1:] + samples[1:, 1:])
    assert np.allclose(out[half::step, half::step], middle, rtol=0, atol=1e-4)

def test_matches_apart_from_the_bed_are_not_beads():
    # A settled bed is one network of beads a bead apart. Three spots in a
    # chain 0.7 d apart, 1.8 d above the free surface (a glare line's, as on a
    # rig photo where they raised a column's top and the window with it) are
    # not in it; a bed that falls into two big pieces (beads missed along a
    # line) is not cut.
    d = 20.0
    rows, cols = np.mgrid[0:20, 0:15]
    x = (cols + 0.5 * (rows % 2)) * d
    y = rows * d * np.sqrt(3) / 2
    bed_x, bed_y = x.ravel(), y.ravel()
    spots_x = 6 * d + 0.7 * d * np.arange(3)
    spots_y = np.full(3, bed_y.max() + 1.8 * d)
    apart = _detached(np.r_[bed_x, spots_x], np.r_[bed_y, spots_y], d)
    assert apart.tolist() == [False] * bed_x.size + [True] * 3
    split = np.where(bed_y > 8 * d, bed_y + 0.5 * d, bed_y)
    assert not _detached(bed_x, split, d).any()


def test_the_bed_at_the_true_size_lines_up_along_both_walls():
    # The paper's cell back-lit at 26 px per bead, beads of sd 1% (a rig
    # benchmark photo): beads against the right wall touch it and two beads
    # of the next column only, their own column's more than a bead apart.
    # The bed's 3-core peeled them off at the true size, and the right wall
    # was not found there.
    image, _ = _paper_rig_photo("back", 11)
    bed = _bed_lines(to_grey(image), 26.0)
    assert not isinstance(bed, str), bed
    # The bed's width between the lines through the beads lining the walls,
    # plus a bead: the candidates are good to ~0.05 d at each wall, their
    # spacing to ~1%.
    assert abs(bed[-1] / 28.0 - 1.0) < 0.02


def test_a_bed_of_the_wrong_width_is_named_with_its_bead_size():
    # A 12 mm cell taken for a 16 mm one: no bead size makes a bed 16 beads
    # across, and the error names each bed seen by its width in beads and
    # the bead size it was found at (24 px per bead here, the candidates'
    # spacing good to a few percent), not by another of its figures.
    image, _ = _rig_photo("front", 0.0)
    with pytest.raises(PhotoError, match="no cell found") as err:
        process_image(image, ProcessConfig(cell_width_mm=16.0, margin_mm=2.0))
    sizes = [float(m) for m in re.findall(r"the bed is [0-9.]+ beads of ([-0-9.]+) px wide",
                                          str(err.value))]
    assert sizes and all(abs(v / 24.0 - 1.0) < 0.05 for v in sizes), str(err.value)

def test_matches_resting_on_nothing_are_peeled_off_the_top():
    # Under gravity every bead rests on the floor or on a bead it touches
    # below it. On a hexagonal bed (1 mm beads), a bead resting in a dip of
    # the top row stays; two spots 0.86 d apart, 1.1 d above the top row's
    # beads, rest on nothing and go, the upper first, then the one it hid.
    rows, cols = np.mgrid[0:10, 0:12]
    x = (cols + 0.5 * (rows % 2) + 0.5).ravel()
    y = (rows * np.sqrt(3) / 2 + 0.5).ravel()
    top = y.max()
    resting = (x[-1] - 0.5, top + np.sqrt(3) / 2)
    spots_x = np.array([4.5, 4.5 + 0.86 * np.cos(0.6)])
    spots_y = np.array([top + 1.1, top + 1.1 + 0.86 * np.sin(0.6)])
    floating = _floating_tops(np.r_[x, resting[0], spots_x], np.r_[y, resting[1], spots_y], 1.0)
    assert floating.tolist() == [False] * (x.size + 1) + [True, True]


def test_a_column_standing_over_the_bed_is_found_to_its_top(monkeypatch):
    # The bed the frame is read from is its candidates' 3-core, which peels
    # a column of beads standing against a wall over the rest of the bed
    # (each touches two): the cell's span then ended 1.5 d over the bed's
    # top and missed the column's top bead. A match near the span's top
    # raises it, and every bead is found; without the raise the top bead
    # is missed (what makes this test one of the raise).
    x, y, z = synthetic.dense_packing(260, CELL_MM, seed=3)
    for _ in range(5):
        dx, allowed2 = x - 0.5, 1.0 - z ** 2
        under = dx ** 2 < allowed2
        landing = (y[under] + np.sqrt(allowed2[under] - dx[under] ** 2)).max()
        x, y, z = np.r_[x, 0.5], np.r_[y, landing], np.r_[z, 0.0]
    assert y[-1] > np.max(y[:-5]) + 1.0
    image, truth = synthetic_rig.render_rig(x, y, 1.0, z, cell_width_mm=CELL_MM, style="front",
                                            px_per_mm=24.0, seed=10, margin_mm=2.0)
    config = ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0)
    result = process_image(image, config)
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert result.diagnostics["span_raised"]
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    monkeypatch.setattr(_pipeline, "TOP_CLEAR_D", -np.inf)
    unraised = process_image(image, config)
    assert synthetic_rig.score_rig(unraised.x_mm, unraised.y_mm, truth)["n_matched"] == x.size - 1


def test_crystal_beads_hidden_by_their_interstices_are_found(monkeypatch):
    # Ring light at 48 px per bead: in a crystal of the paper's cell the
    # ring filter rang at interstices, whose peaks (0.58 d from three beads)
    # hid the beads', and the first hole round, finding fewer than a patch,
    # ended the search with a hole deeper than a bead left. A hole that deep
    # goes on to the closer look (the ring's every peak near it): every bead
    # found, where without it seven were missed.
    x, y, z = synthetic.dense_packing(900, 28.0, seed=58)
    d = 1.0 + 0.01 * np.random.default_rng(58).standard_normal(900)
    image, truth = synthetic_rig.render_rig(x, y, d, z, cell_width_mm=28.0, style="ring",
                                            px_per_mm=48.0, seed=1058)
    config = ProcessConfig(cell_width_mm=28.0, bead_count=900)
    result = process_image(image, config)
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    # No hole deep enough for the closer look: the search ends after the first round.
    monkeypatch.setattr(_pipeline, "DEEP_HOLE_D", np.inf)
    shallow = process_image(image, config)
    assert synthetic_rig.score_rig(shallow.x_mm, shallow.y_mm, truth)["recall"] < 1.0


def test_glare_spots_of_a_tenth_of_a_beads_contrast_are_none(monkeypatch):
    # A front-lit rig photo of the paper's cell, tilted 2 degrees: a glare
    # line above the bed rang at three spots 0.95 d apart, which matched the
    # mean bead well enough, held each other up and were three beads too
    # many. Their contrast is 0.06 of the typical bead's, the dimmest bead's
    # 0.41: under MIN_GAIN they are none (counted as faint), and without
    # that floor (in the hole search too) matches too many stay.
    x, y, z = synthetic.dense_packing(900, 28.0, seed=23)
    d = 1.0 + 0.001 * np.random.default_rng(23).standard_normal(900)
    image, truth = synthetic_rig.render_rig(x, y, d, z, cell_width_mm=28.0, style="front",
                                            px_per_mm=48.0, keystone_deg=2.0, seed=1023)
    config = ProcessConfig(cell_width_mm=28.0, bead_count=900)
    result = process_image(image, config)
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert result.diagnostics["rejected"]["faint"] >= 1
    monkeypatch.setattr(_pipeline, "MIN_GAIN", 0.0)
    unfloored = process_image(image, config)
    assert synthetic_rig.score_rig(unfloored.x_mm, unfloored.y_mm, truth)["precision"] < 1.0


def test_a_chain_resting_on_nothing_goes_and_beads_over_a_missed_one_stay():
    # Held up is what rests on the floor or, in turn, on a bead held up. Two
    # glare spots 0.95 d apart, the upper resting on the lower and the lower
    # 1.2 d above the bed's top row, hold each other up only: both go. Beads
    # over a bead missed inside the bed (two rows up: it held those above
    # it) stay, and the bottom row is the floor's though the frame put the
    # floor 0.1 d low.
    rows, cols = np.mgrid[0:10, 0:12]
    x = (cols + 0.5 * (rows % 2) + 0.5).ravel()
    y = (rows * np.sqrt(3) / 2 + 0.6).ravel()
    missed = 2 * 12 + 5
    x, y = np.delete(x, missed), np.delete(y, missed)
    top = y.max()
    chain_x = np.array([4.5, 4.5 + 0.95 * np.cos(1.2)])
    chain_y = np.array([top + 1.2, top + 1.2 + 0.95 * np.sin(1.2)])
    floating = _floating_tops(np.r_[x, chain_x], np.r_[y, chain_y], 1.0)
    assert floating.tolist() == [False] * x.size + [True, True]


def test_a_bead_wedged_between_lower_ones_or_on_a_wall_is_held_up():
    # Friction holds an arch: a bead whose contacts lie barely lower than its
    # centre, one on each side (or one and a wall), rests on them with no
    # bead under it. Floor beads at 1..11 mm in a 12 mm cell, second-row
    # beads in their dips; 0.1 d above the second row and 1.09 d from the
    # floor beads under them: one wedged between two second-row beads, one
    # between a second-row bead and the right wall (held only where the
    # wall is known), one with a bead on its left alone (it goes).
    floor_x = np.arange(1.0, 12.0)
    second_x = np.array([2.5, 4.5, 5.5, 10.5])
    row = 0.5 + np.sqrt(3) / 2
    tops_x = np.array([3.5, 11.5, 6.5])
    x = np.r_[floor_x, second_x, tops_x]
    y = np.r_[np.full(floor_x.size, 0.5), np.full(second_x.size, row), np.full(3, row + 0.1)]
    beads = floor_x.size + second_x.size
    assert _floating_tops(x, y, 1.0, 12.0).tolist() == [False] * (beads + 2) + [True]
    assert _floating_tops(x, y, 1.0).tolist() == [False] * (beads + 1) + [True, True]


def test_a_frame_whose_matches_all_rest_on_nothing_is_an_error(monkeypatch):
    # Beads found in the cell's frame that all rest on nothing (a frame from a
    # wrong bead size) leave no bed to place the floor by: the rig path says
    # so as a PhotoError, not a crash on an empty array, and the photo then
    # fails with that line.
    monkeypatch.setattr(_pipeline, "_floating_tops",
                        lambda x, y, d, w: np.ones(x.size, dtype=bool))
    image, _ = _rig_photo("front", 1.0)
    with pytest.raises(PhotoError, match="resting on nothing"):
        process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))


def test_matches_touching_no_bead_are_none():
    # A bead at rest touches a bead or the floor. On a hexagonal bed with a
    # vacancy whose six neighbours stand 0.1 d back (a gap 1.1 d from each),
    # a match in the gap goes; the beads, and a bead alone on the floor, stay.
    rows, cols = np.mgrid[0:10, 0:12]
    x = (cols + 0.5 * (rows % 2) + 0.5).ravel()
    y = (rows * np.sqrt(3) / 2 + 0.5).ravel()
    hole = 5 * 12 + 5
    cx, cy = x[hole], y[hole]
    x, y = np.delete(x, hole), np.delete(y, hole)
    r = np.hypot(x - cx, y - cy)
    around = r < 1.01
    assert around.sum() == 6
    x[around] = cx + (x[around] - cx) * 1.1
    y[around] = cy + (y[around] - cy) * 1.1
    xs, ys = np.r_[x, cx, 20.0], np.r_[y, cy, 0.5]
    assert _touching_none(xs, ys, 1.0).tolist() == [False] * x.size + [True, False]


def test_a_count_of_beads_other_than_the_cells_is_a_warning():
    # The lab knows how many beads it poured: all 260 found is as before;
    # five more in the cell than found is five beads missed, a warning whose
    # phi_err takes in their share of the window (a bead of 1 mm in the 8 mm
    # window is ~5e-3 of phi).
    image, truth = _rig_photo("ring", 3.0)
    plain = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))
    same = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0,
                                              bead_count=len(truth["x_mm"])))
    assert (same.status, same.phi, same.phi_err) == (plain.status, plain.phi, plain.phi_err)
    short = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0,
                                               bead_count=len(truth["x_mm"]) + 5))
    assert short.status == "warning" and "beads found of the 265" in short.error
    x, y, w = short.x_mm, short.y_mm, short.window_mm
    inside = np.mean((x > w[0]) & (x < w[1]) & (y > w[2]) & (y < w[3]))
    expected = 5 * inside * (np.pi / 4) / ((w[1] - w[0]) * (w[3] - w[2]))
    assert short.diagnostics["phi_err_parts"]["count"] == pytest.approx(expected)
    assert short.phi_err == pytest.approx(np.hypot(plain.phi_err, expected))
    with pytest.raises(ValueError, match="bead_count"):
        ProcessConfig(cell_width_mm=CELL_MM, bead_count=0)


def test_wrong_cell_width_is_an_error_saying_what_was_seen():
    # The bed is 12 beads wide; told the cell is 16 mm, no geometry fits and
    # the photo is an error naming the width seen, never a phi.
    image, _ = _rig_photo("ring", 3.0)
    with pytest.raises(PhotoError, match=r"holds 16\.0 beads across.*beads .* wide"):
        process_image(image, ProcessConfig(cell_width_mm=16.0, margin_mm=2.0))


def test_distortion_round_trip():
    u = np.array([0.0, 100.0, 950.0])
    v = np.array([0.0, 700.0, 20.0])
    x, y = distort(u, v, -0.02, (480.0, 360.0), 600.0)
    # Barrel: points move toward the centre, the corner by ~2% of its radius.
    assert np.all(np.hypot(x - 480, y - 360) < np.hypot(u - 480, v - 360))
    back = undistort(x, y, -0.02, (480.0, 360.0), 600.0)
    np.testing.assert_allclose(back, [u, v], atol=1e-6)


def test_faces_the_beads_do_not_touch_are_an_error(packing):
    # A 10 mm cell whose beads fill only its left 6 mm (a heap against one
    # wall): the outermost straight edges are the cell's, but the right one
    # bounds no bead, and the bed is 6 beads wide, not 10. No phi.
    x, y, z = packing(n=90, width=6.0)
    image, _ = synthetic.render(x, y, 1.0, 10.0, z_mm=z, px_per_mm=26.0, seed=2)
    with pytest.raises(PhotoError, match="do not bound the bed|touch"):
        process_image(image, ProcessConfig(cell_width_mm=10.0, margin_mm=2.0))


def test_barrel_distortion_fitted_to_the_walls_bow(walls_alone_in_doubt):
    # k1 = -0.02 over the half-diagonal bows each wall by ~2 px in this
    # photo. Fitted to the faces' edge points, it comes out within 1e-3
    # (an edge window centred on a straight line instead of the bowed edge
    # made it 15-20% short, 3-4e-3), and the beads within the issue's
    # 0.005 d and 5e-4 in phi.
    image, truth = _rig_photo("front", 0.0, seed=4, k1=-0.02)
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))
    assert result.diagnostics["frame"]["k1_fitted"]
    assert abs(result.diagnostics["k1"] + 0.02) < 1e-3
    assert walls_alone_in_doubt(result.status, result.error), result.error
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert score["rms_d"] < 0.005
    assert abs(result.phi - truth["phi"]) < 5e-4


def test_a_bottom_row_stacked_square_is_the_beds():
    # Two rows of 12 beads stacked square on the floor of a 12 mm cell, a
    # triangular crystal above: each bead of the bottom row touches one
    # bead above and two beside, three in all, so peeling the bed's spots
    # to those touching three unravelled the row from its ends; the floor
    # was then found along the second row and every bead placed a row low
    # (12 of 162 matched), a warning by the count alone.
    x = np.r_[np.tile(0.5 + np.arange(12), 2), np.concatenate(
        [(1.0 if k % 2 == 0 else 0.5) + np.arange(11 if k % 2 == 0 else 12) for k in range(12)])]
    y = np.r_[np.repeat([0.5, 1.5], 12), np.concatenate(
        [np.full(11 if k % 2 == 0 else 12, 1.5 + (k + 1) * np.sqrt(3) / 2) for k in range(12)])]
    image, truth = synthetic_rig.render_rig(x, y, 1.0, cell_width_mm=CELL_MM, style="front",
                                            px_per_mm=26.0, seed=5, margin_mm=2.0)
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0,
                                                bead_count=x.size))
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    # Matched within d/4: a bed placed a row low matches none of its beads.
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert abs(result.phi - truth["phi"]) < 5e-4  # the accuracy of phi


@pytest.mark.parametrize("style,weight", [("front", 0.5), ("back", 0.0)])
def test_edges_and_the_beads_beside_them_disagreeing_on_the_scale(style, weight):
    # The bed held 1e-3 of its width in from both walls: the beads leaning
    # on them read the walls 0.0055 mm further out than the edges do, and
    # nothing in one photo tells which reading is off. Bright beads, fitted
    # whole, are measured halfway between the two; back-lit silhouettes,
    # whose beads beside a wall are off where the bulk is not, on the edges
    # alone, taken to carry a quarter of the difference
    # (SILHOUETTE_WALL_ERR_RATIO). Either way the photo is a warning (phi_err
    # above window.phi_err_max, or the disagreement itself) and phi lies
    # within phi_err.
    x, y, z = synthetic.dense_packing(260, CELL_MM, seed=3)
    x = 0.5 * CELL_MM + (x - 0.5 * CELL_MM) * (1 - 1e-3)
    image, truth = synthetic_rig.render_rig(x, y, 1.0, z, cell_width_mm=CELL_MM, style=style,
                                            px_per_mm=24.0, seed=10, margin_mm=2.0)
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))
    reading = result.diagnostics["look_contraction_x"]
    # The beads read a contraction: the 1e-3 the bed was held in, less at
    # most twice the edges' error (0.057 px a wall at 24 px/mm over 11 mm:
    # 3e-4; a look's own only adds to it, 1-8e-4 here).
    assert reading > 1e-3 - 2 * 3e-4
    assert result.diagnostics["look_scale_applied"] == pytest.approx(weight * reading)
    assert result.status == "warning"
    assert abs(result.phi - truth["phi"]) < result.phi_err
    # The scale's part of phi_err holds the reading kept's share of the
    # disagreement: half of it halfway, a quarter on the edges alone.
    carried = 0.5 if weight else 1.0 / np.hypot(1.0, SILHOUETTE_WALL_ERR_RATIO)
    parts = result.diagnostics["phi_err_parts"]
    assert np.hypot(parts["scale"], parts["look"]) >= 2.0 * result.phi * carried * reading


def test_phi_err_max_is_how_sure_an_ok_photo_must_be(walls_alone_in_doubt):
    # run.toml's window.phi_err_max changes a photo's status, never what is
    # measured: a photo doubtful for its phi_err alone is ok with a limit
    # above it, and a warning naming the key with one below.
    image, _ = _rig_photo("ring", 3.0)
    base = ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0)
    result = process_image(image, base)
    assert walls_alone_in_doubt(result.status, result.error), result.error
    for factor, status in ((2.0, "ok"), (0.5, "warning")):
        config = dataclasses.replace(base, phi_err_max=factor * result.phi_err)
        again = process_image(image, config)
        assert again.status == status, again.error
        assert (again.phi, again.phi_err) == (result.phi, result.phi_err)
    assert again.error.startswith("phi uncertain by") and "window.phi_err_max" in again.error
    with pytest.raises(ValueError, match="phi_err_max must be > 0"):
        ProcessConfig(cell_width_mm=CELL_MM, phi_err_max=0.0)


def test_back_lit_beads_centred_on_their_silhouettes():
    # Under back light each glass bead shows a bright spot that leans toward
    # the camera's axis with the bead's place in the field; fitted with their
    # interiors, the centres were pulled 0.01-0.03 d toward the middle of
    # the photo (phi 1.4-2.7e-3 high on the rig benchmark). On the
    # silhouettes alone they are within the 0.005 d.
    image, truth = _rig_photo("back", 0.0)
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert score["rms_d"] < 0.005
    assert abs(result.phi - truth["phi"]) < 5e-4
    # phi_err covers the error.
    assert abs(result.phi - truth["phi"]) < 2.0 * result.phi_err


def test_keystone_foreshortening_measured_by_contacts_and_reported():
    # Tilted 2 degrees, the cell is foreshortened along y by 1 - cos(2 deg)
    # = 6e-4, which the three lines cannot see; the contacts' stretch is
    # applied, and with ~500 contacts in this small bed it is good only to
    # ~1.3e-3 (0.027 d at the bed's top): a warning that says so, never ok.
    image, truth = _rig_photo("ring", 0.0, keystone_deg=2.0)
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))
    stretch = result.diagnostics["contacts_stretch_y"]
    assert stretch["applied"]
    assert result.status == "warning" and "contacts fix the cell's scale" in result.error
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0


def test_keystone_through_the_lab_camera_model_is_read_from_the_walls():
    # The same tilt through the camera's model (its focal length): the
    # walls' convergence gives the tilt, and the frame is the plane's own.
    # The contacts find no stretch left and none is applied; the heights
    # are right without their ~1.3e-3.
    image, truth = _rig_photo("ring", 0.0, keystone_deg=2.0)
    setup = PhotoSetup(camera=synthetic_rig.camera_model(truth))
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0,
                                                setup=setup))
    faces = result.diagnostics["frame"]["faces"]
    # The walls fix the foreshortening better than the contacts' ~1.3e-3 on
    # this bed (the test above), and the tilt to within its own sigma.
    assert faces["foreshortening_sigma"] < 4e-4
    assert abs(faces["tilt_deg"] - 2.0) < 3.0 * faces["tilt_sigma_deg"]
    assert not result.diagnostics["contacts_stretch_y"]["applied"]
    assert "contacts" not in result.error
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0 and score["rms_d"] < 0.005
    # Left uncorrected, the foreshortening would lower the beads by 6e-4 of
    # their height, 0.005 d at this bed's mean height: less than half of it.
    assert abs(score["bias_d"][1]) < 0.0025
    assert abs(result.phi - truth["phi"]) < min(5e-4, 2.0 * result.phi_err)


def test_lattice_aspect_reads_a_stretch_along_y():
    # A settled packing's contacts, stretched along y by 2e-3 (a 3.6-degree
    # tilt's foreshortening): the fit returns it within its sigma (whose
    # floor is the packings' own anisotropy, growing with the contacts'
    # scatter); unstretched, within the same of zero.
    x, y, _ = synthetic.dense_packing(260, CELL_MM, seed=5)
    plain, sigma, n = lattice_aspect(x, y, 1.0)
    # In true positions the contacts' peak is ~0.001 d wide (their depths).
    fabric = (FABRIC_STRETCH + FABRIC_PER_WIDTH * np.array([0.0, 0.002])) / np.sqrt(n)
    assert n > 300 and fabric[0] <= sigma < 1.5 * fabric[1]
    # This packing's own stretch is -9.0e-4, 1.7 sigma.
    assert abs(plain) < 2 * sigma
    stretched, sigma, _ = lattice_aspect(x, y * 1.002, 1.0)
    assert abs(stretched - 0.002 - plain) < 2e-4


def test_a_back_lit_crystal_whose_beads_the_first_match_turns_down():
    # Back light, turned -2.6 degrees: in a crystalline stretch of this bed
    # the interstices between three beads ring as the beads do and hide
    # them, each bead's silhouette is hidden by its six neighbours, and the
    # first match keeps 167 of the 260 beads (phi 0.56 against 0.89 when
    # nothing more was done). Round after round the hole search finds the
    # beads at the patch's edges; no interstice is taken for a bead, and
    # every bead still missed lies in a hole phi_err counts (here two
    # triangles of three around an interstice): a warning that says so, phi
    # within 2 phi_err of the truth.
    image, truth = _rig_photo("back", -2.6, seed=119)
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    missed = score["n_true"] - score["n_matched"]
    assert score["precision"] == 1.0
    assert missed <= sum(n for _, _, n in result.diagnostics["holes_mm"])
    if missed:
        assert result.status == "warning" and "deeper than a bead" in result.error
    assert abs(result.phi - truth["phi"]) < 2 * result.phi_err


def _hex_rows(rows, per_row, d, y0):
    # A triangular crystal's rows [px], y down the photo from y0, rows
    # alternately shifted by half a bead.
    x = np.concatenate([(0.5 * (k % 2) + np.arange(per_row)) * d for k in range(rows)])
    y = np.concatenate([np.full(per_row, y0 + k * d * np.sqrt(3) / 2) for k in range(rows)])
    return x, y


def test_a_crystal_below_the_bed_is_grown_into_it_and_nothing_else():
    # Spots [px, d = 20] as a back-lit photo gives them: the bed found (4
    # rows) over a crystal of 10 rows whose beads ring too faintly for the
    # bed's core, the crystal's interstices (the centroid of each three
    # touching beads, ringing as beads) and the beads' mirror images in the
    # floor bar a bead below the bottom row, each spot 0.03 d off.
    d, rng = 20.0, np.random.default_rng(4)
    x, y = _hex_rows(14, 12, d, 0.0)
    bed, crystal = y < 3.5 * d, y > 3.5 * d
    tri = []
    for k in range(13):
        upper, lower = np.flatnonzero(np.isclose(y, y[0] + k * d * np.sqrt(3) / 2)), \
            np.flatnonzero(np.isclose(y, y[0] + (k + 1) * d * np.sqrt(3) / 2))
        for i in upper:
            near = lower[np.hypot(x[lower] - x[i], y[lower] - y[i]) < 1.01 * d]
            tri += [((x[i] + x[a] + x[b]) / 3, (y[i] + y[a] + y[b]) / 3)
                    for a, b in zip(near[:-1], near[1:])]
    tri = np.array(tri)
    bottom = np.isclose(y, y.max())
    spots_x = np.r_[x[crystal], tri[:, 0], x[bottom]]
    spots_y = np.r_[y[crystal], tri[:, 1], y[bottom] + d]
    spots_x, spots_y = (v + rng.normal(0, 0.03 * d, v.size) for v in (spots_x, spots_y))
    gx, gy = _frame._grown_down(x[bed], y[bed], spots_x, spots_y, d)
    # Every crystal bead taken, no interstice, no mirror image.
    dist, _ = cKDTree(np.column_stack([x, y])).query(np.column_stack([gx, gy]))
    assert gx.size == x.size and np.all(dist < 0.15 * d)
    # A whole bed with only the floor bar's spots below it stays as it was.
    gx, gy = _frame._grown_down(x, y, np.r_[x[bottom][:-1] + 0.5 * d],
                                np.r_[y[bottom][:-1] + 0.9 * d], d)
    assert gx.size == x.size


@pytest.mark.parametrize("seed,px_per_mm", [(31, 48.0), (32, 26.0)])
def test_a_back_lit_crystal_under_a_disordered_bed_is_in_the_frame(seed, px_per_mm):
    # The paper's cell under back light, the lower half a crystal whose
    # beads ring as faintly as the spots the bed's strength cut drops, and
    # whose interstices outrank them: at 48 px per bead the bed was found
    # without it, the floor a crystal's height up and half the beads lost
    # (recall 0.22; back_lit_crystals.py, seed 31); at 26 (seed 32) the bed
    # lined up along no wall, and once grown the cell's first candidates
    # still missed the crystal (recall 0.60). The whole bed is found; phi
    # within the paper's 1e-3 (the 2-degree keystone's foreshortening, read
    # from a crystal's contacts, is good to ~3e-4).
    x, y, z = synthetic.dense_packing(900, 28.0, seed=seed)
    d = 1.0 + 0.001 * np.random.default_rng(seed).standard_normal(900)
    image, truth = synthetic_rig.render_rig(x, y, d, z, cell_width_mm=28.0, style="back",
                                            px_per_mm=px_per_mm, seed=seed + 1000,
                                            keystone_deg=2.0)
    result = process_image(image, ProcessConfig(cell_width_mm=28.0, bead_count=900))
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert abs(result.phi - truth["phi"]) < 1e-3


@pytest.mark.parametrize("seed,px_per_mm", [(13, 26.0), (5, 26.0), (21, 48.0)])
def test_a_back_lit_crystal_is_found_on_its_beads_not_its_interstices(seed, px_per_mm):
    # Back-lit, a crystal's interstice between three beads rings as the
    # beads do, and its grey is threefold where a bead's is round. Clean rig
    # photos of packings with crystals in the middle of the bed: seed 13 at
    # 26 px per bead was an error (the bed found on the interstices, 302 of
    # its 769 spots), seed 5 a warning with recall 0.11 (the left wall found
    # 0.6 d inside the cell), seed 21 at 48 px a warning with a patch of 86
    # beads missed (recall 0.90). The whole bed is found, phi within the
    # paper's 1e-3.
    x, y, z = synthetic.dense_packing(900, 28.0, seed=seed)
    d = 1.0 + 0.001 * np.random.default_rng(seed).standard_normal(900)
    image, truth = synthetic_rig.render_rig(x, y, d, z, cell_width_mm=28.0, style="back",
                                            px_per_mm=px_per_mm, seed=seed + 1000)
    result = process_image(image, ProcessConfig(cell_width_mm=28.0, bead_count=900))
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert abs(result.phi - truth["phi"]) < 1e-3


@pytest.mark.parametrize("effects", [{"keystone_deg": 2.0, "glare": False}, {"k1": -0.02}])
def test_an_interstice_matched_in_a_hole_gives_way_to_its_three_beads(monkeypatch, effects):
    # Back-lit at 26 px per bead, a packing with a crystal near the floor:
    # where the three beads round an interstice were all missed, the hole
    # search matched the interstice, which filled the hole the three would
    # be found in and went at the end as touching none (six beads missed
    # round two such under a 2-degree keystone, three through a barrel
    # lens). Dropped as soon as it is matched, its beads are found; kept,
    # they are not.
    x, y, z = synthetic.dense_packing(900, 28.0, seed=5)
    d = 1.0 + 0.001 * np.random.default_rng(5).standard_normal(900)
    image, truth = synthetic_rig.render_rig(x, y, d, z, cell_width_mm=28.0, style="back",
                                            px_per_mm=26.0, seed=1005, **effects)
    config = ProcessConfig(cell_width_mm=28.0, bead_count=900)
    result = process_image(image, config)
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert result.diagnostics["rejected"]["interstice"] >= 1
    monkeypatch.setattr(_pipeline, "_new_interstices",
                        lambda grey, before, x, *rest: np.zeros(x.size, dtype=bool))
    kept = process_image(image, config)
    assert synthetic_rig.score_rig(kept.x_mm, kept.y_mm, truth)["recall"] < 1.0


def test_a_wall_line_is_found_past_glints_a_bead_outside_it():
    # The beads against a left wall, one per band a bead tall (their centres
    # half a bead from the face), the bed's beads inward of them, and three
    # glints in the wall linked to the bed a bead further out: the line with
    # three of twenty extremes beyond it is the wall's (with none allowed
    # beyond but one, no line was found). So is a ring-lit floor's under the
    # bottom row of twelve, three of whose beads' reflections in the floor
    # bar joined the bed a bead below it.
    d = 24.0
    rng = np.random.default_rng(0)
    along = np.arange(20) * d + 5.0
    wall = 0.5 * d + 0.02 * d * rng.standard_normal(20)
    inner = wall + d + rng.uniform(0.2, 4.0, 20) * d
    glints = wall[[4, 9, 13]] - 1.07 * d
    y = np.r_[along, along, along[[4, 9, 13]] + 0.3 * d]
    x = np.r_[wall, inner, glints]
    slope, intercept, count, t, s = _envelope(y, x, d, -1)
    # The 17 bands whose extreme is a wall bead, every one within the
    # inliers' 0.1 d (their scatter is 0.02 d).
    assert count == 17
    assert abs(slope) < 0.01 and abs(intercept - 0.5 * d) < 0.1 * d
    row = np.arange(12) * d + 5.0
    bottom = 300.0 + 0.02 * d * rng.standard_normal(12)
    above = bottom - d - rng.uniform(0.2, 4.0, 12) * d
    seen = np.r_[bottom, above, bottom[[2, 7, 8]] + 1.0 * d]
    along = np.r_[row, row, row[[2, 7, 8]] + 0.3 * d]
    slope, intercept, count, t, s = _envelope(along, seen, d, +1, slope=0.0)
    # The 9 bands whose extreme is a bottom bead.
    assert count == 9 and abs(intercept - 300.0) < 0.1 * d


@pytest.mark.parametrize("seed,rotation,style", [(107, -2.7, "back"), (116, -0.6, "back"),
                                                 (1101, 0.0, "back"), (1113, -1.3, "back"),
                                                 (2, -2.7542, "ring")])
def test_small_cell_with_glints_beside_the_faces_is_measured(seed, rotation, style):
    # A 12 mm cell at 24 px per bead. Back light: glints in a wall a bead
    # outside its face joined the bed. Two or three hid the wall's line at
    # the true bead size (seeds 107, 116); a column of five made a line of
    # their own, 13.2 beads from the other wall in a cell 12 wide (1101,
    # 1113). Ring light: three bottom beads' reflections in the floor bar,
    # a bead below them, hid the floor (2; within 1e-3 degrees of that turn
    # they stay out of the bed). Each was "no cell found". The beads are
    # found and phi within the photo's uncertainty.
    image, truth = _rig_photo(style, rotation, seed=seed)
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0,
                                                bead_count=260))
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert score["rms_d"] < 0.005
    assert abs(result.phi - truth["phi"]) < 2 * result.phi_err


@pytest.mark.parametrize("polarity,plate,beads", [(-1, 0.06, (0.2, 0.47)),
                                                  (+1, 0.80, (0.05, 0.45))])
def test_profiles_with_a_bead_across_them_are_told_from_the_plates_level(polarity, plate,
                                                                          beads):
    # Levels beyond the edge along a face 550 px long, 1.5 px apart: the plate
    # with a slow trend of the light (sd 2e-3 of noise), a column of beads
    # leaning on the wall across 40% of the profiles (bright beads under
    # front light, dark under back light), and a few of their shadows on the
    # plate, 0.025 to its other side. Every bead is told, and at 5 sigmas of
    # noise no plate profile (2.9e-7 of them by chance), shadows kept.
    rng = np.random.default_rng(4)
    t = np.arange(0.0, 550.0, 1.5)
    level = plate + 0.01 * (t / 550.0) + 0.002 * rng.standard_normal(t.size)
    across = (t > 200.0) & (t < 420.0)
    level[across] = rng.uniform(*beads, across.sum())
    level[np.flatnonzero(~across)[::40]] = plate + polarity * 0.025
    assert np.array_equal(_bead_across(level, t, polarity), across)


def test_a_wall_lined_by_beads_the_candidates_miss_is_placed_beside_them():
    # The bundled sample's cell (12 mm, 180 beads, 26 px per mm) as a rig
    # photographs it (`tapbed synth --renderer rig`: the photo's seed is the
    # one it draws for tap 27 of the run of seed 12), from the DEM's bed of
    # tap 27 of nu50hz_g10.0: a column of eight beads leaning on the left
    # wall that the bed's candidates miss. The edge points beside them, taken
    # as clean, lay a px outward and placed the left face 0.75 px out at the
    # floor (the scale 2.5e-3 high, phi 2.3e-3). Told by the plate's level
    # beyond the edge, they are left out: the face 0.20 px out at the floor,
    # where the bed hides most of it, and 0.07 px at the bed's top; phi
    # 7.6e-4 high. Bounds: 0.3 px, one sigma of the face's extrapolation to
    # the floor (its ~130 points span the 200 px above the bed with 0.13 px
    # of scatter that correlates over a bead's 26 px: ~8 independent ones,
    # a slope good to 0.13 / sqrt(8) / (200 / sqrt(12)) = 8e-4, over the
    # ~400 px down to the floor 0.3 px); the 0.75 px before is 2.5 of them.
    # phi: the paper's resolution of phi from images, 1e-3.
    root = Path(__file__).resolve().parents[2] / "sample_data" / "experiment" / "nu50hz_g10.0"
    with np.load(root / "truth" / "sim" / "snapshots" / "tap_000027.npz") as snap:
        x, y, d = snap["x"], snap["y"], snap["d"]
    image, truth = synthetic_rig.render_rig(x, y, d, cell_width_mm=CELL_MM, style="front",
                                            px_per_mm=26.0, seed=3144988546, margin_mm=2.0,
                                            gap_mm=1.15)
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0,
                                                bead_count=180, px_per_mm=26.0))
    h = np.asarray(result.diagnostics["homography"])
    corner = h @ [0.0, 0.0, 1.0]
    true_left = np.asarray(truth["corners_px"])[0, 0]
    assert abs(corner[0] / corner[2] - true_left) < 0.3
    assert abs(result.phi - truth["phi"]) < 1e-3


def test_a_match_under_the_bottom_row_neither_tilts_the_floor_nor_counts(tmp_path):
    # The bundled sample's frozen crystal (nu50hz_g03.0, tap 26) as the
    # sample once drew it, a lamp and looks of its own for every tap (the
    # tap's seed for the whole rig; the photo the same to the byte): a glint
    # a bead under its bottom row was matched as a bead, fitted with the row
    # for the floor, which came out tilted, and the photo was an error ("the
    # floor found is not the face the beads touch", -1.04 d). The floor is
    # fitted trimmed, what lies under it dropped: every bead of the 180 and
    # phi within the run's phi_err_max of the truth. The glints (two, of 0.1
    # a bead's contrast) now go before the floor's fit, as faint matches.
    from tapbed.synth import _PHOTO, _seed_int

    root = Path(__file__).resolve().parents[2] / "sample_data" / "experiment" / "nu50hz_g03.0"
    truth = pd.read_csv(root / "truth" / "phi.csv").set_index("tap")["phi"]
    seed = json.loads((root / "truth" / "synth.json").read_text())["settings"]["seed"]
    with np.load(root / "truth" / "sim" / "snapshots" / "tap_000026.npz") as snap:
        x, y, d = snap["x"], snap["y"], snap["d"]
    image, drawn = synthetic_rig.render_rig(x, y, d, cell_width_mm=CELL_MM, style="front",
                                            px_per_mm=26.0, seed=_seed_int(seed, 26, _PHOTO),
                                            margin_mm=2.0, nominal_d_mm=1.0, gap_mm=1.15)
    drawn["jpeg_quality"] = 90
    path = tmp_path / "tap_000026.jpg"
    synthetic.write_photo(path, image, drawn)
    result = process_photo(path, ProcessConfig(
        cell_width_mm=CELL_MM, margin_mm=2.0, bead_count=180, px_per_mm=26.0,
        phi_err_max=1e-3))
    assert result.status != "error", result.error
    rejected = result.diagnostics["rejected"]
    assert rejected["faint"] + rejected["below_floor"] >= 1
    assert result.x_mm.size == 180
    assert abs(result.phi - truth[26]) < 1e-3


def test_a_stretch_applied_on_its_significance_alone_is_uncertain_by_half_of_it(monkeypatch):
    # A ring-lit 12 mm cell at 24 px per bead, square to the camera: its
    # packing's contacts read a stretch along y of -1.9e-3 at 1.4 sigmas
    # (at 3 sigmas when the stretch's floor was the packings' true
    # positions' anisotropy alone, `_frame.FABRIC_STRETCH`). Let a stretch
    # count from 1.2 sigmas: applied, phi comes out 1.6e-3 low (1.3 phi_err
    # were the stretch's part its sigma alone). A fluke undone costs phi the
    # whole stretch: half of it is taken in, and phi is within two phi_err.
    monkeypatch.setattr(_pipeline, "STRETCH_SIGNIFICANT", 1.2)
    image, truth = _rig_photo("ring", 0.24876732149455005, seed=17)
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0,
                                                bead_count=260))
    stretch = result.diagnostics["contacts_stretch_y"]
    assert result.diagnostics["frame"]["faces"]["walls_converge_deg"] < KEYSTONE_WARN_DEG
    assert stretch["applied"] and abs(stretch["value"]) > 1.2 * stretch["sigma"]
    part = result.diagnostics["phi_err_parts"]["stretch"]
    # The same arithmetic, to its rounding.
    assert part == pytest.approx(result.phi * np.hypot(stretch["sigma"], 0.5 * stretch["value"]),
                                 rel=1e-12)
    assert abs(result.phi - truth["phi"]) < 2 * result.phi_err


@pytest.mark.parametrize("noise", [0.5, 0.1])
def test_a_beads_mirror_image_in_a_face_is_no_bead_of_the_bed(noise):
    # Ring light on a 12 mm cell turned 1 degree, photographed with half and
    # a tenth of the rig renderer's shot noise (a camera with a larger full
    # well): the beads' mirror images in the floor bar and the left wall
    # ring as coherently as beads once the noise no longer blurs them, and
    # 26 of them joined the bed, 13 beads wide: no cell found. Their
    # contrast is a few percent of a bead's. The bed holds no spot outside
    # the cell's faces (0.25 d: a candidate's error), and the photo is
    # measured.
    image, truth = _rig_photo("ring", 1.0, seed=32, noise=noise)
    bed = find_bed(to_grey(image), 24.0)
    x_mm, y_mm = synthetic_rig.photo_to_cell(truth, bed.x, bed.y)
    assert np.all((x_mm > 0.25) & (x_mm < CELL_MM - 0.25) & (y_mm > 0.25))
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0,
                                                bead_count=260))
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert abs(result.phi - truth["phi"]) < 2 * result.phi_err


def test_a_small_cells_scale_is_no_surer_than_its_walls_edges():
    # Back light on a 12 mm cell at 24 px per bead: the walls came out 0.09
    # px too near apart (phi 8.6e-4 low), and the beads leaning on them,
    # their silhouettes' centres drawn off the walls, agreed. On the edge
    # points' scatter alone (0.01 px a wall) the photo was ok. Each wall is
    # placed no better than WALL_EDGE_ERR_PX: the
    # scale's part of phi_err is 2 phi sqrt(2) WALL_EDGE_ERR_PX / 288 px
    # (4.8e-4), and phi_err covers the error at two sigma, the paper's
    # +-0.001 that the default window.phi_err_max of 5e-4 asks of an ok
    # photo (this one's phi_err lies a hair either side of it).
    image, truth = _rig_photo("back", 1.0, seed=22)
    config = ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0, bead_count=260)
    result = process_image(image, config)
    scale = result.diagnostics["phi_err_parts"]["scale"]
    expected = 2 * result.phi * np.sqrt(2) * WALL_EDGE_ERR_PX / (CELL_MM * result.px_per_mm)
    # Both walls at the floor: the same arithmetic, to its rounding.
    assert scale == pytest.approx(expected, rel=1e-12)
    assert abs(result.phi - truth["phi"]) < 2 * result.phi_err
    assert (result.status == "ok") == (result.phi_err <= config.phi_err_max)


def test_a_bead_size_guessed_from_the_outer_edges_that_fails_the_checks_is_dropped():
    # Front light on a 12 mm cell at 24 px per bead: the spacing of the
    # spots within the photo's outermost edges guessed the beads at 28 px,
    # and at that size the dark gaps between the beads made a bed the cell's
    # width. The beads found in its frame failed the bead-size check (0.88
    # mm across). Without that guess, the photo's own spots give the size:
    # every bead found, phi within its error bar.
    image, truth = _rig_photo("front", 0.82, seed=0)
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0,
                                                bead_count=260))
    # The walls place the scale to ~3e-4 (WALL_EDGE_ERR_PX over 288 px); the
    # guess was 17% off.
    assert result.px_per_mm == pytest.approx(24.0, rel=1e-3)
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert abs(result.phi - truth["phi"]) < 2 * result.phi_err


def test_faces_few_beads_lie_along_give_no_cell_rather_than_a_wrong_one():
    # Ring light, 26 px per bead, every effect at once, a packing of its
    # own: the bed the bead size gave lined up along the walls and floor
    # only through 4-5 of its 28-30 extremes, with several beyond, and the
    # cell found from those lines was not the cell (recall 0.08, a warning).
    # A line with more than one beyond it must hold a third of the
    # extremes: no cell, or the right one.
    image, truth = _paper_rig_photo("ring", 51, rotation_deg=3.0, keystone_deg=2.0, k1=-0.02,
                                    jpeg_quality=60)
    try:
        result = process_image(image, ProcessConfig(cell_width_mm=28.0, bead_count=900))
    except PhotoError as err:
        assert "no cell found" in str(err)
        return
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] > 0.99 and score["precision"] > 0.99
