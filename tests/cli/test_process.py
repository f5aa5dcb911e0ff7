"""``tapbed process`` end to end on small run folders of synthetic photos.

Scenes: a 10 mm cell of 150 beads at 26 px/mm (0.23 MPix photos); phi is
checked to the paper's resolution, 1e-3 (see tests/imaging/test_detect.py).
"""

import json
import os
import signal
import stat
import subprocess
import sys
import time
from functools import partial

import numpy as np
import pandas as pd
import pytest
import tomli_w

from acquisition import InputError, synthetic_trace
from imaging import synthetic
from imaging import _batch
from tapbed.cli import main, parse_args
from tapbed.commands import process

RUN = {
    "cell": {"width_mm": 10.0, "height_mm": 150.0, "gap_mm": 1.15},
    "beads": {"diameter_mm": 1.0, "count": 150},
    "pulse": {"nu_hz": 30.0, "gamma": 10.0, "shape": "half-sine"},
    "window": {"margin_mm": 2.0},
    "accelerometer": {"units": "g"},
}


parse = partial(parse_args, "process", "--quiet")


@pytest.fixture
def make_run(tmp_path):
    """``make_run(name, taps=(1, 2, 3), traces=(1, 2), corrupt=(4,))`` -> (folder, truths)."""

    def make(name="run", taps=(1, 2, 3), traces=(1, 2), corrupt=(4,), style="back"):
        folder = tmp_path / name
        (folder / "images").mkdir(parents=True)
        (folder / "run.toml").write_text(tomli_w.dumps(RUN))
        truths = {}
        for tap in taps:
            x, y, z = synthetic.dense_packing(150, 10.0, seed=tap)
            image, truth = synthetic.render(x, y, 1.0, 10.0, z_mm=z, style=style,
                                            px_per_mm=26.0, seed=tap, margin_mm=2.0)
            synthetic.write_photo(folder / "images" / f"tap_{tap:04d}.png", image, truth,
                                  truth_path=tmp_path / f"{name}_truth_{tap}.json")
            truths[tap] = truth
        for tap in corrupt:
            (folder / "images" / f"tap_{tap:04d}.png").write_bytes(b"\x89PNG truncated")
        if traces:
            (folder / "accel").mkdir()
            for tap in traces:
                t, a = synthetic_trace(12.0, 25.0, seed=tap)
                np.savetxt(folder / "accel" / f"tap_{tap:04d}.csv", np.column_stack([t, a]),
                           delimiter=",", header="t_s,a", comments="")
        return folder, truths

    return make


def test_end_to_end_with_a_corrupt_photo(make_run, tmp_path, capsys):
    folder, truths = make_run()
    out = tmp_path / "out"
    args = parse(str(folder), "-o", str(out), "--workers", "2", "--overlays", "2")
    assert args.func(args) == 0
    assert "4 photos (4 processed, 0 already done), 1 with errors" in capsys.readouterr().out
    phi = pd.read_csv(out / "phi.csv", keep_default_na=False)
    assert list(phi.columns)[:9] == ["tap", "image", "gamma", "nu", "phi", "n_beads",
                                     "px_per_mm", "status", "error"]
    assert {"run", "gamma_source", "centroids"} <= set(phi.columns)
    assert phi.tap.tolist() == [1, 2, 3, 4]
    assert phi.status.tolist() == ["ok", "ok", "ok", "error"]
    assert "tap_0004.png" in phi.error[3] and "not a readable" in phi.error[3]
    # Traces at 12 g, 25 Hz for taps 1-2 (2% noise: within 5%); the commanded
    # 10 g, 30 Hz for the others.
    assert phi.gamma_source.tolist() == ["measured", "measured", "commanded", "commanded"]
    assert abs(phi.gamma[0] - 12.0) < 0.6 and abs(phi.nu[1] - 25.0) < 1.25
    assert phi.gamma[2] == 10.0 and phi.nu[3] == 30.0
    for tap, truth in truths.items():
        row = phi[phi.tap == tap].iloc[0]
        assert abs(float(row.phi) - truth["phi"]) <= 1e-3
        assert row.n_beads == 150 and row.run == "run"
        cents = pd.read_csv(out / row.centroids)
        assert list(cents.columns)[:4] == ["x_px", "y_px", "x_mm", "y_mm"]
        score = synthetic.score_detection(cents.x_px, cents.y_px, truth)
        assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert (out / "centroids" / "run" / "tap_0004.csv").is_file()
    assert sorted(p.name for p in (out / "overlays" / "run").iterdir()) == ["tap_0001.png"]
    meta = json.loads((out / "process.json").read_text())
    assert meta["photos"] == 4 and meta["errors"] == 1 and "opencv" in meta["versions"]
    assert not list(out.rglob("*.tmp"))


def test_second_call_skips_what_is_done(make_run, tmp_path, capsys):
    folder, _ = make_run(traces=())
    out = tmp_path / "out"
    args = parse(str(folder), "-o", str(out), "--workers", "1")
    assert args.func(args) == 0
    first = pd.read_csv(out / "phi.csv", keep_default_na=False)
    capsys.readouterr()
    assert args.func(args) == 0
    assert "(0 processed, 4 already done)" in capsys.readouterr().out
    pd.testing.assert_frame_equal(first, pd.read_csv(out / "phi.csv", keep_default_na=False))
    # A photo replaced since (here: the corrupt one fixed) is done again.
    x, y, z = synthetic.dense_packing(150, 10.0, seed=9)
    image, _ = synthetic.render(x, y, 1.0, 10.0, z_mm=z, style="back", px_per_mm=26.0, seed=9)
    synthetic.write_photo(folder / "images" / "tap_0004.png", image, {},
                          truth_path=tmp_path / "t4.json")
    assert args.func(args) == 0
    assert "(1 processed, 3 already done), 0 with errors" in capsys.readouterr().out


def test_several_runs_share_photo_names(make_run, tmp_path):
    a, _ = make_run("a", taps=(1, 2), corrupt=(), traces=())
    b, _ = make_run("b", taps=(1,), corrupt=(), traces=(), style="ring")
    out = tmp_path / "out"
    args = parse(str(a), str(b), "-o", str(out), "--workers", "1")
    assert args.func(args) == 0
    phi = pd.read_csv(out / "phi.csv")
    assert phi.run.tolist() == ["a", "a", "b"] and phi.tap.tolist() == [1, 2, 1]
    assert (out / "centroids" / "a" / "tap_0001.csv").is_file()
    assert (out / "centroids" / "b" / "tap_0001.csv").is_file()


def test_bad_input_is_one_line_naming_the_field(make_run, tmp_path):
    folder, _ = make_run(taps=(1,), corrupt=(), traces=())
    bad = dict(RUN, cell={"width_mm": -3.0, "height_mm": 150.0, "gap_mm": 1.15})
    (folder / "run.toml").write_text(tomli_w.dumps(bad))
    args = parse(str(folder), "-o", str(tmp_path / "out"))
    with pytest.raises(InputError) as err:
        args.func(args)
    assert "run.toml" in str(err.value) and "cell.width_mm" in str(err.value)
    assert "\n" not in str(err.value)
    with pytest.raises(InputError, match="--workers"):
        args = parse(str(folder), "-o", str(tmp_path / "out"), "--workers", "0")
        args.func(args)
    with pytest.raises(InputError, match="expected a run folder"):
        args = parse(str(tmp_path / "nowhere"), "-o", str(tmp_path / "out"))
        args.func(args)


def test_through_the_tapbed_command(make_run, tmp_path, capsys):
    # The real entry point: a bad run.toml is one line on stderr, exit 2.
    folder, _ = make_run(taps=(1,), corrupt=(), traces=())
    (folder / "run.toml").write_text(tomli_w.dumps(dict(RUN, beads={"diameter_mm": 1.0})))
    capsys.readouterr()
    assert main(["process", str(folder), "-o", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "beads.count" in err and "run.toml" in err


def read_bytes(out):
    """Every result file of a process output folder -> bytes.

    Not the records in photos/ nor process.json: they hold timings.
    """
    files = [p.relative_to(out) for p in sorted(out.rglob("*")) if p.is_file()]
    return {p.as_posix(): (out / p).read_bytes() for p in files
            if p.parts[0] != "photos" and p.name != "process.json"}


def test_an_internal_error_is_never_kept(make_run, tmp_path, monkeypatch, capsys):
    import imaging

    folder, _ = make_run(taps=(1, 2), corrupt=(), traces=())
    out = tmp_path / "out"
    real = imaging.process_photo

    def broken(path, config):
        if path.endswith("tap_0002.png"):
            raise RuntimeError("a bug")
        return real(path, config)

    monkeypatch.setattr(imaging, "process_photo", broken)
    args = parse(str(folder), "-o", str(out), "--workers", "1")
    assert args.func(args) == 1
    assert "failed inside tapbed" in capsys.readouterr().err
    phi = pd.read_csv(out / "phi.csv", keep_default_na=False)
    assert phi.status.tolist() == ["ok", "error"]
    assert "tap_0002.png: internal error" in phi.error[1]
    assert "RuntimeError('a bug')" in phi.error[1]
    assert not (out / "photos" / "run" / "tap_0002.json").exists()
    assert json.loads((out / "process.json").read_text())["internal_errors"] == 1

    # An interruption inside compiled code surfaces as another error with the
    # KeyboardInterrupt in its chain: it stops the run and is kept nowhere.
    def interrupted(path, config):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as err:
            raise SystemError("returned a result with an exception set") from err

    monkeypatch.setattr(imaging, "process_photo", interrupted)
    with pytest.raises(KeyboardInterrupt):
        args.func(args)
    assert not (out / "photos" / "run" / "tap_0002.json").exists()

    monkeypatch.setattr(imaging, "process_photo", real)
    assert args.func(args) == 0
    assert "(1 processed, 1 already done), 0 with errors" in capsys.readouterr().out
    # A redo that fails inside tapbed shows its failure, not the record it replaces.
    (folder / "run.toml").write_text(tomli_w.dumps(dict(RUN, window={"margin_mm": 3.0})))
    monkeypatch.setattr(imaging, "process_photo", broken)
    assert args.func(args) == 1
    phi = pd.read_csv(out / "phi.csv", keep_default_na=False)
    assert phi.status.tolist() == ["ok", "error"] and "internal error" in phi.error[1]


def test_results_follow_the_run_toml(make_run, tmp_path, capsys, monkeypatch):
    import acquisition

    folder, _ = make_run(taps=(1, 2), corrupt=(), traces=(1,))
    out = tmp_path / "out"
    args = parse(str(folder), "-o", str(out), "--workers", "1")
    assert args.func(args) == 0
    first = pd.read_csv(out / "phi.csv")
    capsys.readouterr()

    # The window decides phi: a wider margin redoes every photo, and says why.
    (folder / "run.toml").write_text(tomli_w.dumps(dict(RUN, window={"margin_mm": 3.0})))
    assert args.func(args) == 0
    captured = capsys.readouterr()
    assert "(2 processed, 0 already done)" in captured.out
    assert "2 photo(s) done again, made with other settings: window.margin_mm 2.0 -> 3.0" \
        in captured.err and str(folder) in captured.err
    second = pd.read_csv(out / "phi.csv")
    assert (second.phi != first.phi).all()
    # ... and the result is exactly a fresh run's with the new settings.
    fresh = tmp_path / "fresh"
    assert process.run(parse(str(folder), "-o", str(fresh), "--workers", "1")) == 0
    assert read_bytes(out) == read_bytes(fresh)

    # Gamma and nu are read on every call: the commanded ones from run.toml
    # and the measured ones from the traces, with nothing redone.
    (folder / "run.toml").write_text(tomli_w.dumps(
        dict(RUN, window={"margin_mm": 3.0}, pulse=dict(RUN["pulse"], gamma=14.0))))
    t, a = synthetic_trace(6.0, 25.0, seed=1)
    np.savetxt(folder / "accel" / "tap_0001.csv", np.column_stack([t, a]), delimiter=",",
               header="t_s,a", comments="")
    capsys.readouterr()
    assert args.func(args) == 0
    assert "(0 processed, 2 already done)" in capsys.readouterr().out
    third = pd.read_csv(out / "phi.csv")
    assert abs(third.gamma[0] - 6.0) < 0.3 and third.gamma[1] == 14.0  # 2% noise: 5%
    pd.testing.assert_series_equal(third.phi, second.phi)

    # The camera's scale is checked against the walls': a result depends on it.
    (folder / "run.toml").write_text(tomli_w.dumps(
        dict(RUN, window={"margin_mm": 3.0}, camera={"px_per_mm": 26.0})))
    assert args.func(args) == 0
    captured = capsys.readouterr()
    assert "(2 processed, 0 already done)" in captured.out
    assert "camera.px_per_mm None -> 26.0" in captured.err

    # So does the code: another tapbed version, or edited imaging code under
    # the same version (an editable install), redoes the photos.
    version = acquisition.package_version()
    with monkeypatch.context() as patch:
        patch.setattr(acquisition, "package_version", lambda: "0.0.0-other")
        assert args.func(args) == 0
    assert f"tapbed {version} -> 0.0.0-other" in capsys.readouterr().err
    monkeypatch.setattr(_batch, "_code_digest", lambda: "edited")
    assert args.func(args) == 0
    captured = capsys.readouterr()
    assert "(2 processed, 0 already done)" in captured.out
    assert "imaging code changed" in captured.err


def _strict_json(text):
    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")
    return json.loads(text, parse_constant=refuse)


def test_records_are_json_and_a_damaged_centroid_file_is_redone(make_run, tmp_path, capsys):
    folder, _ = make_run(taps=(1, 2), corrupt=(3,), traces=())
    out = tmp_path / "out"
    args = parse(str(folder), "-o", str(out), "--workers", "1")
    assert args.func(args) == 0
    failed = _strict_json((out / "photos" / "run" / "tap_0003.json").read_text())
    assert failed["status"] == "error" and failed["phi"] is None
    for path in [*(out / "photos" / "run").iterdir(), out / "process.json"]:
        _strict_json(path.read_text())
    phi = pd.read_csv(out / "phi.csv")
    assert np.isnan(phi.phi[2]) and np.isnan(phi.px_per_mm[2])
    before = read_bytes(out)
    capsys.readouterr()

    (out / "centroids" / "run" / "tap_0001.csv").write_text("")
    (out / "centroids" / "run" / "tap_0002.csv").unlink()
    assert args.func(args) == 0
    captured = capsys.readouterr()
    assert "(2 processed, 1 already done)" in captured.out
    assert "2 photo(s) done again, its centroid file is missing or changed" in captured.err
    assert read_bytes(out) == before


def test_outputs_honour_the_umask(make_run, tmp_path):
    folder, _ = make_run(taps=(1,), corrupt=(), traces=())
    out = tmp_path / "out"
    for mask in (0o027, 0o002):
        old = os.umask(mask)
        try:
            assert process.run(parse(str(folder), "-o", str(out / oct(mask)),
                                     "--workers", "1")) == 0
        finally:
            os.umask(old)
        files = [p for p in (out / oct(mask)).rglob("*") if p.is_file()]
        assert len(files) >= 5  # phi.csv, process.json, a centroid file, a record, an overlay
        for path in files:
            assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask, path


def test_run_folder_problems_are_said_on_the_console_and_kept(make_run, tmp_path, capsys):
    folder, _ = make_run(taps=(1, 2), corrupt=(), traces=())
    (folder / "images" / "tap_0003.png").symlink_to(tmp_path / "nowhere.png")
    (folder / "images" / "tap_0004.png").mkdir()
    (folder / "images" / "tap_1.png").write_bytes((folder / "images" / "tap_0001.png")
                                                  .read_bytes())
    out = tmp_path / "out"
    assert process.run(parse(str(folder), "-o", str(out), "--workers", "1")) == 0
    err = capsys.readouterr().err
    problems = json.loads((out / "process.json").read_text())["runs"][0]["problems"]
    for words in ("tap_0003.png (a link to", "tap_0004.png (a folder, not a photo)",
                  "tap 1 has 2 photos (tap_0001.png, tap_1.png)"):
        assert words in err and any(words in p for p in problems), words
    assert all(str(folder) in line for line in err.splitlines() if "tap_000" in line)
    assert pd.read_csv(out / "phi.csv").tap.tolist() == [1, 2]


@pytest.mark.parametrize("layout", ["missing", "empty", "only_unusable"])
def test_a_run_without_photos_is_an_error(make_run, tmp_path, layout):
    good, _ = make_run("good", taps=(1,), corrupt=(), traces=())
    folder, _ = make_run("bare", taps=(), corrupt=(), traces=())
    if layout == "missing":
        (folder / "images").rmdir()
    elif layout == "only_unusable":
        (folder / "images" / "tap_0001.png").symlink_to(tmp_path / "nowhere.png")
    out = tmp_path / "out"
    with pytest.raises(InputError) as err:
        process.run(parse(str(good), str(folder), "-o", str(out)))
    text = str(err.value)
    assert "\n" not in text and str(folder) in text and "images/" in text
    assert not out.exists()  # checked before any work


def _records(out):
    return len(list((out / "photos").glob("*/*.json"))) if (out / "photos").is_dir() else 0


@pytest.mark.slow
def test_ctrl_c_with_two_workers_and_resume_give_an_uninterrupted_run(make_run, tmp_path):
    """SIGINT to the process group of ``tapbed process --workers 2``, again and again.

    Ctrl-C in a terminal reaches every process of the group, the pool's
    workers too. Each chain of calls is interrupted at random moments (one
    while the command starts its work, the others while photos are under
    way), then resumed to its end: the result files must be those of a run
    never interrupted. (A Ctrl-C while Python is still importing tapbed
    comes before the command runs, and is not tested here.)
    """
    folder, _ = make_run(taps=tuple(range(1, 11)), corrupt=(11,), traces=(1, 2, 3))
    ref = tmp_path / "ref"
    assert process.run(parse(str(folder), "-o", str(ref), "--workers", "1")) == 0
    expected = read_bytes(ref)
    rng = np.random.default_rng(15)
    cmd = [sys.executable, "-m", "tapbed", "process", str(folder), "--workers", "2", "--quiet",
           "-o"]
    for chain in range(2):
        out = tmp_path / f"chain{chain}"
        for k in range(3):
            before = _records(out)
            with subprocess.Popen(cmd + [str(out)], start_new_session=True, text=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE) as proc:
                if k == 0:
                    # From when the command makes its output folder: its
                    # checks, the warm-up, the pool's start, the first photos.
                    while proc.poll() is None and not out.exists():
                        time.sleep(0.05)
                    time.sleep(rng.uniform(0.0, 2.0))
                else:
                    # Once this call has finished a photo, its workers are busy.
                    while proc.poll() is None and _records(out) == before:
                        time.sleep(0.05)
                    time.sleep(rng.uniform(0.0, 1.0))
                if proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGINT)
                said, err = proc.communicate(timeout=300)
            # 130 and the command's own line, or 0 if it had finished (or
            # killed by the signal if it came as Python was exiting after
            # the summary line: nothing was left to do).
            finished = "tapbed process:" in said
            assert proc.returncode in (0, 130) or (
                finished and proc.returncode == -signal.SIGINT), (said, err)
            assert "Traceback" not in err, err
            if proc.returncode == 130:
                assert "interrupted" in err, err
        final = subprocess.run(cmd + [str(out)], capture_output=True, text=True, timeout=300)
        assert final.returncode == 0, final.stderr
        assert read_bytes(out) == expected
        assert not list(out.rglob("*.tmp"))


def test_a_worker_that_dies_loses_no_photo(make_run, tmp_path, monkeypatch, capsys):
    import imaging

    folder, _ = make_run(taps=(1, 2, 3), corrupt=(), traces=())
    out = tmp_path / "out"
    real = imaging.process_photo

    def dies(path, config):
        if path.endswith("tap_0002.png"):
            os._exit(9)  # as a worker killed by the system would
        return real(path, config)

    monkeypatch.setattr(imaging, "process_photo", dies)
    args = parse(str(folder), "-o", str(out), "--workers", "2")
    assert args.func(args) == 1
    phi = pd.read_csv(out / "phi.csv", keep_default_na=False)
    assert "tap_0002.png: internal error" in phi.error[1]
    assert not (out / "photos" / "run" / "tap_0002.json").exists()
    monkeypatch.setattr(imaging, "process_photo", real)
    capsys.readouterr()
    assert args.func(args) == 0
    assert "0 with errors" in capsys.readouterr().out
    assert (pd.read_csv(out / "phi.csv").status == "ok").all()


def test_a_jpeg_turned_by_its_exif_tag_is_measured_upright(make_run, tmp_path):
    from PIL import Image

    folder, truths = make_run(taps=(1,), corrupt=(), traces=())
    png = folder / "images" / "tap_0001.png"
    upright = np.asarray(Image.open(png))
    # Stored a quarter turn anticlockwise, tagged "turn clockwise to view"
    # (orientation 6), as a camera held on its side writes it.
    exif = Image.Exif()
    exif[0x0112] = 6
    Image.fromarray(np.ascontiguousarray(np.rot90(upright, 1))).save(
        folder / "images" / "tap_0001.jpg", exif=exif, quality=95)
    png.unlink()
    out = tmp_path / "out"
    assert process.run(parse(str(folder), "-o", str(out), "--workers", "1")) == 0
    row = pd.read_csv(out / "phi.csv", keep_default_na=False).iloc[0]
    assert row.status == "ok" and row.n_beads == 150
    # JPEG at quality 95 moves centroids by a few hundredths of a pixel: phi
    # stays within the paper's resolution, 1e-3.
    assert abs(float(row.phi) - truths[1]["phi"]) <= 1e-3


def test_a_fixed_cameras_run_is_measured_in_one_frame(tmp_path, capsys):
    # Four taps by one rig (a 12 mm cell at 24 px per bead, a 2-degree
    # keystone through JPEG 60, the lens in the photos' EXIF): the cell's
    # frame is fitted once over them, kept beside the results, and every
    # photo placed in it; the frame stays while its photos do. With
    # camera.fixed = false each photo takes its own, and is done again.
    from imaging import synthetic_rig

    folder = tmp_path / "run"
    (folder / "images").mkdir(parents=True)
    run = dict(RUN, cell=dict(RUN["cell"], width_mm=12.0), beads={"diameter_mm": 1.0,
                                                                  "count": 260})
    (folder / "run.toml").write_text(tomli_w.dumps(run))
    _, y, _ = synthetic.dense_packing(260, 12.0, seed=3)
    for k in range(4):
        x, yk, z = synthetic.dense_packing(260, 12.0, seed=3 + k)
        image, truth = synthetic_rig.render_rig(
            x, yk, 1.0, z, cell_width_mm=12.0, style="front", px_per_mm=24.0, keystone_deg=2.0,
            jpeg_quality=60, seed=10, noise_seed=20 + k, view_top_mm=float((y + 0.5).max() + 6),
            margin_mm=2.0)
        synthetic.write_photo(folder / "images" / f"tap_{k:04d}.png", image, truth,
                              truth_path=tmp_path / f"truth_{k}.json")
    out = tmp_path / "out"
    args = parse(str(folder), "-o", str(out), "--workers", "1")
    assert args.func(args) == 0
    assert "the cell's frame fitted over 4 photos" in capsys.readouterr().err
    frame = _strict_json((out / "frames" / "run.json").read_text())
    assert len(frame["stamps"]) == 4 and frame["frame"]["photos"] == [
        str(folder / "images" / f"tap_{k:04d}.png") for k in range(4)]
    records = [_strict_json(p.read_text()) for p in sorted((out / "photos" / "run").glob("*"))]
    assert [r["diagnostics"]["frame"]["run_frame"]["photos"] for r in records] == [4] * 4
    assert args.func(args) == 0
    assert "(0 processed, 4 already done)" in capsys.readouterr().out

    (folder / "run.toml").write_text(tomli_w.dumps(dict(run, camera={"fixed": False})))
    assert args.func(args) == 0
    captured = capsys.readouterr()
    assert "(4 processed, 0 already done)" in captured.out
    assert "camera.fixed True -> False" in captured.err
    records = [_strict_json(p.read_text()) for p in sorted((out / "photos" / "run").glob("*"))]
    assert not any("run_frame" in r["diagnostics"]["frame"] for r in records)
