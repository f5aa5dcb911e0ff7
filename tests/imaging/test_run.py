"""One frame for a run's photos (imaging._run, imaging.fit_run_frame)."""

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from imaging import (PhotoSetup, ProcessConfig, RunFrame, fit_run_frame, process_photo,
                     synthetic, synthetic_rig)
from imaging import _pipeline
from imaging._batch import _json
from imaging._frame import find_faces, frame_from_faces
from imaging._load import PhotoError, to_grey
from imaging._run import RUN_FRAME_SIGMAS

CELL_MM = 12.0
CONFIG = ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0, bead_count=260)


def _tap(k, view_top_mm, **effects):
    # Tap k of a run by one rig: a 12 mm cell of 260 beads at 24 px per
    # bead, front light, a 2-degree keystone through JPEG 60 (the tilt a
    # photo's own walls give is then ~0.25 degree off); the lamp, the
    # looks and the view the rig's, the packing and the noise the tap's.
    x, y, z = synthetic.dense_packing(260, CELL_MM, seed=3 + k)
    kw = dict(cell_width_mm=CELL_MM, style="front", px_per_mm=24.0, keystone_deg=2.0,
              jpeg_quality=60, seed=10, noise_seed=20 + k, view_top_mm=view_top_mm,
              margin_mm=2.0)
    return synthetic_rig.render_rig(x, y, 1.0, z, **{**kw, **effects})


@pytest.fixture(scope="module")
def run_photos(tmp_path_factory):
    """Four taps of one rig as the camera writes them (PNG, the lens in its EXIF)."""
    folder = tmp_path_factory.mktemp("run")
    _, y, _ = synthetic.dense_packing(260, CELL_MM, seed=3)
    top = float((y + 0.5).max() + 6.0)
    photos = []
    for k in range(4):
        image, truth = _tap(k, top)
        path = folder / f"tap_{k:04d}.png"
        synthetic.write_photo(path, image, truth)
        photos.append((path, image, truth))
    return photos, top


@pytest.fixture(scope="module")
def run_frame(run_photos):
    frame, problems = fit_run_frame([p for p, _, _ in run_photos[0]], CONFIG)
    assert problems == [] and frame is not None
    return frame


def test_several_photos_faces_fit_as_one_photos_with_more_points(run_photos):
    # A photo's faces twice over: the same lines, each wall's direction
    # known to 1 / sqrt(2) of what one copy gives (twice the points, the
    # same scatter), the points counted twice.
    _, image, _ = run_photos[0][0]
    faces = find_faces(to_grey(image), CELL_MM, 1.0)
    one = frame_from_faces(faces, CELL_MM)
    two = frame_from_faces([faces, faces], CELL_MM)
    np.testing.assert_allclose(two.homography / two.homography[2, 2],
                               one.homography / one.homography[2, 2], rtol=1e-9, atol=1e-9)
    for wall in ("left", "right"):
        a, b = one.diagnostics["faces"][wall], two.diagnostics["faces"][wall]
        assert b["points"] == 2 * a["points"]
        assert b["angle_sigma_rad"] == pytest.approx(a["angle_sigma_rad"] / math.sqrt(2),
                                                     rel=1e-9)
    assert two.diagnostics["photos"] == 2


def test_a_fixed_cameras_photos_are_measured_in_the_frame_they_share(run_photos, run_frame):
    # Each photo is placed in the frame the four fit together, its own
    # frame within RUN_FRAME_SIGMAS of the four's offsets from it (each
    # under a px: the walls place a corner across to ~0.06 px and the
    # heights at the top, from their convergence over ~290 px, to a few
    # tenths), and its beads lie nearer the
    # truth on average than in its own frame: the tilt the JPEG blocks move
    # in each photo is the four's mean there (here 2.18, 1.69, 1.95 and 1.71
    # degrees alone).
    photos, _ = run_photos
    assert run_frame.photos == tuple(str(p) for p, _, _ in photos)
    assert len(run_frame.spread_px) == 6 and max(run_frame.spread_px) < 1.0
    tilt = run_frame.frame.diagnostics["faces"]
    assert abs(tilt["tilt_deg"] - 2.0) < 3.0 * tilt["tilt_sigma_deg"]
    ours, own = [], []
    for path, _, truth in photos:
        result = process_photo(path, replace(CONFIG, setup=PhotoSetup(run_frame=run_frame)))
        placed = result.diagnostics["frame"]["run_frame"]
        assert placed["photos"] == 4 and placed["mismatch_sigmas"] <= RUN_FRAME_SIGMAS
        score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
        assert score["recall"] == score["precision"] == 1.0 and score["rms_d"] < 0.005
        assert abs(result.phi - truth["phi"]) < 2.0 * result.phi_err
        ours.append(score["rms_d"])
        alone = process_photo(path, CONFIG)
        assert "run_frame" not in alone.diagnostics["frame"]
        own.append(synthetic_rig.score_rig(alone.x_mm, alone.y_mm, truth)["rms_d"])
    assert np.mean(ours) < np.mean(own)


def test_a_photo_moved_in_the_cells_plane_is_placed_where_it_lies(run_photos, run_frame,
                                                                  tmp_path):
    # The table came to rest 3 px right and 2 px lower in the photo: the
    # run's frame is moved there, by the walls across (to their error of a
    # few hundredths of a px) and the floor's beads up (their candidates
    # place it to ~1 px; the refined beads then place the floor).
    _, image, truth = run_photos[0][0]
    moved = np.pad(image, ((2, 0), (3, 0)), mode="edge")[:image.shape[0], :image.shape[1]]
    path = tmp_path / "tap_0009.png"
    synthetic.write_photo(path, moved, truth)
    result = process_photo(path, replace(CONFIG, setup=PhotoSetup(run_frame=run_frame)))
    shift = result.diagnostics["frame"]["run_frame"]["shift_mm"]
    s = run_frame.frame.px_per_mm
    assert shift[0] == pytest.approx(3.0 / s, abs=0.1 / s)
    assert shift[1] == pytest.approx(-2.0 / s, abs=1.0 / s)
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["rms_d"] < 0.005


def test_a_photo_whose_camera_moved_is_measured_in_its_own_frame(run_photos, run_frame,
                                                                 tmp_path):
    # The camera knocked: the cell turned by 0.5 degree, its top corners
    # ~2.5 px from where the run's frame puts them.
    _, top = run_photos
    image, truth = _tap(4, top, rotation_deg=0.5)
    path = tmp_path / "tap_0004.png"
    synthetic.write_photo(path, image, truth)
    result = process_photo(path, replace(CONFIG, setup=PhotoSetup(run_frame=run_frame)))
    assert result.status == "warning" and "the camera or the cell moved" in result.error
    assert "run_frame" not in result.diagnostics["frame"]
    assert abs(result.phi - truth["phi"]) < 2.0 * result.phi_err


def test_a_photo_whose_own_faces_are_not_found_is_measured_where_the_run_lies(
        run_photos, run_frame, tmp_path, monkeypatch):
    # A wall hidden in one photo of a fixed camera's run (on the bundled
    # sample a bottom row that lined up along no left wall): alone, no cell;
    # with the run's frame, measured in it unmoved, a warning that says so,
    # every bead found and phi within its error bar (the run's photos lie
    # within 0.05 px rms of their mean translation).
    _, top = run_photos
    image, truth = _tap(4, top)
    path = tmp_path / "tap_0004.png"
    synthetic.write_photo(path, image, truth)

    def hidden(*args, **kwargs):
        raise PhotoError("no cell found: the bed's beads do not line up along a left wall")

    monkeypatch.setattr(_pipeline, "find_faces", hidden)
    alone = process_photo(path, CONFIG)
    assert alone.status == "error" and "no cell found" in alone.error
    result = process_photo(path, replace(CONFIG, setup=PhotoSetup(run_frame=run_frame)))
    assert result.status == "warning"
    assert "own cell faces were not established (no cell found" in result.error
    assert result.diagnostics["frame"]["run_frame"]["unmoved"]
    # Four renders of one pose: their translations differ by what the own
    # frames misplace, across a few hundredths of a px (the walls), along
    # under a px (the bottom row's candidates place the floor to ~1 px).
    assert 0 < run_frame.shake_px < 1.0
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == score["precision"] == 1.0 and score["rms_d"] < 0.005
    assert abs(result.phi - truth["phi"]) < 2.0 * result.phi_err


def test_a_photo_whose_own_wall_is_found_on_another_edge_is_measured_where_the_run_lies():
    # The bundled sample's nu50hz_g30.0, tap 27: its own left wall is found
    # on another edge. Alone, a lens bow fitted to it (k1 = +0.096) bends its
    # frame onto the beads: a warning, phi 3.8e-3 off. Through the run's
    # lens bow that wall lies 0.89 d from the beads that touch the face, and
    # the photo is measured in the frame of the run's first 8 photos,
    # unmoved: a warning that says so, every bead, phi within its error bar.
    root = Path(__file__).resolve().parents[2] / "sample_data" / "experiment" / "nu50hz_g30.0"
    config = ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0, px_per_mm=26.0,
                           bead_count=180, phi_err_max=1e-3)
    photos = sorted((root / "images").glob("tap_*.jpg"))
    frame, problems = fit_run_frame(photos[:8], config)
    assert problems == [] and frame is not None
    photo = root / "images" / "tap_000027.jpg"
    alone = process_photo(photo, config)
    # The run's photos fit no bow; alone, this one fits one larger than the
    # benchmark's barrel lens (k1 = -0.02), a sign its faces are not the cell's.
    assert alone.status == "warning" and "lens distortion k1" in alone.error
    assert frame.frame.k1 == 0.0 and abs(alone.diagnostics["k1"]) > 0.02
    result = process_photo(photo, replace(config, setup=PhotoSetup(run_frame=frame)))
    assert result.status == "warning" and "not established (the left wall found" in result.error
    assert result.n_beads == 180
    with open(root / "truth" / "phi.csv") as table:
        true_phi = {int(row["tap"]): float(row["phi"]) for row in csv.DictReader(table)}[27]
    # Alone, wrong by more than the paper's resolution of phi, 1e-3.
    assert abs(alone.phi - true_phi) > 1e-3
    assert abs(result.phi - true_phi) < 2.0 * result.phi_err


def test_a_photo_whose_wall_is_found_on_another_edge_is_left_out_of_the_runs_frame():
    # The bundled sample's nu50hz_g30.0: tap 27's own left wall lies on
    # another edge. Fitted with the run's first 7 photos, its own frame lies
    # 349 times the others' rms offsets off theirs (the square's height at
    # the walls 29 px off; the others within 0.2): it is left out and said
    # to be, and the frame of the other 7 is the frame of those 7 alone.
    root = Path(__file__).resolve().parents[2] / "sample_data" / "experiment" / "nu50hz_g30.0"
    config = ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0, px_per_mm=26.0,
                           bead_count=180, phi_err_max=1e-3)
    photos = sorted((root / "images").glob("tap_*.jpg"))[:7]
    misread = root / "images" / "tap_000027.jpg"
    frame, problems = fit_run_frame(photos + [misread], config)
    assert frame is not None and frame.photos == tuple(str(p) for p in photos)
    assert len(problems) == 1 and problems[0].startswith(f"{misread}: left out")
    assert frame.frame.diagnostics["photos_left_out"] == [str(misread)]
    seven, none = fit_run_frame(photos, config)
    assert none == []
    # The same points fitted in the same order: equal to rounding.
    np.testing.assert_allclose(frame.frame.homography / frame.frame.homography[2, 2],
                               seven.frame.homography / seven.frame.homography[2, 2],
                               rtol=0, atol=1e-6)


def test_photos_of_different_sizes_share_no_frame(run_photos, tmp_path):
    photos, top = run_photos
    image, truth = _tap(5, top + 2.0)
    path = tmp_path / "tap_0005.png"
    synthetic.write_photo(path, image, truth)
    frame, problems = fit_run_frame([p for p, _, _ in photos[:3]] + [path], CONFIG)
    assert frame is None and "photos of different sizes cannot share a frame" in problems[-1]
    assert str(path) in problems[-1]


def test_photos_of_a_cell_shifted_among_them_share_a_frame_moved_back(run_photos, run_frame,
                                                                     tmp_path):
    # The cell came to rest 2 px right after the second of four photos:
    # their walls' points lie on no one line as they are (their scatter
    # ~10 times one photo's), and on one moved back by the translation each
    # photo's own frame shows, -1 px for the first two and +1 for the others
    # (the walls place them across to a few hundredths of a px; the floor's
    # beads along to ~1 px). The frame fitted so is the still photos' (the
    # same tilt within its sigma), and places each photo where it lies.
    photos, _ = run_photos
    paths = [photos[0][0], photos[1][0]]
    for path, image, truth in photos[2:]:
        moved = tmp_path / path.name
        synthetic.write_photo(moved, np.roll(image, 2, axis=1), truth)
        paths.append(moved)
    frame, problems = fit_run_frame(paths, CONFIG)
    assert problems == [] and frame is not None
    shifts = np.array(frame.frame.diagnostics["photo_shifts_px"])
    np.testing.assert_allclose(shifts[:, 0], [-1.0, -1.0, 1.0, 1.0], atol=0.1)
    assert np.all(np.abs(shifts[:, 1]) < 1.0)
    tilt, still = (f.frame.diagnostics["faces"] for f in (frame, run_frame))
    assert abs(tilt["tilt_deg"] - still["tilt_deg"]) < tilt["tilt_sigma_deg"]
    for path, (_, _, truth) in zip(paths, photos):
        result = process_photo(path, replace(CONFIG, setup=PhotoSetup(run_frame=frame)))
        assert result.diagnostics["frame"]["run_frame"]["mismatch_sigmas"] <= RUN_FRAME_SIGMAS
        score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
        assert score["recall"] == 1.0 and score["rms_d"] < 0.005
        assert abs(result.phi - truth["phi"]) < 2.0 * result.phi_err


def test_photos_of_a_camera_turned_among_them_share_no_frame(run_photos, tmp_path):
    # The camera turned by 0.5 degree after the second of four photos: its
    # walls' points lie on no one line, moved back by each photo's
    # translation or not. No frame, each photo its own.
    photos, top = run_photos
    paths = [photos[0][0], photos[1][0]]
    for k in (2, 3):
        image, truth = _tap(k, top, rotation_deg=0.5)
        path = tmp_path / f"tap_{k:04d}.png"
        synthetic.write_photo(path, image, truth)
        paths.append(path)
    frame, problems = fit_run_frame(paths, CONFIG)
    assert frame is None and "walls lie on no one line" in problems[-1], problems
    assert "turned or tilted" in problems[-1]


def test_too_few_photos_with_faces_make_no_frame(run_photos, tmp_path):
    photos, _ = run_photos
    bad = tmp_path / "tap_0007.png"
    bad.write_bytes(b"\x89PNG truncated")
    frame, problems = fit_run_frame([photos[0][0], photos[1][0], bad], CONFIG)
    assert frame is None
    assert str(bad) in problems[0] and "2 of 3 photos gave the cell's faces" in problems[-1]


def test_a_run_frame_is_the_same_read_back_from_its_json(run_frame):
    back = RunFrame.from_dict(json.loads(_json(run_frame.to_dict())))
    assert _json(back.to_dict()) == _json(run_frame.to_dict())
    np.testing.assert_array_equal(back.frame.homography, run_frame.frame.homography)
    assert back.spread_px == run_frame.spread_px


def test_a_setup_takes_a_run_frame_or_corners_not_both(run_frame):
    with pytest.raises(TypeError, match="run_frame must be an imaging.RunFrame"):
        PhotoSetup(run_frame={"photos": []})
    with pytest.raises(ValueError, match="run_frame and corners_px exclude each other"):
        PhotoSetup(run_frame=run_frame, corners_px=[(0, 10), (10, 10), (10, 0), (0, 0)],
                   corners_height_mm=5.0)
