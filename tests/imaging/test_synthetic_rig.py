"""The rig renderer: its truth lies where it draws the beads."""

import numpy as np
import pytest

from imaging import synthetic_rig


def _ring_centroid(image, x0, y0, r_px):
    # Centroid of a bead's departure from the plate around it: a plane fitted
    # to an annulus outside the bead removes the uneven light.
    h = int(1.6 * r_px)
    rows, cols = np.mgrid[int(y0) - h:int(y0) + h + 1, int(x0) - h:int(x0) + h + 1]
    patch = image[rows, cols].astype(float)
    dist = np.hypot(cols - x0, rows - y0)
    ring = (dist > 1.25 * r_px) & (dist < 1.55 * r_px)
    a = np.column_stack([np.ones(ring.sum()), cols[ring], rows[ring]])
    coef = np.linalg.lstsq(a, patch[ring], rcond=None)[0]
    w = np.abs(patch - (coef[0] + coef[1] * cols + coef[2] * rows)) * (dist < 1.15 * r_px)
    return (w * cols).sum() / w.sum(), (w * rows).sum() / w.sum()


@pytest.mark.parametrize("effects", [{}, {"rotation_deg": 3.0, "keystone_deg": 2.0, "k1": -0.02}])
def test_truth_marks_where_a_bead_is_drawn(effects):
    # Beads near the corners and in the middle of a 28 mm cell (where distortion
    # and perspective move them most and least), a radially symmetric look,
    # no noise: the bead's drawn centroid is its true position in the photo.
    # The plain truth without effects is 10-20 px from the distorted one in
    # the corners, so a map left out or applied twice fails by far.
    x = np.array([2.0, 26.0, 14.0, 2.0, 26.0])
    y = np.array([2.0, 2.0, 8.0, 16.0, 16.0])
    image, truth = synthetic_rig.render_rig(x, y, 1.0, np.zeros(5), style="ring", px_per_mm=26.0,
                                            noise=0.0, glare=False, n_specks=0,
                                            albedo_spread=0.0, seed=2, **effects)
    for k in range(5):
        cx, cy = _ring_centroid(image, truth["x_px"][k], truth["y_px"][k], 13.0)
        # The look and not exactly symmetric
        # after the warp: 0.1 px (0.004 d) is the bound on that.
        assert abs(cx - truth["x_px"][k]) < 0.1 and abs(cy - truth["y_px"][k]) < 0.1, k
    back = synthetic_rig.photo_to_cell(truth, truth["x_px"], truth["y_px"])
    np.testing.assert_allclose(back, [x, y], atol=1e-9)


def test_truth_window_and_score():
    x = np.array([0.5 + k for k in range(28)] * 12, dtype=float)
    y = np.repeat(0.5 + np.arange(12) * 0.9, 28)
    _, truth = synthetic_rig.render_rig(x, y, 1.0, None, px_per_mm=10.0, seed=1)
    assert 0.7 < truth["phi"] < 0.9
    perfect = synthetic_rig.score_rig(x, y, truth)
    assert perfect["recall"] == perfect["precision"] == 1.0 and perfect["rms_d"] == 0.0
    # One bead a third of d off is a miss and a false detection.
    moved = synthetic_rig.score_rig(np.r_[x[:-1], x[-1] + 0.34], y, truth)
    assert moved["n_matched"] == x.size - 1


def test_a_runs_photos_share_the_rig_and_differ_in_packing_and_noise():
    # Two taps of one run: the same seed (lamp, looks, specks, glare) and
    # view, other packings (the top row raised) and noise seeds. The photos
    # have one size and one camera pose whatever the packings' heights, and
    # where the beads are alike (the empty cell above both beds) they
    # differ by the noise alone: mean ~0 (0.2 is six standard errors of a
    # mean over its ~5800 px), sd that of two photos' shot noise, sqrt(2)
    # times ~2 grey levels at the plate's brightness (0.5-4: neither none,
    # as one noise field twice would give, nor a scene of its own).
    a = np.array([0.5 + k for k in range(10)] * 4, dtype=float)
    y = np.repeat(0.5 + 0.87 * np.arange(4), 10)
    raised = y + 0.2 * (y > 3.0)
    kw = dict(cell_width_mm=10.0, px_per_mm=10.0, seed=4, view_top_mm=9.0)
    one, t1 = synthetic_rig.render_rig(a, y, 1.0, None, noise_seed=1, **kw)
    two, t2 = synthetic_rig.render_rig(a, raised, 1.0, None, noise_seed=2, **kw)
    assert one.shape == two.shape and t1["homography"] == t2["homography"]
    above = one.astype(float)[:20, :] - two.astype(float)[:20, :]
    assert abs(above.mean()) < 0.2 and 0.5 < above.std() < 4.0
    again, _ = synthetic_rig.render_rig(a, y, 1.0, None, noise_seed=1, **kw)
    np.testing.assert_array_equal(again, one)
    # Without a view the photo ends the headroom above the highest bead.
    low, _ = synthetic_rig.render_rig(a, y, 1.0, None, cell_width_mm=10.0, px_per_mm=10.0,
                                      seed=4)
    high, _ = synthetic_rig.render_rig(a, raised, 1.0, None, cell_width_mm=10.0,
                                       px_per_mm=10.0, seed=4)
    assert high.shape[0] - low.shape[0] == pytest.approx(0.2 * 10.0 * 0.97, abs=1.0)
