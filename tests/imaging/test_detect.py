"""Photos -> centroids -> phi, round trips through imaging.synthetic.

Tolerances. The issue's goals (centroid rms <= 0.003 d, |phi error| <=
2e-4) are for the full 28 mm, 900-bead cell and are measured by
benchmarks/imaging_accuracy.py. These scenes hold ~150 beads, so the mean
bead the fit uses is stacked from 6x fewer beads (its noise sqrt(6) = 2.4x
larger) and the walls are 6x shorter; the tests ask for
- centroid rms <= 0.005 d (0.13 px at 26 px per bead),
- |phi error| <= 1e-3, the paper's stated resolution (a wall found 0.05 px
  off over the 260 px between walls already moves phi by ~4e-4),
- recall = precision = 1 (a match within d/4).
"""

import cv2
import numpy as np
import pytest
from scipy import stats

from imaging import (PhotoError, ProcessConfig, draw_overlay, measurement_window, packing_fraction,
                     process_image, process_photo, synthetic, write_overlay)
from imaging._pipeline import (PHI_LOOSEST, SQUARE_CENTROID_ERR_D, _missed_in_holes,
                               phi_uncertainty)

CONFIG = ProcessConfig(cell_width_mm=10.0, margin_mm=2.0)
RMS_D = 0.005
PHI_TOL = 1e-3


def check(image, truth, config=CONFIG):
    result = process_image(image, config)
    score = synthetic.score_detection(result.x_px, result.y_px, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0, score
    assert score["rms_d"] <= RMS_D, score
    assert abs(result.phi - truth["phi"]) <= PHI_TOL
    return result, score


@pytest.mark.parametrize("style", synthetic.STYLES)
def test_round_trip_each_style(photo, style):
    image, truth = photo(style=style)
    assert image.shape[0] != image.shape[1]  # an x/y swap cannot pass
    result, _ = check(image, truth)
    assert result.px_per_mm == pytest.approx(26.0, rel=1e-3)
    np.testing.assert_allclose(result.x_mm, (result.x_px - result.diagnostics["cell_left_px"])
                               / result.px_per_mm)
    assert result.diagnostics["n_candidates"] >= result.n_beads


@pytest.mark.parametrize("px_per_mm", [48.0, 88.0])
def test_round_trip_larger_beads(photo, px_per_mm):
    # Fewer beads keep the photo small; the bound in d is the same.
    check(*photo(style="back", px_per_mm=px_per_mm, n=70, width=8.0),
          ProcessConfig(cell_width_mm=8.0, margin_mm=2.0))


def test_overlaps_of_a_tenth_of_a_bead(photo):
    # A 1.44 d gap lets projections overlap by up to 0.10 d.
    check(*photo(style="front", gap=1.44, seed=4))


def test_back_light_over_a_large_crystalline_bed():
    # Under back light the bright vacancies and gaps of a bed ring with the
    # other sign, as strongly as the beads: in this photo (900 beads at 48
    # px per bead, the benchmark's own) the sign of the strongest ring
    # responses was theirs and every bead was lost. The beads' sign must win.
    x, y, z = synthetic.dense_packing(900, 28.0, seed=21)
    image, truth = synthetic.render(x, y, 1.0, 28.0, z_mm=z, style="back", px_per_mm=48.0,
                                    seed=1021)
    result = process_image(image, ProcessConfig(cell_width_mm=28.0))
    assert result.diagnostics["polarity"] == "dark beads"
    score = synthetic.score_detection(result.x_px, result.y_px, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0, score


def _dim(image, truth, k, factor):
    # Bead k's contrast against the dark gaps around it (under ring light),
    # times factor.
    h, w = image.shape
    rows, cols = np.mgrid[0:h, 0:w]
    dist = np.hypot(cols - truth["x_px"][k], rows - truth["y_px"][k]) / truth["px_per_mm"]
    disc = dist < 0.55
    dark = np.percentile(image[dist < 1.5], 5)
    out = image.astype(float)
    out[disc] = dark + factor * (out[disc] - dark)
    return np.clip(out, 0, 255).astype(image.dtype)


def test_dim_bead_in_the_bed_is_found_and_an_empty_hole_stays_empty(photo):
    # A bead with 45% of the others' contrast (ring light, a bead deep in the
    # gap) is too faint for the first rounds but fills a hole they leave; a
    # bead taken out leaves a hole that must stay empty.
    image, truth = photo(style="ring")
    y_mm = np.array(truth["y_mm"])
    k_dim, k_gone = np.argmin(np.abs(y_mm - 3.0)), np.argmin(np.abs(y_mm - 6.0))
    image = _dim(image, truth, k_dim, 0.45)
    image = _dim(image, truth, k_gone, 0.0)
    keep = np.arange(len(y_mm)) != k_gone
    truth = dict(truth, **{key: list(np.asarray(truth[key])[keep])
                           for key in ("x_px", "y_px", "x_mm", "y_mm")})
    truth["phi"] = packing_fraction(np.array(truth["x_mm"]), np.array(truth["y_mm"]), 1.0,
                                    truth["window_mm"])
    check(image, truth)


@pytest.mark.parametrize("seed", [1, 2])
def test_light_falling_off_does_not_pull_beads_together(seed):
    # Vignetting and a lamp gradient make every bead brighter on the side
    # toward the middle of the photo; left in, that slope pulls each fit
    # inward and the whole pattern contracts. A uniform contraction by s
    # raises the number density by 2 s and so phi by ~1.6 s: |s| <= 2.5e-4
    # keeps that within 4e-4 (left in, the light gives 4.6e-4 to 1e-3).
    x, y, z = synthetic.dense_packing(150, 10.0, seed=seed)
    image, truth = synthetic.render(x, y, 1.0, 10.0, z_mm=z, style="front", seed=100 + seed,
                                    margin_mm=2.0, vignetting=0.4, gradient=0.3)
    result = process_image(image, CONFIG)
    tx, ty = np.array(truth["x_px"]), np.array(truth["y_px"])
    j = np.argmin(np.hypot(result.x_px[:, None] - tx, result.y_px[:, None] - ty), axis=1)
    h, w = image.shape
    for found, true, middle in ((result.x_px, tx[j], w / 2), (result.y_px, ty[j], h / 2)):
        scale = np.polyfit(true - middle, found - true, 1)[0]
        assert abs(scale) <= 2.5e-4


def test_sixteen_bit_tiff_and_jpeg_files(photo, tmp_path):
    image, truth = photo(style="back", bit_depth=16)
    synthetic.write_photo(tmp_path / "a.tif", image, truth)
    image, truth_j = photo(style="ring")
    synthetic.write_photo(tmp_path / "b.jpg", image, truth_j)
    for name, t in (("a.tif", truth), ("b.jpg", truth_j)):
        result = process_photo(tmp_path / name, CONFIG)
        assert result.status == "ok", result.error
        score = synthetic.score_detection(result.x_px, result.y_px, t)
        assert score["recall"] == 1.0 and score["rms_d"] <= RMS_D
    assert process_photo(tmp_path / "a.tif", CONFIG).diagnostics["bit_depth"] == 16


def _uniform_p(values):
    return stats.kstest(np.mod(values, 1.0), "uniform").pvalue


def test_no_pixel_locking():
    # ~400 beads of a fully random packing (no lattice, whose rows would
    # share subpixel phases) at random subpixel phases. Locked centroids
    # pile up near integer pixels; the KS test has power against that far
    # beyond p = 1e-3 with 400 samples, and a fair detector fails it once in
    # a thousand.
    x, y, z = synthetic.dense_packing(400, 20.0, crystal_fraction=0.0, seed=7)
    image, truth = synthetic.render(x, y, 1.0, 20.0, z_mm=z, style="front", seed=8,
                                    margin_mm=2.0)
    assert _uniform_p(truth["x_px"]) > 1e-3 and _uniform_p(truth["y_px"]) > 1e-3
    result = process_image(image, ProcessConfig(cell_width_mm=20.0, margin_mm=2.0))
    assert result.n_beads == 400
    assert _uniform_p(result.x_px) > 1e-3
    assert _uniform_p(result.y_px) > 1e-3
    # The case that must fail: the same centroids pulled 30% of the way to
    # the nearest pixel centre (mild locking).
    locked = result.x_px + 0.3 * (np.rint(result.x_px) - result.x_px)
    assert _uniform_p(locked) < 1e-3


def _square_stacks():
    # 12 x 14 beads on a square lattice in a 12 mm cell: a column of beads
    # stacked straight up against each wall (as settled beds often hold),
    # whose frame -> bead edges are as strong as the walls' own.
    i, j = np.meshgrid(np.arange(12), np.arange(14))
    return 0.5 + i.ravel(), 0.5 + j.ravel(), None


def _crystal_under_a_disordered_layer():
    # A triangular crystal with a random layer poured on it: the tops of the
    # crystal's last row face more gap than the other rows' tops and draw a
    # straight edge of the floor's sign stronger than the floor's.
    return synthetic.dense_packing(180, 12.0, crystal_fraction=0.5, vacancy_fraction=0.0,
                                   seed=8)


@pytest.mark.parametrize("bed", [_square_stacks, _crystal_under_a_disordered_layer])
def test_cell_edges_beside_a_crystalline_bed(bed):
    # Before the walls and floor were taken as the outermost edges, the first
    # bed put both walls on bead columns several beads inside and the second
    # the floor on a crystal row 202 px (9 rows) up.
    x, y, z = bed()
    image, truth = synthetic.render(x, y, 1.0, 12.0, z_mm=z, style="front", px_per_mm=26.0,
                                    seed=8, margin_mm=2.0)
    result = process_image(image, ProcessConfig(cell_width_mm=12.0, margin_mm=2.0,
                                                px_per_mm=26.0))
    # The refined edges are centroids of a blurred step (sigma 1.06 px) over
    # >= 20 clean lines: a few hundredths of a px from noise, ~0.1 px from
    # the tails of nearby bead edges; 0.3 px leaves room for both. An edge
    # on a bead row or column instead is 0.5 d = 13 px or more off.
    for name in ("cell_left_px", "cell_right_px", "floor_px"):
        assert result.diagnostics[name] == pytest.approx(truth[name], abs=0.3), name
    # 0.3 px at each wall over the 312 px between them.
    assert result.px_per_mm == pytest.approx(26.0, rel=0.6 / 312)
    assert result.n_beads == len(x)


def test_scale_checks(photo):
    image, _ = photo(style="back")
    wrong_camera = ProcessConfig(cell_width_mm=10.0, margin_mm=2.0, px_per_mm=26.0 * 1.03)
    with pytest.raises(PhotoError, match=r"disagrees with camera.px_per_mm .* \+?-2\.9"):
        process_image(image, wrong_camera)
    assert process_image(image, ProcessConfig(cell_width_mm=10.0, margin_mm=2.0,
                                              px_per_mm=26.0 * 1.003)).status == "ok"
    # A cell said to be 10% wider than it is: the scale 10% small, the beads
    # 10% large. Their size is read as the median neighbour distance, which
    # in a bed of touching and near-touching beads lies within ~4% of d:
    # 1.1 mm x (0.96-1.04), 1.05-1.14 mm.
    with pytest.raises(PhotoError, match=r"beads look 1\.(0[5-9]|1[0-4])\d* mm across"):
        process_image(image, ProcessConfig(cell_width_mm=11.0, margin_mm=2.0))


def test_empty_cell_and_no_cell(tmp_path):
    empty, _ = synthetic.render(np.empty(0), np.empty(0), 1.0, 10.0, seed=1)
    with pytest.raises(PhotoError, match="no beads"):
        process_image(empty, CONFIG)
    rng = np.random.default_rng(0)
    texture = (rng.random((300, 400)) * 255).astype(np.uint8)
    with pytest.raises(PhotoError, match="no cell walls"):
        process_image(texture, CONFIG)


def test_bad_photo_is_a_result_not_an_exception(tmp_path):
    (tmp_path / "broken.png").write_bytes(b"not a png")
    result = process_photo(tmp_path / "broken.png", CONFIG)
    assert result.status == "error" and "broken.png" in result.error
    assert np.isnan(result.phi) and result.n_beads == 0


def test_real_photos_give_a_clear_report():
    # Neither is a photo of our cell (see data/real_images/README.md):
    # loading must work and the outcome be one clear line, never a crash.
    from pathlib import Path
    folder = Path(__file__).resolve().parent / "data" / "real_images"
    photos = sorted(folder.glob("*.jpg")) + sorted(folder.glob("*.png"))
    assert len(photos) == 2
    for path in photos:
        result = process_photo(path, ProcessConfig(cell_width_mm=28.0))
        assert result.status in ("ok", "error")
        assert "\n" not in result.error
        if result.status == "error":
            assert path.name in result.error


def test_overlay(photo, tmp_path):
    image, _ = photo(style="ring")
    result = process_image(image, CONFIG)
    out = draw_overlay(image, result, max_width=200)
    assert out.shape[1] == 200 and out.shape[2] == 3
    path = write_overlay(tmp_path / "o" / "a.png", image, result)
    assert cv2.imread(str(path)).shape[:2] == image.shape
    failed = process_photo(tmp_path / "missing.png", CONFIG)
    assert draw_overlay(image, failed).shape[:2] == image.shape


def test_phi_err_centroid_term_per_path(photo):
    # Unconfigured, phi_err assumes the centroid error of the path the photo
    # took: a photo cropped to a square cell the plain path's
    # SQUARE_CENTROID_ERR_D (its benchmark rms reaches 0.0026 d); one given
    # explicitly replaces it, the term scaling with it.
    image, _ = photo("front")
    own = process_image(image, ProcessConfig(cell_width_mm=10.0, margin_mm=2.0))
    assert own.diagnostics["geometry"] == "square"
    given = process_image(image, ProcessConfig(cell_width_mm=10.0, margin_mm=2.0,
                                               centroid_err_d=0.01))
    ratio = given.diagnostics["phi_err_parts"]["centroids"] / own.diagnostics[
        "phi_err_parts"]["centroids"]
    assert ratio == pytest.approx(0.01 / SQUARE_CENTROID_ERR_D)
    assert given.phi_err > own.phi_err


def test_centroid_part_of_phi_err_is_the_scatter_of_phi_under_centroid_errors():
    # Beads displaced at random, isotropically, by an rms error of
    # centroid_err_d over both axes (the benchmarks' figure): phi in the
    # same window scatters by phi_err's centroid part, each window edge
    # seeing one axis's share. 1000 draws give the sd to 2.2%; 7% is three
    # of those.
    x, y, _ = synthetic.dense_packing(260, 12.0, seed=4)
    config = ProcessConfig(cell_width_mm=12.0, margin_mm=2.0)
    window = measurement_window(x, y, 1.0, 12.0, 2.0)
    phi = packing_fraction(x, y, 1.0, window)
    err_d = 0.01
    part = phi_uncertainty(x, y, config, window, phi, 0.0, 0.0, 0.0, err_d)[1]["centroids"]
    rng = np.random.default_rng(6)
    draws = [packing_fraction(x + dx, y + dy, 1.0, window)
             for dx, dy in err_d / np.sqrt(2) * rng.standard_normal((1000, 2, x.size))]
    assert np.std(draws) == pytest.approx(part, rel=0.07)


def test_an_ambiguous_free_surface_enters_phi_err():
    # The window's top is the lowest of the 2 d columns' highest beads. A
    # bed whose column 4-6 mm has lost its top row but for one bead just
    # inside its edge: a centroid error moves that bead to the next column
    # and the top down a row, so phi_err carries the change (and none when
    # the bead sits mid-column).
    rows = 12
    x = np.tile(np.arange(12) + 0.5, rows)
    y = np.repeat(0.5 + 0.9 * np.arange(rows), 12)
    top = y == y.max()
    lost = top & (x > 4.0) & (x < 6.0)
    config = ProcessConfig(cell_width_mm=12.0, margin_mm=2.0)
    parts = {}
    for at in (4.001, 5.0):
        bx, by = np.r_[x[~lost], at], np.r_[y[~lost], y.max()]
        window = measurement_window(bx, by, 1.0, 12.0, 2.0)
        phi = packing_fraction(bx, by, 1.0, window)
        parts[at] = phi_uncertainty(bx, by, config, window, phi, 0.0, 0.0, 0.0, 0.0025)[1]
    assert parts[5.0]["surface"] == 0.0
    # The top drops a row, 0.9 mm of a window ~8 mm tall: phi by 8e-4 here,
    # above the warning's 5e-4.
    assert parts[4.001]["surface"] > 5e-4


def test_beads_missed_in_holes_are_counted_in_phi_err():
    # A hexagonal bed of 1 mm beads in a 12 mm cell (rows of 12 and 11 in
    # turn: no room for a bead at the walls), three beads missed around an
    # interstice and, apart from them, one alone: the cluster's hole is
    # found where it is, with three beads, and phi_err takes in their area
    # over the window's. The lone bead's hole is one a vacancy leaves too,
    # and a whole bed has none: no part.
    rows = [np.arange(12) + 0.5 if k % 2 == 0 else np.arange(11) + 1.0 for k in range(18)]
    x = np.concatenate(rows)
    y = np.concatenate([np.full(r.size, 0.5 + np.sqrt(3) / 2 * k) for k, r in enumerate(rows)])
    config = ProcessConfig(cell_width_mm=12.0, margin_mm=2.0)
    window = measurement_window(x, y, 1.0, 12.0, 2.0)
    assert _missed_in_holes(x, y, config) == []

    def at(u, v):
        return int(np.argmin(np.hypot(x - u, y - v)))

    height = np.sqrt(3) / 2
    one = at(4.5, 0.5 + 6 * height)
    three = [at(7.5, 0.5 + 10 * height), at(8.5, 0.5 + 10 * height),
             at(8.0, 0.5 + 11 * height)]
    gone = np.zeros(x.size, dtype=bool)
    gone[[one, *three]] = True
    holes = _missed_in_holes(x[~gone], y[~gone], config)
    assert [n for _, _, n in holes] == [3]
    # Where the three were, to the grid's 0.1 d and a half.
    assert np.hypot(holes[0][0] - np.mean(x[three]), holes[0][1] - np.mean(y[three])) < 0.15
    area = (window[1] - window[0]) * (window[3] - window[2])
    phi = packing_fraction(x[~gone], y[~gone], 1.0, window)
    _, parts = phi_uncertainty(x[~gone], y[~gone], config, window, phi, 0.0, 0.0, 0.0, 0.0025,
                               holes_mm=holes)
    assert parts["holes"] == pytest.approx(3 * np.pi / 4 / area)
    assert "holes" not in phi_uncertainty(x, y, config, window, phi, 0.0, 0.0, 0.0, 0.0025)[1]


def test_a_window_looser_than_any_settled_bed_is_uncertain_by_the_shortfall():
    # Beads on a square lattice 1.15 d apart cover pi / 4 / 1.15^2 = 0.594
    # of the window: no settled bed is that loose, so beads were missed and
    # phi_err takes in at least the shortfall. A hexagonal bed (0.907) has
    # no such part.
    config = ProcessConfig(cell_width_mm=12.0, margin_mm=2.0)
    parts = {}
    for name, (x, y) in {
            "square": (np.tile(0.5 + 1.15 * np.arange(10), 12),
                       np.repeat(0.5 + 1.15 * np.arange(12), 10)),
            "hexagonal": ((np.arange(11) + 0.5 + 0.5 * (np.arange(16)[:, None] % 2)).ravel(),
                          np.repeat(0.5 + np.sqrt(3) / 2 * np.arange(16), 11))}.items():
        window = measurement_window(x, y, 1.0, 12.0, 2.0)
        phi = packing_fraction(x, y, 1.0, window)
        phi_err, parts[name] = phi_uncertainty(x, y, config, window, phi, 0.0, 0.0, 0.0, 0.0025)
        if name == "square":
            assert phi < PHI_LOOSEST - 0.1
            assert parts[name]["loose"] == pytest.approx(PHI_LOOSEST - phi)
            assert phi_err >= PHI_LOOSEST - phi
    assert "loose" not in parts["hexagonal"]
