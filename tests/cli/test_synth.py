"""``tapbed synth``: a run folder from a small DEM run, read back by acquisition and imaging."""

import json
import shutil

import cv2
import numpy as np
import pandas as pd
import pytest

import acquisition
from acquisition import InputError
from tapbed.cli import parse_args as parse
from tapbed.synth import TRUTH_PHI_COLUMNS, synth_run

# 90 beads in a 10 mm cell: a bed ~9 mm high, so a 1.5 mm window margin leaves
# a window of ~7 x 6 mm. Three truncated-law taps keep the DEM to a few seconds.
SMALL = ["--gamma", "4", "--nu-hz", "40", "--taps", "3", "--photos", "2", "--seed", "5",
         "--width-mm", "10", "--count", "90", "--margin-mm", "1.5", "--px-per-mm", "26",
         "--tangential", "truncated", "--jitter", "0.02", "--quiet"]


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("synth") / "run"
    args = parse("synth", *SMALL, "-o", str(folder))
    assert args.func(args) == 0
    return folder


def test_folder_is_a_clean_run(small_run):
    run = acquisition.load_run(small_run)
    assert run.problems == []
    assert list(run.images) == [2, 3] and list(run.traces) == [2, 3]
    cfg = run.config
    assert (cfg.cell.width_mm, cfg.beads.count, cfg.pulse.gamma, cfg.pulse.nu_hz) == \
           (10.0, 90, 4.0, 40.0)
    assert cfg.camera.px_per_mm == 26.0 and cfg.window.margin_mm == 1.5
    truth = small_run / "truth"
    phi = pd.read_csv(truth / "phi.csv")
    assert list(phi.columns) == list(TRUTH_PHI_COLUMNS) and phi.tap.tolist() == [2, 3]
    sim_taps = pd.read_csv(truth / "sim" / "taps.csv")
    assert sim_taps.tap.tolist() == [1, 2, 3]
    # The DEM was driven with the jittered per-tap Gamma the traces show.
    pulses = pd.read_csv(truth / "pulses.csv")
    np.testing.assert_allclose(sim_taps.gamma, pulses.gamma)
    assert pulses.gamma.std() > 0
    np.testing.assert_allclose(sim_taps.nu, acquisition.to_sim_nu(40.0, 1.0))
    # Only the photographed taps keep a snapshot; no temporary file is left.
    assert sorted(p.name for p in (truth / "sim" / "snapshots").iterdir()) == \
           ["tap_000002.npz", "tap_000003.npz"]
    assert not [p for p in small_run.rglob(".*")]
    meta = json.loads((truth / "synth.json").read_text())
    assert meta["status"] == "finished" and meta["settings"]["seed"] == 5


def test_photo_matches_the_snapshot(small_run):
    # mm = d units x 1 mm, y up from the floor, as the renderer takes them.
    with np.load(small_run / "truth" / "sim" / "snapshots" / "tap_000003.npz") as snap:
        x, y = snap["x"], snap["y"]
    truth = json.loads((small_run / "truth" / "photos" / "tap_000003.json").read_text())
    np.testing.assert_allclose(truth["x_mm"], x)
    np.testing.assert_allclose(truth["y_mm"], y)
    assert truth["px_per_mm"] == 26.0 and truth["cell_width_mm"] == 10.0


def test_traces_give_the_true_pulse(small_run):
    pulses = pd.read_csv(small_run / "truth" / "pulses.csv").set_index("tap")
    measured = acquisition.measure_pulses(acquisition.load_run(small_run)).set_index("tap")
    assert set(measured.status) == {"ok"}
    # 2% noise at 40 Hz: the acquisition benchmark's 1% goal, with room for 3 sd.
    np.testing.assert_allclose(measured.gamma, pulses.gamma.loc[[2, 3]], rtol=0.015)
    np.testing.assert_allclose(measured.nu, 40.0, rtol=0.015)


def test_process_recovers_the_true_phi(small_run, tmp_path):
    args = parse("process", str(small_run), "-o", str(tmp_path / "out"),
                 "--workers", "1", "--overlays", "0", "--quiet")
    assert args.func(args) == 0
    got = pd.read_csv(tmp_path / "out" / "phi.csv")
    truth = pd.read_csv(small_run / "truth" / "phi.csv")
    assert got.status.tolist() == ["ok", "ok"]
    assert got.gamma_source.tolist() == ["measured", "measured"]
    assert (got.n_beads == truth.n_beads).all()
    np.testing.assert_allclose(got.phi, truth.phi, atol=2e-3)


def test_resume_keeps_what_exists_and_redoes_what_is_missing(small_run, tmp_path):
    folder = tmp_path / "run"
    shutil.copytree(small_run, folder)
    photo = folder / "images" / "tap_000002.png"
    trace = folder / "accel" / "tap_000003.csv"
    before = photo.read_bytes(), trace.read_bytes()
    settings = json.loads((folder / "truth" / "synth.json").read_text())["settings"]
    again = synth_run(folder, resume=True, progress=False, **settings)
    assert again["rendered"] == 0
    photo.unlink()
    trace.unlink()
    again = synth_run(folder, resume=True, progress=False, **settings)
    assert again["rendered"] == 2
    # Every random choice follows from (seed, tap): the files come back identical.
    assert (photo.read_bytes(), trace.read_bytes()) == before


def test_photos_of_a_finished_dem_run_are_made_again_without_it(small_run, tmp_path):
    # Re-rendering a folder (photos deleted, make.sh rerun) must not depend on the
    # DEM's defaults of today: a finished DEM run is read, not resumed, so one
    # recorded under another equilibrium criterion still gives its photos.
    folder = tmp_path / "run"
    shutil.copytree(small_run, folder)
    run_json = folder / "truth" / "sim" / "run.json"
    run = json.loads(run_json.read_text())
    run["config"]["equilibrium"]["rattler_contacts"] += 1
    run_json.write_text(json.dumps(run))
    taps = (folder / "truth" / "sim" / "taps.csv").read_bytes()
    photo = folder / "images" / "tap_000003.png"
    before = photo.read_bytes()
    shutil.rmtree(folder / "images")
    shutil.rmtree(folder / "truth" / "photos")
    settings = json.loads((folder / "truth" / "synth.json").read_text())["settings"]
    again = synth_run(folder, resume=True, progress=False, **settings)
    assert again["rendered"] == 2
    assert photo.read_bytes() == before
    assert (folder / "truth" / "sim" / "taps.csv").read_bytes() == taps


def test_new_photo_settings_photograph_a_finished_run_again(small_run, tmp_path):
    # JPEG at quality 90 and another phi_err_max on a resume: the same DEM
    # run photographed again, the PNGs replaced (two photos of one tap would
    # both be read), run.toml carrying the new limit; a DEM setting still may
    # not change.
    folder = tmp_path / "run"
    shutil.copytree(small_run, folder)
    taps = (folder / "truth" / "sim" / "taps.csv").read_bytes()
    png = cv2.imread(str(folder / "images" / "tap_000003.png"), cv2.IMREAD_GRAYSCALE)
    settings = json.loads((folder / "truth" / "synth.json").read_text())["settings"]
    again = synth_run(folder, resume=True, progress=False,
                      **{**settings, "jpeg_quality": 90, "phi_err_max": 1e-3})
    assert (again["rendered"], again["remade"]) == (2, 2)
    assert sorted(p.name for p in (folder / "images").iterdir()) == \
           ["tap_000002.jpg", "tap_000003.jpg"]
    run = acquisition.load_run(folder)
    assert run.problems == [] and run.config.window.phi_err_max == 1e-3
    assert (folder / "truth" / "sim" / "taps.csv").read_bytes() == taps
    assert pd.read_csv(folder / "truth" / "phi.csv").image.tolist() == \
           ["tap_000002.jpg", "tap_000003.jpg"]
    # The same scene, compressed once: JPEG 90 moves a grey level by ~1 on
    # average (noise and edges), a different photo by tens.
    jpg = cv2.imread(str(folder / "images" / "tap_000003.jpg"), cv2.IMREAD_GRAYSCALE)
    assert np.mean(np.abs(jpg.astype(float) - png)) < 3.0
    new = json.loads((folder / "truth" / "synth.json").read_text())["settings"]
    assert new["jpeg_quality"] == 90 and new["phi_err_max"] == 1e-3
    assert synth_run(folder, resume=True, progress=False, **new)["rendered"] == 0
    with pytest.raises(InputError, match="synth.json: count: differs"):
        synth_run(folder, resume=True, progress=False, **{**new, "count": 91})


@pytest.mark.parametrize("harm", ["emptied photo", "replaced trace", "other renderer"])
def test_resume_makes_again_what_is_damaged_or_from_other_code(small_run, tmp_path, harm):
    folder = tmp_path / "run"
    shutil.copytree(small_run, folder)
    photo = folder / "images" / "tap_000003.png"
    trace = folder / "accel" / "tap_000003.csv"
    truth_json = folder / "truth" / "photos" / "tap_000003.json"
    before = photo.read_bytes(), trace.read_bytes()
    if harm == "emptied photo":
        photo.write_bytes(b"")
    elif harm == "replaced trace":
        trace.write_text("t_s,a\n0.0,0.0\n")
    else:
        truth = json.loads(truth_json.read_text())
        truth["made"]["code"] = "0" * 16
        truth_json.write_text(json.dumps(truth))
    settings = json.loads((folder / "truth" / "synth.json").read_text())["settings"]
    again = synth_run(folder, resume=True, progress=False, **settings)
    assert (again["rendered"], again["remade"]) == (1, 1)
    assert (photo.read_bytes(), trace.read_bytes()) == before
    assert synth_run(folder, resume=True, progress=False, **settings)["rendered"] == 0


def test_refuses_to_overwrite_or_mix_settings(small_run, tmp_path):
    args = parse("synth", *SMALL, "-o", str(small_run))
    with pytest.raises(InputError, match="pass --resume"):
        args.func(args)
    args = parse("synth", *SMALL, "--seed", "6", "--resume", "-o", str(small_run))
    with pytest.raises(InputError, match="synth.json: seed: differs"):
        args.func(args)
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    args = parse("synth", *SMALL, "-o", str(other))
    with pytest.raises(InputError, match="holds no synth run"):
        args.func(args)


@pytest.mark.parametrize("flag, value, message", [
    ("--photos", "0", "--photos: expected 'all' or an integer"),
    ("--photos", "9", "--photos: expected 'all' or an integer >= 1 and <= 3, got 9"),
    ("--taps", "0", "--taps: expected an integer >= 1"),
    ("--nu-hz", "-5", "--nu-hz: expected a pulse frequency > 0"),
    ("--jitter", "0.5", "--jitter: expected a relative spread"),
])
def test_bad_options_are_input_errors(tmp_path, flag, value, message):
    argv = list(SMALL)
    argv[argv.index(flag) + 1] = value
    args = parse("synth", *argv, "-o", str(tmp_path / "run"))
    with pytest.raises(InputError, match=message):
        args.func(args)
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_rig_renderer_photographs_the_whole_rig(tmp_path):
    # A small run (180 beads, ~18 rows: the rig path needs a bed of some
    # height to line the walls) photographed with the whole rig in view:
    # walls with their outer faces, frame, clamps, table. The photos are
    # wider than the cell, their truth is the rig renderer's, and processing
    # them never gives a wrong phi marked ok (2e-3, the paper's resolution,
    # as above); what it cannot measure surely is said. ~40 s (DEM 25 s).
    folder = tmp_path / "rig"
    small = [a if a != "90" else "180" for a in SMALL]
    args = parse("synth", *small, "--renderer", "rig", "-o", str(folder))
    assert args.func(args) == 0
    assert acquisition.load_run(folder).problems == []
    meta = json.loads((folder / "truth" / "synth.json").read_text())
    assert meta["settings"]["renderer"] == "rig"
    truth = json.loads((folder / "truth" / "photos" / "tap_000003.json").read_text())
    assert truth["homography"] and truth["k1"] == 0.0 and truth["n_beads"] == 180
    from imaging import load_photo

    shapes = [load_photo(p)[0].shape for p in acquisition.load_run(folder).images.values()]
    assert shapes[1][1] > 1.5 * 10.0 * 26.0  # walls, frame and table beside the 10 mm cell
    # One camera for the run: its photos have one size (a frame to share).
    assert len(shapes) == 2 and shapes[0] == shapes[1]
    args = parse("process", str(folder), "-o", str(tmp_path / "out"), "--workers", "1",
                 "--overlays", "0", "--quiet")
    assert args.func(args) == 0
    got = pd.read_csv(tmp_path / "out" / "phi.csv")
    expected = pd.read_csv(folder / "truth" / "phi.csv").set_index("tap")
    for row in got.itertuples():
        if row.status == "ok":
            assert abs(row.phi - expected.phi[row.tap]) < 2e-3, row
        else:
            assert isinstance(row.error, str) and row.error, row
