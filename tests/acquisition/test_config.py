"""run.toml validation: every bad field is one line naming file, field and expectation."""

import numpy as np
import pytest
import tomli_w

from acquisition import (
    AccelerometerConfig,
    BeadsConfig,
    CellConfig,
    InputError,
    PulseConfig,
    RunConfig,
    check_choice,
    check_integer,
    check_number,
    did_you_mean,
    package_version,
    read_run_config,
    require,
    unknown_keys,
    versions,
    write_run_config,
)

DELETE = object()

BAD_FIELDS = [
    # (table, key, value, field named in the error, words the message must hold)
    ("cell", "width_mm", DELETE, "cell.width_mm", "missing; expected a number > 0 mm"),
    ("cell", "width_mm", "28", "cell.width_mm", "got the string '28'"),
    ("cell", "width_mm", -1.0, "cell.width_mm", "expected a number > 0 mm, got -1"),
    ("cell", "height_mm", True, "cell.height_mm", "got the boolean true"),
    ("cell", "gap_mm", 0.9, "cell.gap_mm", "between the bead diameter 1 mm and twice it"),
    ("cell", "gap_mm", 2.5, "cell.gap_mm", "between the bead diameter 1 mm and twice it"),
    ("beads", "diameter_mm", 0, "beads.diameter_mm", "expected a number > 0 mm, got 0"),
    ("beads", "count", 900.5, "beads.count", "expected an integer >= 1, got 900.5"),
    ("beads", "count", 0, "beads.count", "expected an integer >= 1, got 0"),
    ("beads", "count", 100_000, "beads.count", "at most 4849 beads"),
    ("pulse", "nu_hz", -3.0, "pulse.nu_hz", "expected a number > 0 Hz, got -3"),
    ("pulse", "nu_hz", 0.0, "pulse.nu_hz", "expected a number > 0 Hz, got 0"),
    ("pulse", "nu_hz", DELETE, "pulse.nu_hz", "missing; expected a number > 0 Hz"),
    ("pulse", "gamma", "10 g", "pulse.gamma", "got the string '10 g'"),
    ("pulse", "gamma", float("nan"), "pulse.gamma", "expected a number > 0"),
    ("pulse", "shape", "square", "pulse.shape", "one of 'half-sine', got the string 'square'"),
    ("camera", "px_per_mm", 0.0, "camera.px_per_mm", "expected a number > 0 px/mm"),
    ("window", "margin_mm", -1.0, "window.margin_mm", "expected a number >= 0 mm"),
    ("window", "margin_mm", 14.0, "window.margin_mm", "a margin < half the cell width (14 mm)"),
    ("window", "phi_err_max", 0.0, "window.phi_err_max",
     "expected an uncertainty of phi > 0 and <= 1, got 0"),
    ("accelerometer", "units", "G", "accelerometer.units", "(did you mean 'g'?)"),
    ("accelerometer", "units", "V", "accelerometer.sensitivity_mv_per_g",
     'missing; expected a number > 0 mV/g when units = "V"'),
    ("accelerometer", "sensitivity_mv_per_g", -10.0, "accelerometer.sensitivity_mv_per_g",
     "expected a number > 0 mV/g, got -10"),
    ("pulse", "nu_Hz", 30.0, "pulse.nu_Hz", "unknown key (did you mean 'nu_hz'?)"),
    ("window", "margin", 4.0, "window.margin", "unknown key (did you mean 'margin_mm'?)"),
]


def _write(tmp_path, data):
    path = tmp_path / "run.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def test_valid_file_reads(tmp_path, valid_run):
    cfg = read_run_config(_write(tmp_path, valid_run))
    assert cfg.cell.width_mm == 28.0 and cfg.beads.count == 900
    assert cfg.pulse.nu_hz == 30.0 and cfg.pulse.shape == "half-sine"
    assert cfg.camera.px_per_mm == 20.0 and cfg.accelerometer.units == "g"
    assert cfg.cell_width_d == 28.0


def test_optional_tables_take_defaults(tmp_path, valid_run):
    for table in ("camera", "window", "accelerometer"):
        del valid_run[table]
    del valid_run["pulse"]["shape"]
    cfg = read_run_config(_write(tmp_path, valid_run))
    assert cfg.camera.px_per_mm is None
    assert cfg.window.margin_mm == 4.0
    assert cfg.accelerometer.units == "g" and cfg.accelerometer.sensitivity_mv_per_g is None
    assert cfg.pulse.shape == "half-sine"


@pytest.mark.parametrize(("table", "key", "value", "field", "words"), BAD_FIELDS,
                         ids=[f"{t}.{k}={v if v is not DELETE else 'missing'}"
                              for t, k, v, *_ in BAD_FIELDS])
def test_each_bad_field_is_one_line(tmp_path, valid_run, table, key, value, field, words):
    if value is DELETE:
        del valid_run[table][key]
    else:
        valid_run[table][key] = value
    path = _write(tmp_path, valid_run)
    with pytest.raises(InputError) as info:
        read_run_config(path)
    err = info.value
    assert err.source == str(path)
    assert err.field == field
    assert words in err.expected
    assert str(err) == f"{path}: {field}: {err.expected}"
    assert "\n" not in str(err)


def test_every_problem_is_reported_on_its_own_line(tmp_path, valid_run):
    valid_run["pulse"]["nu_hz"] = -3.0
    valid_run["beads"]["count"] = "many"
    valid_run["cell"]["colour"] = "red"
    path = _write(tmp_path, valid_run)
    with pytest.raises(InputError) as info:
        read_run_config(path)
    lines = str(info.value).splitlines()
    assert len(lines) == 3
    assert all(line.startswith(f"{path}: ") for line in lines)
    assert {f for f, _ in info.value.problems} == {"pulse.nu_hz", "beads.count", "cell.colour"}


def test_unknown_table_has_a_hint(tmp_path, valid_run):
    valid_run["pluse"] = {"nu_hz": 30.0}
    with pytest.raises(InputError, match=r"pluse: unknown table \(did you mean 'pulse'\?\)"):
        read_run_config(_write(tmp_path, valid_run))


def test_missing_table(tmp_path, valid_run):
    del valid_run["beads"]
    with pytest.raises(InputError, match="beads: missing table .beads. with diameter_mm, count"):
        read_run_config(_write(tmp_path, valid_run))


def test_table_of_wrong_type(tmp_path, valid_run):
    valid_run["cell"] = 3
    with pytest.raises(InputError, match=r"cell: expected a table \[cell\], got 3"):
        read_run_config(_write(tmp_path, valid_run))


@pytest.mark.parametrize(("make", "words"), [
    (None, "missing; expected a run.toml with [cell], [beads] and [pulse]"),
    (lambda p: p.write_text("[cell\nwidth_mm = 3\n"), "not valid TOML (Expected ']'"),
    (lambda p: p.mkdir(), "is a folder; expected a run.toml"),
    # A Latin-1 degree sign in a comment: 0xb0 is no UTF-8 start byte.
    (lambda p: p.write_bytes("[cell] # 20 \u00b0C\n".encode("latin-1")),
     "not UTF-8 text (byte 0xb0 on line 1)"),
    (lambda p: p.write_bytes(b"[cell]\nwidth_mm = 3\n\x89PNG\r\n\x1a\n\xff\x00"),
     "not UTF-8 text (byte 0x89 on line 3)"),
    # Valid UTF-8 that is still no TOML text: a NUL byte.
    (lambda p: p.write_bytes(b"[cell]\x00\n"), "not valid TOML"),
])
def test_unreadable_files_are_one_line_naming_the_file(tmp_path, make, words):
    path = tmp_path / "run.toml"
    if make:
        make(path)
    with pytest.raises(InputError) as info:
        read_run_config(path)
    assert info.value.source == str(path) and info.value.field is None
    assert words in info.value.expected and "\n" not in str(info.value)


def test_a_byte_order_mark_is_read_past(tmp_path, valid_run):
    path = _write(tmp_path, valid_run)
    plain = read_run_config(path)
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert read_run_config(path) == plain


def test_the_toml_layer_checkers():
    # Each checker must reject what it exists to reject, and return clean values.
    assert check_number(3, "mm", lo=0, lo_open=True) == (3.0, None)
    assert check_number(0, "mm", lo=0, lo_open=True)[1] == "expected a number > 0 mm, got 0"
    assert check_number(float("nan"))[1] == "expected a number, got nan"
    assert check_number(True)[1] == "expected a number, got the boolean true"
    assert check_number(2.0, lo=0, hi=2, hi_open=True, what="a spread")[1] == (
        "expected a spread >= 0 and < 2, got 2")
    assert check_integer(np.int64(4), lo=1) == (4, None)
    assert check_integer(4.0, lo=1)[1] == "expected an integer >= 1, got 4.0"
    assert check_choice("G", ("g", "V"))[1] == "expected one of 'g', 'V', got the string 'G' " \
                                               "(did you mean 'g'?)"
    assert unknown_keys({"nu_Hz": 1, "gamma": 2}, ["nu_hz", "gamma"], "pulse.") == [
        ("pulse.nu_Hz", "unknown key (did you mean 'nu_hz'?); expected one of nu_hz, gamma")]
    assert did_you_mean("zzz", ["gamma"]) == ""
    with pytest.raises(InputError, match=r"^f\.toml: a\.b: expected an integer >= 0, got -1$"):
        require(check_integer(-1, lo=0), "f.toml", "a.b")


@pytest.mark.parametrize("accelerometer", [{"units": "g"}, {"units": "m/s2"},
                                           {"units": "V", "sensitivity_mv_per_g": 100.0}])
def test_write_read_round_trip(tmp_path, valid_run, accelerometer):
    valid_run["accelerometer"] = accelerometer
    cfg = read_run_config(_write(tmp_path, valid_run))
    (tmp_path / "copy").mkdir()
    written = write_run_config(cfg, tmp_path / "copy")
    assert written == tmp_path / "copy" / "run.toml"
    assert read_run_config(written) == cfg
    assert not [p for p in (tmp_path / "copy").iterdir() if p.name != "run.toml"]


def test_dataclasses_validate_on_construction():
    with pytest.raises(InputError, match="pulse.nu_hz: expected a number > 0 Hz, got -1"):
        PulseConfig(nu_hz=-1.0, gamma=5.0)
    with pytest.raises(InputError, match="accelerometer.sensitivity_mv_per_g: missing"):
        AccelerometerConfig(units="V")
    with pytest.raises(InputError, match="cell.gap_mm"):
        RunConfig(CellConfig(28.0, 150.0, 3.0), BeadsConfig(1.0, 900), PulseConfig(30.0, 10.0))
    with pytest.raises(InputError, match="beads: expected a BeadsConfig"):
        RunConfig(CellConfig(28.0, 150.0, 1.15), {"diameter_mm": 1.0}, PulseConfig(30.0, 10.0))
    cfg = RunConfig(CellConfig(28, 150, 1.15), BeadsConfig(1, 900), PulseConfig(30, 10))
    assert isinstance(cfg.cell.width_mm, float) and cfg.window.margin_mm == 4.0


def test_versions_come_from_the_installed_metadata():
    import importlib.metadata

    import cv2

    found = versions("numpy", "cv2")
    assert found["tapbed"] == package_version() == importlib.metadata.version("tapbed")
    assert found["numpy"] == np.__version__ and found["opencv"] == cv2.__version__
    assert set(found) == {"tapbed", "python", "numpy", "opencv"}


@pytest.mark.parametrize(("video", "field", "words"), [
    ({"settle_s": -0.1}, "video.settle_s", "expected a number >= 0 s, got -0.1"),
    ({"settle_s": 0.5, "offset": 2.0}, "video.offset", "did you mean 'offset_s'"),
])
def test_a_bad_video_table_names_its_key(tmp_path, valid_run, video, field, words):
    valid_run["video"] = video
    with pytest.raises(InputError) as info:
        read_run_config(_write(tmp_path, valid_run))
    assert info.value.field == field and words in info.value.expected


def test_the_video_table_round_trips(tmp_path, valid_run):
    valid_run["video"] = {"settle_s": 0.5, "offset_s": -1.25}
    cfg = read_run_config(_write(tmp_path, valid_run))
    assert (cfg.video.settle_s, cfg.video.offset_s) == (0.5, -1.25)
    (tmp_path / "copy").mkdir()
    assert read_run_config(write_run_config(cfg, tmp_path / "copy")) == cfg
