"""imaging.synthetic: reproducible photos whose ground truth matches what is drawn."""

import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

from imaging import load_photo, synthetic


def test_same_seed_same_photo_other_seed_other_noise(photo):
    a, ta = photo(seed=3)
    b, tb = photo(seed=3)
    assert np.array_equal(a, b) and ta == tb
    x, y, z = synthetic.dense_packing(150, 10.0, seed=3)
    c, _ = synthetic.render(x, y, 1.0, 10.0, z_mm=z, seed=104, margin_mm=2.0)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("style", synthetic.STYLES)
def test_truth_is_where_the_beads_are_drawn(photo, style):
    # Without noise, blur, dust or light fall-off an isolated bead's centre is
    # the centroid of its contrast (back and ring light are point-symmetric)
    # or of its silhouette (the front lamp shades one side: threshold 6
    # levels above the back plate, so a rim pixel counts at ~5-10% coverage
    # on either side). 8-bit levels and the anti-aliased rim move either by
    # < 0.05 px.
    # The bead sits clear of walls and floor at a fractional pixel position.
    image, truth = synthetic.render([4.37], [3.21], 1.0, 10.0, style=style, px_per_mm=26.0,
                                    noise=0.0, blur_px=0.0, n_dust=0, gradient=0.0,
                                    vignetting=0.0, seed=2,
                                    jpeg_quality=100 if style == "ring" else None)
    grey = image.astype(float)
    x0, y0 = truth["x_px"][0], truth["y_px"][0]
    r = 0.5 * truth["px_per_mm"]
    rows, cols = np.mgrid[:grey.shape[0], :grey.shape[1]]
    dist = np.hypot(cols - x0, rows - y0)
    background = np.median(grey[(dist > r + 3) & (dist < r + 6)])
    if style == "front":
        w = (grey > background + 6) & (dist < r + 2)
    else:
        w = np.abs(grey - background) * (dist < r + 2)
    assert abs((w * cols).sum() / w.sum() - x0) < 0.05
    assert abs((w * rows).sum() / w.sum() - y0) < 0.05


def test_truth_px_and_mm_agree_and_the_image_is_not_square(photo):
    image, truth = photo()
    s = truth["px_per_mm"]
    assert image.shape[0] != image.shape[1]
    assert list(image.shape) == truth["image_shape"]
    np.testing.assert_allclose(truth["x_px"], truth["cell_left_px"] + s * np.array(truth["x_mm"]))
    np.testing.assert_allclose(truth["y_px"], truth["floor_px"] - s * np.array(truth["y_mm"]))
    assert truth["cell_right_px"] - truth["cell_left_px"] == pytest.approx(10.0 * s)
    assert 0.7 < truth["phi"] < 0.95


def test_bit_depth_and_jpeg(photo):
    image8, _ = photo(bit_depth=8)
    image16, _ = photo(bit_depth=16)
    assert image8.dtype == np.uint8 and image16.dtype == np.uint16
    # Same scene: the 16-bit photo is the 8-bit one with 256x finer steps.
    assert abs(image16.astype(float) / 257 - image8).mean() < 1.0
    with pytest.raises(ValueError, match="8-bit only"):
        photo(style="ring", bit_depth=16)
    with pytest.raises(ValueError, match="style"):
        photo(style="sepia")


@pytest.mark.parametrize("name,bits", [("a.png", 8), ("b.tif", 16), ("c.jpg", 8)])
def test_write_photo_round_trip(photo, tmp_path, name, bits):
    image, truth = photo(bit_depth=bits, style="ring" if name.endswith("jpg") else "back")
    truth_path = synthetic.write_photo(tmp_path / name, image, truth)
    assert truth_path.name == f"{name.split('.')[0]}.truth.json"
    assert json.loads(truth_path.read_text())["x_px"] == truth["x_px"]
    grey, depth = load_photo(tmp_path / name)
    assert depth == bits and grey.shape == image.shape
    # Lossless formats come back exactly; JPEG re-encoding at the render's
    # quality changes pixels by a few levels at most on average.
    full = 255.0 if bits == 8 else 65535.0
    err = np.abs(grey * full - image).mean()
    assert err < (1e-3 if not name.endswith("jpg") else 2.0)


def test_dense_packing_respects_walls_floor_and_depth_overlaps():
    for gap, max_overlap in ((1.15, 1 - np.sqrt(1 - 0.15 ** 2)), (1.44, 1 - np.sqrt(1 - 0.44 ** 2))):
        x, y, z = synthetic.dense_packing(300, 12.0, gap_mm=gap, seed=5)
        assert (x >= 0.5 - 1e-9).all() and (x <= 11.5 + 1e-9).all() and (y >= 0.5 - 1e-9).all()
        assert ((z >= 0) & (z <= gap - 1.0 + 1e-12)).all()
        pairs = cKDTree(np.column_stack([x, y])).query_pairs(1.0, output_type="ndarray")
        i, j = pairs.T
        dist = np.hypot(x[i] - x[j], y[i] - y[j])
        allowed = np.sqrt(1.0 - (z[i] - z[j]) ** 2)
        # Settling stops with overlaps below 1e-3 d beyond what depth allows.
        assert (allowed - dist).max() < 1e-3
        assert (1.0 - dist).max() <= max_overlap + 1e-3
        # Settled: ~0.8-0.9 of the bed area is covered (not a dilute gas).
        top = y.max() + 0.5
        assert 300 * np.pi / 4 / (12.0 * top) > 0.75


def test_dense_packing_leaves_no_bead_in_mid_air():
    # Settled, every bead touches another or the floor. Before beads the
    # fall left behind landed, seed 48 held a bead 1.51 d from every other
    # in projection, against the right wall.
    x, y, z = synthetic.dense_packing(900, 28.0, seed=48)
    centres = np.column_stack([x, y, z])
    gap = cKDTree(centres).query(centres, 2)[0][:, 1] - 1.0
    # The landing's own criterion, and overlaps the settling leaves (< 1e-3 d).
    off_floor = y > 0.5 + synthetic.LANDING_GAP_D
    assert gap[off_floor].max() <= synthetic.LANDING_GAP_D
    assert gap.min() > -1e-3


def test_score_detection_counts_and_measures(photo):
    _, truth = photo()
    x, y = np.array(truth["x_px"]), np.array(truth["y_px"])
    perfect = synthetic.score_detection(x, y, truth)
    assert perfect["recall"] == perfect["precision"] == 1.0 and perfect["rms_px"] == 0.0
    shifted = synthetic.score_detection(x + 0.3, y - 0.4, truth)
    assert shifted["rms_px"] == pytest.approx(0.5)
    assert shifted["bias_px"] == pytest.approx([0.3, -0.4])
    # The case that must fail: a missing bead and a far-off false one.
    worse = synthetic.score_detection(np.r_[x[1:], 5.0], np.r_[y[1:], 5.0], truth)
    assert worse["recall"] == pytest.approx((x.size - 1) / x.size)
    assert worse["precision"] == pytest.approx((x.size - 1) / x.size)


def test_render_rejects_bad_input():
    with pytest.raises(ValueError, match="px_per_mm"):
        synthetic.render([1.0], [1.0], 1.0, 10.0, px_per_mm=0)
    with pytest.raises(ValueError, match="bit_depth"):
        synthetic.render([1.0], [1.0], 1.0, 10.0, bit_depth=12)
    with pytest.raises(ValueError, match="unsupported photo format"):
        synthetic.write_photo("x.bmp", np.zeros((4, 4), np.uint8), {})
    # A near-empty cell has no window: truth says so instead of failing.
    _, truth = synthetic.render([5.0], [0.5], 1.0, 10.0, margin_mm=4.0)
    assert truth["window_mm"] is None and np.isnan(truth["phi"])
