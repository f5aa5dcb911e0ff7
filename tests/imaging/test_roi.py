"""Regions of interest and hand-given corners: run.toml's [roi], validated, and what they do."""

import functools

import cv2
import numpy as np
import pytest
import tomli_w

from acquisition import InputError
from acquisition._config import config_from_dict
from imaging import PhotoError, ProcessConfig, process_image, synthetic, synthetic_rig
from imaging._setup import PhotoSetup

CELL_MM = 12.0
RUN = {"cell": {"width_mm": CELL_MM, "height_mm": 100.0, "gap_mm": 1.15},
       "beads": {"diameter_mm": 1.0, "count": 260},
       "pulse": {"nu_hz": 30.0, "gamma": 10.0}, "window": {"margin_mm": 2.0}}


@functools.lru_cache(maxsize=None)
def _rig():
    x, y, z = synthetic.dense_packing(260, CELL_MM, seed=3)
    return synthetic_rig.render_rig(x, y, 1.0, z, cell_width_mm=CELL_MM, style="ring",
                                    px_per_mm=24.0, rotation_deg=1.5, seed=10, margin_mm=2.0)


def _cluttered():
    # Beside the rig: a tray of spare beads twice as wide as the bed (two
    # copies of the bed's own patch) on the table. The bed is found as the
    # largest cluster of bead-like spots: without a region the tray wins.
    image, truth = _rig()
    tx, ty = np.asarray(truth["x_px"]), np.asarray(truth["y_px"])
    x0, x1 = int(tx.min() - 14), int(tx.max() + 14)
    y0, y1 = int(ty.min() - 14), int(ty.max() + 14)
    patch = image[y0:y1, x0:x1]
    tray = np.full((image.shape[0], 2 * patch.shape[1] + 20), int(np.median(image)), np.uint8)
    tray[y0:y1, 10:10 + patch.shape[1]] = patch
    tray[y0:y1, 10 + patch.shape[1]:10 + 2 * patch.shape[1]] = patch
    return np.hstack([image, tray]), truth


def _config(**setup):
    return ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0, setup=PhotoSetup(**setup))


def test_clutter_outside_the_region_is_not_looked_at(walls_alone_in_doubt):
    clutter, truth = _cluttered()
    # Without a region the photo is an error, never the tray measured as the bed.
    # Which wrong bed the message names (too wide, not lined up along a wall,
    # or none at the sizes the spots' spacings suggest) depends on the sizes
    # tried: under this ring light the tray's spots at 24 px per bead are
    # beads or beads mixed with the interstices' glints by a few tenths of a
    # px of the trial size.
    with pytest.raises(PhotoError, match="no cell found"):
        process_image(clutter, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))
    h, w = _rig()[0].shape
    # The rig's own part of the photo as a polygon (a pentagon: a corner of
    # the table cut off) and as a rectangle: both find the cell and measure
    # it as on the photo without the tray, in the photo's px.
    plain = process_image(_rig()[0], ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))
    for roi in (((0, 0), (w - 1, 0), (w - 1, h - 1), (40, h - 1), (0, h - 60)),
                ((0, 0), (w - 1, 0), (w - 1, h - 1), (0, h - 1))):
        result = process_image(clutter, _config(roi_px=roi))
        assert walls_alone_in_doubt(result.status, result.error), result.error
        score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
        assert score["recall"] == score["precision"] == 1.0 and score["rms_d"] < 0.005
        assert abs(result.phi - truth["phi"]) < 5e-4
        back = synthetic_rig.photo_to_cell(truth, result.x_px, result.y_px)
        assert np.max(np.hypot(back[0] - result.x_mm, back[1] - result.y_mm)) < 0.05
        np.testing.assert_allclose(result.phi, plain.phi, atol=1e-4)


def test_corners_by_hand_take_precedence():
    # The cell's true inner corners (the top ones 15 mm up) give the frame:
    # the beads are measured as well as from the faces found; corners a third
    # of a bead off to the right are followed, and the beads touching the
    # walls show it: an error, not a phi.
    image, truth = _rig()
    cx, cy = synthetic_rig.cell_to_photo(truth, [0, CELL_MM, CELL_MM, 0], [0, 0, 15, 15])
    result = process_image(image, _config(corners_px=tuple(zip(cx, cy)), corners_height_mm=15.0))
    assert result.diagnostics["frame"]["from"] == "corners given in run.toml"
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == score["precision"] == 1.0 and score["rms_d"] < 0.005
    assert abs(result.phi - truth["phi"]) < 5e-4
    # 1 px per corner at 24 px/mm: the scale to 0.5%, phi to ~0.008; so
    # uncertain a phi is a warning that says where the doubt is.
    assert 0.004 < result.phi_err < 0.015
    assert result.status == "warning" and "its scale part" in result.error
    with pytest.raises(PhotoError, match="left wall found is not the face the beads touch"):
        process_image(image, _config(corners_px=tuple(zip(cx + 8.0, cy)),
                                     corners_height_mm=15.0))


def test_region_and_corners_outside_the_photo_are_errors_naming_them():
    image, _ = _rig()
    h, w = image.shape
    with pytest.raises(PhotoError, match=rf"run\.toml: roi: expected points inside the {w} x "
                                         rf"{h} px photo.*got \({w + 5}, 0\)"):
        process_image(image, _config(roi_px=((0, 0), (w + 5, 0), (w, h - 1))))
    corners = ((10, h - 10), (w - 10, h - 10), (w - 10, -30), (10, 10))
    with pytest.raises(PhotoError, match=r"run\.toml: roi\.corners: .*got \(\d+, -30\)"):
        process_image(image, _config(corners_px=corners, corners_height_mm=10.0))


BAD_ROI = [
    ({"rect": [10, 10, 5, 50]}, "roi.rect", "x0 < x1 and y0 < y1, got [10, 10, 5, 50]"),
    ({"rect": [10, 10, 50]}, "roi.rect", "a rectangle [x0, y0, x1, y1]"),
    ({"rect": "all"}, "roi.rect", "got the string 'all'"),
    ({"polygon": [[0, 0], [10, 0]]}, "roi.polygon", "(>= 3 points), got 2"),
    ({"polygon": [[0, 0], [10, "a"], [5, 5]]}, "roi.polygon", "point 1 is a list"),
    ({"rect": [0, 0, 5, 5], "polygon": [[0, 0], [10, 0], [5, 5]]}, "roi.polygon",
     "either roi.rect or roi.polygon, got both"),
    # Given top-left first (clockwise as the photo shows it): the order is wrong.
    ({"corners": [[10, 10], [90, 10], [90, 200], [10, 200]], "corners_height_mm": 10.0},
     "roi.corners", "bottom-left, bottom-right, top-right, top-left"),
    # A bow tie (two corners swapped): not convex.
    ({"corners": [[10, 200], [90, 200], [10, 10], [90, 10]], "corners_height_mm": 10.0},
     "roi.corners", "convex quadrilateral"),
    ({"corners": [[10, 200], [90, 200], [90, 10]], "corners_height_mm": 10.0},
     "roi.corners", "(4 points), got 3"),
    ({"corners": [[10, 200], [90, 200], [90, 10], [10, 10]]}, "roi.corners_height_mm",
     "missing; expected the height of the top corners"),
    ({"corners": [[10, 200], [90, 200], [90, 10], [10, 10]], "corners_height_mm": 120.0},
     "roi.corners_height_mm", "at most the cell's height 100 mm"),
    ({"corners_err_px": 0}, "roi.corners_err_px", "expected a number > 0 px"),
    ({"rectangle": [0, 0, 5, 5]}, "roi.rectangle", "unknown key"),
]


@pytest.mark.parametrize("roi,field,words", BAD_ROI)
def test_bad_roi_is_one_line_naming_the_field(roi, field, words):
    with pytest.raises(InputError) as err:
        config_from_dict(dict(RUN, roi=roi), "run.toml")
    assert f"run.toml: {field}: " in str(err.value) and words in str(err.value), str(err.value)


def test_good_roi_is_read():
    corners = [[10, 200], [90, 200.5], [90, 10], [10, 10]]
    cfg = config_from_dict(dict(RUN, roi={"rect": [0, 0, 100, 300], "corners": corners,
                                          "corners_height_mm": 10}), "run.toml")
    assert cfg.roi.rect == [0.0, 0.0, 100.0, 300.0] and cfg.roi.corners[1] == [90.0, 200.5]
    assert cfg.roi.corners_height_mm == 10.0 and cfg.roi.polygon is None


def test_process_a_run_with_a_region(tmp_path, capsys):
    from tapbed.cli import main

    clutter, truth = _cluttered()
    h, w = _rig()[0].shape
    run = tmp_path / "run"
    (run / "images").mkdir(parents=True)
    cv2.imwrite(str(run / "images" / "tap_0001.png"), clutter)
    (run / "run.toml").write_text(tomli_w.dumps(dict(RUN, roi={"rect": [0, 0, w - 1, h - 1]})))
    out = tmp_path / "out"
    assert main(["process", str(run), "-o", str(out), "--quiet", "--workers", "1"]) == 0
    assert "0 with errors" in capsys.readouterr().out
    # A region that is not the run's: redone, and named (this cut ends on the
    # tray's first column, a strong edge on the photo's last one, which once
    # made the square-cell search fail inside tapbed). One off the photo: exit 2.
    (run / "run.toml").write_text(tomli_w.dumps(dict(RUN, roi={"rect": [0, 0, w, h - 1]})))
    assert main(["process", str(run), "-o", str(out), "--quiet", "--workers", "1"]) == 0
    assert f"roi.rect [0.0, 0.0, {w - 1.0}, {h - 1.0}] -> [0.0, 0.0, {float(w)}, {h - 1.0}]" \
        in capsys.readouterr().err
    (run / "run.toml").write_text(tomli_w.dumps(dict(RUN, roi={"rect": [0, 0, 3000, 10]})))
    assert main(["process", str(run), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "run.toml: roi.rect: expected points inside the" in err and "got (3000, 0)" in err
