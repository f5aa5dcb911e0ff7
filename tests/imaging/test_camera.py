"""Camera models: calibration from board photos, points undistorted, rig photos through a lens.

The board photos come from tests/imaging/_chessboard.py: a pinhole camera and
OpenCV's radial model written from their definitions, no OpenCV projection.
"""

import dataclasses
import functools

import cv2
import numpy as np
import pandas as pd
import pytest
import tomli_w

import acquisition
from acquisition import CameraModel, InputError, read_camera_model, write_camera_model
from imaging import (PhotoError, PhotoSetup, ProcessConfig, calibrate_camera, distort_points,
                     process_image, synthetic, synthetic_rig, undistort_points)
from imaging._frame import WALL_EDGE_ERR_PX


@pytest.fixture(scope="module")
def cb(chessboard):
    return chessboard


def _true_model(cb):
    return CameraModel(camera_matrix=cb.K_TRUE, dist_coeffs=(*cb.DIST_TRUE, 0.0, 0.0, 0.0),
                       image_size=cb.SIZE)


def _render_boards(folder, cb, board):
    paths = []
    for k in range(len(cb.POSES)):
        grey, _ = cb.render_board(*cb.pose(k), seed=k, board=board)
        path = folder / f"board_{k:02d}.png"
        cv2.imwrite(str(path), np.rint(grey * 255).astype(np.uint8))
        paths.append(path)
    return folder, paths


@pytest.fixture(scope="module")
def boards(tmp_path_factory, cb):
    """A folder of the 12 chessboard photos (PNG) and the list of their paths."""
    return _render_boards(tmp_path_factory.mktemp("boards"), cb, "chessboard")


@pytest.fixture(scope="module")
def calibrated(boards, cb):
    return calibrate_camera(boards[1], "chessboard", cb.PATTERN, cb.SQUARE_MM)


@pytest.fixture(scope="module")
def calibrated_circles(tmp_path_factory, cb):
    _, paths = _render_boards(tmp_path_factory.mktemp("circles"), cb, "circles")
    return calibrate_camera(paths, "circles", cb.PATTERN, cb.SQUARE_MM)


@pytest.mark.parametrize("board", ["chessboard", "circles"])
def test_calibration_recovers_the_camera(board, request, cb):
    model, report = request.getfixturevalue(
        "calibrated" if board == "chessboard" else "calibrated_circles")
    assert [problem for _, problem, _ in report] == [None] * len(cb.POSES)
    assert model.calibration["board"] == board
    k, sd = model.camera_matrix, model.calibration["sd"]
    # The corners are found to ~0.05-0.15 px rms, the circles' centres to
    # ~0.02-0.07 px (their subpixel fits on 8-bit, noisy, anti-aliased
    # edges); OpenCV's covariance of the fit turns that scatter into each
    # value's sd (~0.6 px for fx from the chessboard, ~0.2 px from the
    # circles). The truth must lie within 4 sd (a chance miss ~1e-4 each),
    # and the sd must be small enough for that to say something: fx to
    # 0.5%, the principal point to 2 px, k1 to a tenth of its size.
    for name, got, true in (("fx", k[0, 0], 420.0), ("fy", k[1, 1], 424.0),
                            ("cx", k[0, 2], 243.3), ("cy", k[1, 2], 176.8),
                            ("k1", model.dist_coeffs[0], cb.DIST_TRUE[0])):
        assert abs(got - true) < 4 * sd[name], (name, got, true, sd[name])
    assert sd["fx"] < 0.005 * 420 and sd["fy"] < 0.005 * 424
    assert sd["cx"] < 2.0 and sd["cy"] < 2.0
    assert sd["k1"] < 0.1 * abs(cb.DIST_TRUE[0])
    assert model.dist_coeffs[0] < 0  # barrel
    assert model.image_size == cb.SIZE and 0 < model.rms_px < 0.2


def test_true_model_undistorts_points_exactly(cb):
    # Points all over the photo (corners included, where the barrel moves
    # them 10 px): the model's undistorted px are the pinhole's own
    # projection, to the refinement's 1e-4 px, and distort_points maps back.
    rng = np.random.default_rng(4)
    xn, yn = rng.uniform(-0.6, 0.6, 200), rng.uniform(-0.45, 0.45, 200)
    pinhole = cb.K_TRUE[0, 0] * xn + cb.K_TRUE[0, 2], cb.K_TRUE[1, 1] * yn + cb.K_TRUE[1, 2]
    xd, yd = cb.distort_normalised(xn, yn)
    photo = cb.K_TRUE[0, 0] * xd + cb.K_TRUE[0, 2], cb.K_TRUE[1, 1] * yd + cb.K_TRUE[1, 2]
    assert np.max(np.hypot(photo[0] - pinhole[0], photo[1] - pinhole[1])) > 5.0
    u, v = undistort_points(_true_model(cb), *photo)
    assert np.max(np.hypot(u - pinhole[0], v - pinhole[1])) < 1e-3
    back = distort_points(_true_model(cb), u, v)
    assert np.max(np.hypot(back[0] - photo[0], back[1] - photo[1])) < 1e-3


def _row_bow(x, y):
    # rms distance of the points from their total-least-squares line, [px].
    pts = np.column_stack([x, y]) - [x.mean(), y.mean()]
    return float(np.linalg.svd(pts, compute_uv=False)[-1] / np.sqrt(len(x)))


def test_calibrated_model_straightens_lines_across_the_field(calibrated, cb):
    # Straight lines in space across the whole field, near the photo's top
    # and bottom edges and through its middle (no board lay there in every
    # view): through the true lens the outer ones bow by pixels; undistorted
    # with the calibrated model they are straight to within the
    # calibration's own rms (the model fits the corners no better than that).
    model, _ = calibrated
    t = np.linspace(-105.0, 105.0, 40)
    for height in (-72.0, 0.0, 72.0):
        x, y = cb.project(np.column_stack([t, np.full_like(t, height), np.full_like(t, 200.0)]))
        if height:
            assert _row_bow(x, y) > 1.0
        u, v = undistort_points(model, x, y)
        assert _row_bow(u, v) < model.rms_px, height


CELL_MM = 12.0


@functools.lru_cache(maxsize=None)
def _rig(k1):
    x, y, z = synthetic.dense_packing(260, CELL_MM, seed=3)
    return synthetic_rig.render_rig(x, y, 1.0, z, cell_width_mm=CELL_MM, style="ring",
                                    px_per_mm=24.0, rotation_deg=1.5, k1=k1, seed=10,
                                    margin_mm=2.0)


def _model_of(truth, shape):
    # The renderer's camera as the lab's calibration gives it (its focal
    # length and lens), for photos of `shape`, as read from camera.toml.
    return dataclasses.replace(synthetic_rig.camera_model(truth), image_size=(shape[1], shape[0]),
                               source="camera.toml")


def test_rig_photo_through_the_lens_model_is_as_good_as_without_distortion(walls_alone_in_doubt):
    # The barrel lens, k1 = -0.02 over the half-diagonal, moves the
    # photo's corners by 2%. Processed with the matching camera model, the
    # beads and phi come out at least as close to the renderer's truth as on
    # the same scene photographed without distortion; the walls' fitted k1
    # is not used. (Under ring light, as here. A front-lit photo of this
    # scene comes out 0.0052 d against 0.0030 d without distortion, the
    # walls' fit noise; the walls' own k1 gives 0.0065 d:
    # benchmarks/camera_model.py.)
    plain_image, plain_truth = _rig(0.0)
    plain = process_image(plain_image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))
    image, truth = _rig(-0.02)
    setup = PhotoSetup(camera=_model_of(truth, image.shape))
    lens = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0,
                                              setup=setup))
    assert walls_alone_in_doubt(lens.status, lens.error), lens.error
    assert lens.diagnostics["k1"] == 0.0 and not lens.diagnostics["frame"]["k1_fitted"]
    a = synthetic_rig.score_rig(plain.x_mm, plain.y_mm, plain_truth)
    b = synthetic_rig.score_rig(lens.x_mm, lens.y_mm, truth)
    assert b["recall"] == b["precision"] == 1.0
    # An rms over N beads has a relative standard error of 1 / sqrt(2 N); two
    # photos of the same beads, sampled by other pixels, differ by up to three
    # of the difference's sd, 3 / sqrt(N). Beyond that the lens model left
    # errors that vary across the photo: the rms about the mean offset. The
    # offset of every bead alike is the frame's, each wall placed to
    # WALL_EDGE_ERR_PX (24 px per bead).
    n = len(lens.x_mm)

    def scatter(score):
        return np.sqrt(score["rms_d"] ** 2 - np.sum(np.square(score["bias_d"])))

    assert scatter(b) <= scatter(a) * (1.0 + 3.0 / np.sqrt(n)) and b["rms_d"] < 0.005
    assert np.all(np.abs(b["bias_d"]) < WALL_EDGE_ERR_PX / 24.0)
    # The phi accuracy, and within the photo's own error bar.
    dphi = abs(lens.phi - truth["phi"])
    assert dphi <= 5e-4 and dphi <= 2.0 * lens.phi_err
    # The px are where the photo shows the beads (through the lens).
    back = synthetic_rig.photo_to_cell(truth, lens.x_px, lens.y_px)
    assert np.max(np.hypot(back[0] - lens.x_mm, back[1] - lens.y_mm)) < 0.05


def test_a_model_for_another_photo_size_is_an_error_naming_it():
    image, truth = _rig(-0.02)
    model = _model_of(truth, (image.shape[0] + 10, image.shape[1]))
    with pytest.raises(PhotoError, match=r"camera\.toml: image_width, image_height: .*"
                                         rf"{image.shape[1]} x {image.shape[0] + 10} px photos"):
        process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0,
                                           setup=PhotoSetup(camera=model)))


def test_model_file_round_trip_and_bad_files(tmp_path, calibrated):
    model, _ = calibrated
    path = write_camera_model(model, tmp_path / "camera.toml")
    again = read_camera_model(path)
    np.testing.assert_array_equal(again.camera_matrix, model.camera_matrix)
    assert again.dist_coeffs == model.dist_coeffs and again.image_size == model.image_size
    assert again.rms_px == model.rms_px and again.calibration["views"] == 12
    with pytest.raises(InputError, match=r"nowhere\.toml: missing; expected a camera model"):
        read_camera_model(tmp_path / "nowhere.toml")
    good = model.to_dict()
    for change, field, words in [
            ({"camera_matrix": "K"}, "camera_matrix", "expected 3 rows of 3 numbers"),
            ({"camera_matrix": [[400, 0, 240], [0, "f", 180], [0, 0, 1]]},
             "camera_matrix[1][1]", "expected a number, got the string 'f'"),
            ({"camera_matrix": [[-400, 0, 240], [0, 400, 180], [0, 0, 1]]},
             "camera_matrix", "focal lengths fx, fy > 0"),
            ({"camera_matrix": [[400, 0, 900], [0, 400, 180], [0, 0, 1]]},
             "camera_matrix", "principal point (cx, cy) inside the 480 x 360 px"),
            ({"dist_coeffs": [0.1, 0.0, 0.0]}, "dist_coeffs", "of 3"),
            ({"dist_coeffs": [0.1, 0.0, "x", 0.0, 0.0]}, "dist_coeffs[2]", "expected a number"),
            ({"image_width": 480.0}, "image_width", "an integer >= 1, got 480.0"),
            ({"image_height": None}, "image_height", "missing; expected a size in px"),
            ({"rms_px": "small"}, "rms_px", "got the string 'small'"),
            ({"format_version": 2}, "format_version", "expected 1"),
            ({"focal": 3.0}, "focal", "unknown key")]:
        data = {k: v for k, v in {**good, **change}.items() if v is not None}
        bad = tmp_path / "bad.toml"
        bad.write_text(tomli_w.dumps(data))
        with pytest.raises(InputError) as err:
            read_camera_model(bad)
        assert f"bad.toml: {field}: " in str(err.value) and words in str(err.value), str(err.value)


def test_run_toml_names_the_camera_model():
    data = {"cell": {"width_mm": 12.0, "height_mm": 100.0, "gap_mm": 1.15},
            "beads": {"diameter_mm": 1.0, "count": 200},
            "pulse": {"nu_hz": 30.0, "gamma": 10.0},
            "camera": {"model": "../camera.toml"}}
    cfg = acquisition._config.config_from_dict(data, "run.toml")
    assert cfg.camera.model == "../camera.toml"
    with pytest.raises(InputError, match=r"run\.toml: camera\.model: expected the path of a "
                                         "camera model file.*got 3"):
        acquisition._config.config_from_dict(dict(data, camera={"model": 3}), "run.toml")


def test_calibrate_command_reports_each_photo(boards, tmp_path, capsys):
    from tapbed.cli import main

    folder, paths = boards
    photos = tmp_path / "photos"
    photos.mkdir()
    for path in paths:
        (photos / path.name).write_bytes(path.read_bytes())
    (photos / "broken.png").write_bytes(b"\x89PNG truncated")
    cv2.imwrite(str(photos / "blank.png"), np.full((360, 480), 128, np.uint8))
    cv2.imwrite(str(photos / "small.png"), np.full((100, 120), 128, np.uint8))
    out = tmp_path / "camera.toml"
    assert main(["calibrate", str(photos), "--pattern", "7x5", "--square-mm", "12",
                 "-o", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.out.count("board found, reprojection rms") == 12
    assert "blank.png: skipped, no 7x5 chessboard found" in captured.err
    assert "broken.png: skipped, unreadable" in captured.err
    assert "small.png: skipped, 120 x 100 px, unlike the first photo's 480 x 360 px" \
        in captured.err
    model = read_camera_model(out)
    assert model.calibration["views"] == 12 and model.image_size == (480, 360)
    # Too few views, a bad pattern, a missing folder: one line, exit 2.
    few = tmp_path / "few"
    few.mkdir()
    for path in paths[:4]:
        (few / path.name).write_bytes(path.read_bytes())
    for argv, words in [
            ([str(few), "--pattern", "7x5"], "found in 4 photo(s); expected at least 5"),
            ([str(photos), "--pattern", "7by5"], "--pattern: expected COLSxROWS"),
            ([str(photos), "--pattern", "5x5"], "unequal"),
            ([str(tmp_path / "none"), "--pattern", "7x5"], "expected a folder of calibration")]:
        assert main(["calibrate", *argv, "--square-mm", "12", "-o", str(tmp_path / "c.toml")]) == 2
        err = capsys.readouterr().err.strip()
        assert words in err and len(err.splitlines()) == 1, err


def _rig_run(tmp_path, camera_toml):
    # A run folder of two rig photos through the barrel lens, its run.toml
    # naming ../camera.toml, the lab's model beside the run.
    image, truth = _rig(-0.02)
    run = tmp_path / "run"
    (run / "images").mkdir(parents=True)
    for tap in (1, 2):
        cv2.imwrite(str(run / "images" / f"tap_{tap:04d}.png"), image)
    data = {"cell": {"width_mm": CELL_MM, "height_mm": 100.0, "gap_mm": 1.15},
            "beads": {"diameter_mm": 1.0, "count": 260},
            "pulse": {"nu_hz": 30.0, "gamma": 10.0}, "window": {"margin_mm": 2.0},
            "camera": {"model": camera_toml}}
    (run / "run.toml").write_text(tomli_w.dumps(data))
    return run, image, truth


def test_process_with_the_lab_camera_model(tmp_path, capsys, walls_alone_in_doubt):
    from tapbed.cli import main

    run, image, truth = _rig_run(tmp_path, "../camera.toml")
    model = _model_of(truth, image.shape)
    write_camera_model(model, tmp_path / "camera.toml")
    out = tmp_path / "out"
    assert main(["process", str(run), "-o", str(out), "--quiet", "--workers", "1"]) == 0
    phi = pd.read_csv(out / "phi.csv")
    assert len(phi) == 2
    assert all(walls_alone_in_doubt(s, e if isinstance(e, str) else "")
               for s, e in zip(phi["status"], phi["error"]))
    assert np.all(np.abs(phi["phi"] - truth["phi"]) < 5e-4)
    capsys.readouterr()
    # Same model: nothing redone. A new calibration: every photo redone, said why.
    assert main(["process", str(run), "-o", str(out), "--quiet", "--workers", "1"]) == 0
    assert "done again" not in capsys.readouterr().err
    moved = CameraModel(camera_matrix=model.camera_matrix,
                        dist_coeffs=(-0.019, 0.0, 0.0, 0.0, 0.0), image_size=model.image_size)
    write_camera_model(moved, tmp_path / "camera.toml")
    assert main(["process", str(run), "-o", str(out), "--quiet", "--workers", "1"]) == 0
    assert "2 photo(s) done again, made with other settings: the camera model file changed" \
        in capsys.readouterr().err
    # A model for photos of another size, or none at the path: exit 2 before any work.
    small = CameraModel(camera_matrix=[[300, 0, 100], [0, 300, 100], [0, 0, 1]],
                        dist_coeffs=(0.0, 0.0, 0.0, 0.0), image_size=(640, 480))
    write_camera_model(small, tmp_path / "camera.toml")
    assert main(["process", str(run), "-o", str(tmp_path / "o2"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "camera.toml: image_width, image_height: the model is for 640 x 480 px photos" in err
    assert not (tmp_path / "o2").exists()
    (tmp_path / "camera.toml").unlink()
    assert main(["process", str(run), "-o", str(tmp_path / "o2"), "--quiet"]) == 2
    assert "camera.toml: missing; expected a camera model" in capsys.readouterr().err
