"""Run folders: tap matching by the last integer of the name; problems reported, not fatal."""

import pytest

from acquisition import InputError, load_run, tap_number


@pytest.mark.parametrize(("name", "tap"), [
    ("tap_0042.png", 42), ("IMG_2011_07.jpg", 7), ("run3_tap17.csv", 17),
    ("0005.tiff", 5), ("photo.png", None), ("run12.tap.png", 12),
])
def test_tap_number_is_the_last_integer(name, tap):
    assert tap_number(name) == tap


def test_clean_run_has_no_problems(make_run):
    run = load_run(make_run())
    assert list(run.images) == [1, 2, 3, 4, 5] and list(run.traces) == [1, 2, 3, 4, 5]
    assert run.problems == []
    assert run.name == "run" and run.taps == [1, 2, 3, 4, 5]
    assert run.images[3].name == "tap_0003.png"


def test_gaps_and_orphans_are_reported(make_run):
    run = load_run(make_run(photos=[1, 2, 5, 6, 7, 10], traces=[1, 2, 3, 5, 6, 7, 11]))
    text = "\n".join(run.problems)
    assert "images/: 4 tap(s) missing from the numbering 1-10: 3-4, 8-9" in text
    assert "accel/: 2 trace(s) without a photo: taps 3, 11" in text
    assert "images/: 1 photo(s) without a trace: taps 10" in text
    assert list(run.images) == [1, 2, 5, 6, 7, 10]


def test_duplicates_keep_the_first_name(make_run):
    folder = make_run(photos=[1, 2], traces=None)
    (folder / "images" / "tap_2.tif").touch()
    (folder / "images" / "readme.txt").touch()
    (folder / "images" / "blank.png").touch()
    (folder / "images" / ".DS_Store").touch()
    run = load_run(folder)
    assert run.images[2].name == "tap_0002.png"
    assert len(run.problems) == 3
    text = "\n".join(run.problems)
    assert "tap 2 has 2 photos (tap_0002.png, tap_2.tif); using tap_0002.png" in text
    assert "1 file(s) that are not photos" in text and "readme.txt" in text
    assert "1 photo(s) without a tap number in the name, ignored (blank.png)" in text


def test_without_accel_traces_are_not_expected(make_run):
    run = load_run(make_run(traces=None))
    assert run.traces == {} and run.problems == []


def test_missing_images_folder_is_a_problem(make_run):
    folder = make_run(photos=[])
    (folder / "images").rmdir()
    run = load_run(folder)
    assert run.problems == ["images/: missing; no photos to process",
                            "accel/: 5 trace(s) without a photo: taps 1-5"]


def test_bad_or_missing_run_toml_is_fatal(make_run, valid_run, tmp_path):
    with pytest.raises(InputError, match="expected a run folder"):
        load_run(tmp_path / "nowhere")
    valid_run["pulse"]["nu_hz"] = -30.0
    folder = make_run(config=valid_run, traces=None)
    with pytest.raises(InputError, match=r"run.toml: pulse.nu_hz: expected a number > 0 Hz"):
        load_run(folder)
    (folder / "run.toml").unlink()
    with pytest.raises(InputError, match="run.toml: missing"):
        load_run(folder)


def test_dangling_link_folder_named_like_a_photo_and_empty_images(make_run, tmp_path):
    folder = make_run(photos=[1, 2], traces=None)
    (folder / "images" / "tap_0003.png").symlink_to(tmp_path / "gone.png")
    (folder / "images" / "tap_0004.tif").mkdir()
    (folder / "images" / "notes").mkdir()  # a folder not named like a photo is no problem
    run = load_run(folder)
    assert list(run.images) == [1, 2]
    (line,) = run.problems
    assert line.startswith("images/: 2 photo(s) that cannot be read, ignored")
    assert "tap_0003.png (a link to" in line and "gone.png, which does not exist" in line
    assert "tap_0004.tif (a folder, not a photo)" in line

    empty = make_run(name="empty", photos=[], traces=None)
    (empty / "images" / "tap_0001.png").symlink_to(tmp_path / "gone.png")
    run = load_run(empty)
    assert run.images == {}
    assert run.problems[-1].startswith("images/: no photos (.png, .tif")
