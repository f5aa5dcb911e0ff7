"""A lens's nominal focal length from EXIF or run.toml, and the keystone it makes known."""

import math

import numpy as np
import pandas as pd
import pytest
import tomli_w
from PIL import Image
from PIL.ExifTags import IFD, Base

import acquisition
from acquisition import InputError
from imaging import ProcessConfig, process_image, process_photo, synthetic, synthetic_rig
from imaging._lens import FILM_DIAGONAL_MM, LENS_REL_ERR, Lens, read_lens
from imaging._setup import PhotoSetup

CELL_MM = 12.0


def _exif(**tags):
    # An EXIF block as Pillow writes it (not tapbed's writer): the tags go in
    # the Exif sub-IFD, by their names in Pillow (which calls the standard's
    # PixelXDimension ExifImageWidth).
    exif = Image.Exif()
    exif.get_ifd(IFD.Exif).update({Base[name]: value for name, value in tags.items()})
    return exif


def _photo(path, shape=(200, 300), **tags):
    grey = np.random.default_rng(0).integers(0, 255, shape, dtype=np.uint8)
    Image.fromarray(grey).save(path, exif=_exif(**tags).tobytes() if tags else b"")
    return path


def test_focal_px_is_the_thin_lens_image_distance():
    # A cell 250 mm from the lens, imaged at 26 px/mm on 4 um pixels: the
    # magnification is 0.104, the image 26 mm behind the lens (6500 px),
    # and the thin lens that does it has 1/F = 1/250 + 1/26.
    focal = 1.0 / (1.0 / 250.0 + 1.0 / 26.0)
    lens = Lens(focal_length_mm=focal, pixel_pitch_mm=0.004)
    assert lens.focal_px(26.0) == pytest.approx(6500.0, rel=1e-12)
    # The renderer's camera states that lens, to whole mm.
    assert synthetic_rig.stated_lens({"pixel_pitch_um": 4.0, "px_per_mm": 26.0}) == (24.0, 0.004)
    with pytest.raises(ValueError, match="focal_length_mm must be a number > 0"):
        Lens(focal_length_mm=0.0, pixel_pitch_mm=0.004)


@pytest.mark.parametrize("suffix", [".jpg", ".png"])
def test_exif_focal_plane_resolution_gives_the_pitch(tmp_path, suffix):
    # 2500 px per cm on the sensor: 4 um pixels; the unit as most cameras write it.
    path = _photo(tmp_path / f"p{suffix}", FocalLength=35.0, FocalPlaneXResolution=2500.0,
                  FocalPlaneResolutionUnit=3)
    lens = read_lens(path, (200, 300))
    assert lens.focal_length_mm == 35.0 and lens.pixel_pitch_mm == pytest.approx(0.004)
    assert lens.rel_err == LENS_REL_ERR and path.name in lens.source
    # Inches when the unit is left out (the standard's default).
    path = _photo(tmp_path / f"q{suffix}", FocalLength=35.0, FocalPlaneXResolution=6350.0)
    assert read_lens(path, (200, 300)).pixel_pitch_mm == pytest.approx(0.004)


def test_a_photo_other_than_the_cameras_frame_states_no_lens(tmp_path):
    # The camera's 1200 x 800 px frame saved at 300 x 200 px: scaled (each
    # pixel four of the sensor's) or cut to its middle quarter (the sensor's
    # own), which its tags cannot tell; its own frame, turned on its side
    # by the EXIF orientation, is the camera's.
    tags = dict(FocalLength=35.0, FocalPlaneXResolution=2500.0, FocalPlaneResolutionUnit=3,
                ExifImageWidth=1200, ExifImageHeight=800)
    assert read_lens(_photo(tmp_path / "small.jpg", **tags), (200, 300)) is None
    turned = read_lens(_photo(tmp_path / "turned.jpg", shape=(300, 200), **dict(
        tags, ExifImageWidth=300, ExifImageHeight=200)), (300, 200))
    assert turned.pixel_pitch_mm == pytest.approx(0.004)


def test_the_35mm_equivalent_gives_the_pitch_through_the_crop(tmp_path):
    # F = 24 mm stated as 36 mm on film: a crop of 1.5, so the 300 x 200
    # photo's diagonal spans the film's over 1.5.
    path = _photo(tmp_path / "p.jpg", FocalLength=24.0, FocalLengthIn35mmFilm=36)
    lens = read_lens(path, (200, 300))
    assert lens.pixel_pitch_mm == pytest.approx(FILM_DIAGONAL_MM / 1.5 / math.hypot(300, 200))
    assert lens.rel_err > LENS_REL_ERR


@pytest.mark.parametrize("tags", [{}, {"FocalLength": 0.0, "FocalPlaneXResolution": 2500.0},
                                  {"FocalLength": 35.0}])
def test_a_lens_not_stated_in_full_is_none(tmp_path, tags):
    # No EXIF; a manual lens's focal length 0 ("unknown"); no pitch.
    assert read_lens(_photo(tmp_path / "p.jpg", **tags), (200, 300)) is None
    (tmp_path / "bad.jpg").write_bytes(b"\xff\xd8 not a jpeg")
    assert read_lens(tmp_path / "bad.jpg", (200, 300)) is None


@pytest.fixture(scope="module")
def keystone():
    # A 12 mm cell of 260 beads, ring light at 24 px per bead, tilted 2
    # degrees: foreshortened along y by 1 - cos(2 deg) = 6.1e-4, which the
    # three lines alone cannot see.
    x, y, z = synthetic.dense_packing(260, CELL_MM, seed=3)
    return synthetic_rig.render_rig(x, y, 1.0, z, cell_width_mm=CELL_MM, style="ring",
                                    px_per_mm=24.0, keystone_deg=2.0, seed=10, margin_mm=2.0)


def test_keystone_read_through_the_lens_the_photos_exif_states(tmp_path, keystone):
    # The photo as the renderer's camera writes it, its EXIF stating a 22 mm
    # lens on 4 um pixels (true: 21.9 mm): the walls' convergence and that
    # focal length give the tilt, and the contacts, which alone fix the
    # scale along y only to ~1.3e-3 on this bed (a warning), are not needed.
    image, truth = keystone
    path = tmp_path / "tap_0001.png"
    synthetic.write_photo(path, image, truth)
    result = process_photo(path, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))
    assert result.diagnostics["lens"]["focal_length_mm"] == 22.0
    faces = result.diagnostics["frame"]["faces"]
    # The pinhole's focal length within the stated one's rounding to whole mm
    # (up to 0.5 mm of 22, 2.3%).
    assert abs(faces["focal_px"] / synthetic_rig._focal_px(truth) - 1.0) < 0.025
    assert abs(faces["tilt_deg"] - 2.0) < 3.0 * faces["tilt_sigma_deg"]
    # The foreshortening known: to a third of itself, a three-sigma reading
    # (the focal length's 5% alone leaves ~6e-5 of the 6.1e-4).
    assert faces["foreshortening_sigma"] < (1.0 - math.cos(math.radians(2.0))) / 3.0
    assert not result.diagnostics["contacts_stretch_y"]["applied"]
    assert "contacts" not in (result.error or "")
    score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
    assert score["recall"] == 1.0 and score["precision"] == 1.0 and score["rms_d"] < 0.005
    # Uncorrected, the foreshortening lowers the beads by 0.005 d at this
    # bed's mean height.
    assert abs(score["bias_d"][1]) < 0.0025
    assert abs(result.phi - truth["phi"]) < min(5e-4, 2.0 * result.phi_err)
    # Without the lens the same photo is only as sure as its contacts.
    plain = process_image(image, ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0))
    assert plain.status == "warning" and "contacts fix the cell's scale" in plain.error
    assert "lens" not in plain.diagnostics


def _run_toml(camera):
    return {"cell": {"width_mm": CELL_MM, "height_mm": 100.0, "gap_mm": 1.15},
            "beads": {"diameter_mm": 1.0, "count": 260}, "pulse": {"nu_hz": 30.0, "gamma": 10.0},
            "window": {"margin_mm": 2.0}, "camera": camera}


@pytest.mark.parametrize("camera,field,words", [
    ({"focal_length_mm": 22.0}, "camera.pixel_pitch_um", "missing; expected a number > 0 um"),
    ({"pixel_pitch_um": 4.0}, "camera.focal_length_mm", "missing; expected a number > 0 mm"),
    ({"focal_length_mm": -22.0, "pixel_pitch_um": 4.0}, "camera.focal_length_mm", "> 0"),
    ({"focal_length_mm": 22.0, "pixel_pitch_um": 4.0, "model": "camera.toml"},
     "camera.focal_length_mm", "either camera.model or camera.focal_length_mm")])
def test_run_toml_lens_keys_are_checked(camera, field, words):
    with pytest.raises(InputError) as err:
        acquisition._config.config_from_dict(_run_toml(camera), "run.toml")
    assert f"run.toml: {field}: " in str(err.value) and words in str(err.value), str(err.value)


def test_process_with_the_lens_run_toml_states(tmp_path, keystone):
    # A machine-vision camera writes no EXIF (a plain PNG); its data sheet's
    # lens and pixels go in run.toml, and every photo of the run is read
    # through them.
    from tapbed.cli import main

    image, truth = keystone
    run = tmp_path / "run"
    (run / "images").mkdir(parents=True)
    Image.fromarray(image).save(run / "images" / "tap_0001.png")
    focal, pitch = synthetic_rig.stated_lens(truth)
    (run / "run.toml").write_text(tomli_w.dumps(_run_toml(
        {"focal_length_mm": focal, "pixel_pitch_um": 1e3 * pitch})))
    out = tmp_path / "out"
    assert main(["process", str(run), "-o", str(out), "--quiet", "--workers", "1"]) == 0
    phi = pd.read_csv(out / "phi.csv")
    assert abs(phi["phi"][0] - truth["phi"]) < min(5e-4, 2.0 * phi["phi_err"][0])
    assert "contacts" not in str(phi["error"][0])


def test_a_front_lit_beds_own_fabric_is_not_taken_for_a_stretch(tmp_path):
    # A bed whose contacts lean toward the vertical, 3e-3 shorter along y
    # than across (heights squeezed about the bottom row), photographed
    # square to the camera under a lamp in front. With the lens's focal
    # length the walls leave no tilt to foreshorten the cell: the contacts'
    # stretch, far past their noise, is left as the packing's own and phi
    # is right, but said (a focal length off would leave one too). Without
    # it the stretch may be a keystone seen through a long lens and is
    # applied, heights and phi put off by it.
    x, y, z = synthetic.dense_packing(260, CELL_MM, seed=3)
    y = 0.5 + (y - 0.5) * (1.0 - 3e-3)
    image, truth = synthetic_rig.render_rig(x, y, 1.0, z, cell_width_mm=CELL_MM, style="front",
                                            px_per_mm=24.0, seed=12, margin_mm=2.0)
    path = tmp_path / "tap_0001.png"
    synthetic.write_photo(path, image, truth)
    config = ProcessConfig(cell_width_mm=CELL_MM, margin_mm=2.0)
    result = process_photo(path, config)
    stretch = result.diagnostics["contacts_stretch_y"]
    assert stretch["value"] < -3.0 * stretch["sigma"] and not stretch["applied"]
    assert abs(result.phi - truth["phi"]) < min(5e-4, 2.0 * result.phi_err)
    assert result.status == "warning" and "packing's own fabric, or that focal length off" \
        in result.error and "EXIF" in result.error
    plain = process_image(image, config)
    assert plain.diagnostics["contacts_stretch_y"]["applied"]
    assert abs(plain.phi - truth["phi"]) > abs(result.phi - truth["phi"])


def test_a_real_cameras_tags_give_its_pixels_within_the_error_claimed():
    # The bundled photo of a photoelastic disk bed (data/real_images: a Nikon
    # D90's, FocalLength 105 mm, FocalLengthIn35mmFilm 157, its frame 4288 x
    # 2848 px) is a 900 x 800 px cut of that frame: it states no lens. Read
    # as the camera's own frame, the 35 mm route gives the D90's pixels, its
    # data sheet's 23.6 mm of sensor over 4288 px (5.50 um), within the error
    # the lens claims (the crop of 1.5 behind the 157 mm is a nominal one).
    from pathlib import Path

    from imaging import load_photo

    path = Path(__file__).resolve().parent / "data" / "real_images" / "PEGS_Step09-0001.jpg"
    assert read_lens(path, load_photo(path)[0].shape) is None
    lens = read_lens(path, (2848, 4288))
    assert lens.focal_length_mm == 105.0 and "FocalLengthIn35mmFilm" in lens.source
    assert abs(lens.pixel_pitch_mm / (23.6 / 4288) - 1.0) < lens.rel_err
