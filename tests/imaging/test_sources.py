"""Tap photos from TIFF stacks and videos give exactly the phi of the same stills."""

import shutil
from pathlib import Path

import av
import cv2
import numpy as np
import pandas as pd
import pytest
import tifffile

import acquisition
import imaging
from acquisition import Frame, InputError

SAMPLE = acquisition.load_run(
    Path(__file__).resolve().parents[2] / "sample_data" / "experiment" / "nu25hz_g04.0")
TAPS = list(SAMPLE.images)[:3]


def _stills(bits=8):
    images = [cv2.imread(str(SAMPLE.images[t]), cv2.IMREAD_UNCHANGED) for t in TAPS]
    assert all(im.ndim == 2 and im.dtype == np.uint8 for im in images)
    # A stack's pages and a video's frames share one size: the photos get
    # more of the empty space above the bed and right of the cell.
    h = max(im.shape[0] for im in images)
    w = max(im.shape[1] for im in images)
    images = [cv2.copyMakeBorder(im, h - im.shape[0], 0, 0, w - im.shape[1],
                                 cv2.BORDER_REPLICATE) for im in images]
    # 16 bit: the same picture spread over the full range, as a 16-bit camera writes it.
    return images if bits == 8 else [im.astype(np.uint16) * 257 for im in images]


def _run(tmp_path, name, traces=None):
    run = tmp_path / name
    (run / "images").mkdir(parents=True)
    shutil.copy(SAMPLE.path / "run.toml", run)
    if traces is not None:
        (run / "accel").mkdir()
        for tap, table in traces.items():
            table.to_csv(run / "accel" / f"tap_{tap:06d}.csv", index=False)
    return run


def _write_video(path, frames, fps):
    with av.open(str(path), "w") as container:
        stream = container.add_stream("ffv1", rate=fps)  # lossless
        stream.height, stream.width = frames[0].shape
        stream.pix_fmt = "gray"
        for image in frames:
            container.mux(stream.encode(av.VideoFrame.from_ndarray(image, format="gray")))
        container.mux(stream.encode())


def _still_run(tmp_path, name, bits=8, traces=None):
    run = _run(tmp_path, name, traces)
    for tap, image in zip(TAPS, _stills(bits)):
        cv2.imwrite(str(run / "images" / f"tap_{tap:06d}.png"), image)
    return run


def _results(run, out):
    table = imaging.process_run(run, out)
    centroids = [(out / c).read_bytes() for c in table.centroids]
    return table.drop(columns=["image", "centroids", "run"]), centroids


@pytest.mark.slow
@pytest.mark.parametrize("bits", [8, 16])
def test_a_tiff_stack_gives_the_stills_phi(tmp_path, bits):
    stills = _still_run(tmp_path, f"stills{bits}", bits)
    stack = _run(tmp_path, f"stack{bits}")
    # Pages are consecutive taps from the number in the stack's name.
    tifffile.imwrite(stack / "images" / f"taps_{TAPS[0]:06d}.tif", np.stack(_stills(bits)),
                     photometric="minisblack")
    expected, expected_centroids = _results(stills, tmp_path / "out-stills")
    got, got_centroids = _results(stack, tmp_path / "out-stack")
    assert (expected.status == "ok").all() and len(expected) == len(TAPS)
    pd.testing.assert_frame_equal(got, expected)  # lossless: exactly equal
    assert got_centroids == expected_centroids
    phi = pd.read_csv(tmp_path / "out-stack" / "phi.csv")
    assert phi.image.tolist() == [f"taps_{TAPS[0]:06d}.tif#{k}" for k in range(len(TAPS))]


@pytest.mark.slow
def test_a_lossless_video_gives_the_stills_phi_from_frames_csv_or_the_traces(tmp_path):
    expected, expected_centroids = _results(
        _still_run(tmp_path, "stills", traces={t: pd.read_csv(SAMPLE.traces[t]) for t in TAPS}),
        tmp_path / "out-stills")
    assert (expected.status == "ok").all() and (expected.gamma_source == "measured").all()

    # frames.csv picks the frames: the taps in reverse order, with a blank between.
    blank = np.zeros_like(_stills()[0])
    listed = _run(tmp_path, "listed")
    _write_video(listed / "images" / "run.mkv",
                 [im for still in reversed(_stills()) for im in (blank, still)], fps=10)
    pd.DataFrame({"tap": TAPS, "file": "run.mkv",
                  "frame": [2 * (len(TAPS) - 1 - k) + 1 for k in range(len(TAPS))]}
                 ).to_csv(listed / "frames.csv", index=False)
    got, got_centroids = _results(listed, tmp_path / "out-listed")
    pd.testing.assert_frame_equal(got.drop(columns=["gamma", "nu", "gamma_source"]),
                                  expected.drop(columns=["gamma", "nu", "gamma_source"]))
    assert got_centroids == expected_centroids

    # The traces pick them: tap k's trace is shifted onto the rig's clock at
    # k s; the video, at 10 frames/s, shows the bed shaking (blank) for the
    # first 0.3 s after each tap starts and at rest (the still) after.
    # A pulse ends within the trace's 0.14 s, so a 0.5 s settling delay
    # lands on frame 5-7 of each second, at rest.
    traces = {}
    for k, tap in enumerate(TAPS):
        table = pd.read_csv(SAMPLE.traces[tap])
        traces[tap] = table.assign(t_s=table.t_s + k)
    timed = _run(tmp_path, "timed", traces)
    _write_video(timed / "images" / "run.avi",
                 [blank if j < 3 else still for still in _stills() for j in range(10)], fps=10)
    toml = (timed / "run.toml").read_text()
    (timed / "run.toml").write_text(toml + "\n[video]\nsettle_s = 0.5\n")
    run = acquisition.resolve_frames(acquisition.load_run(timed))
    assert all(isinstance(f, Frame) and 5 <= f.index - 10 * k <= 7
               for k, f in enumerate(run.images.values()))
    assert not any("run.avi" in p for p in run.problems)
    got, got_centroids = _results(timed, tmp_path / "out-timed")
    pd.testing.assert_frame_equal(got, expected)  # Gamma too: the same traces, shifted
    assert got_centroids == expected_centroids

    # Too short a delay takes the shaking bed: no phi, and the row says so.
    (timed / "run.toml").write_text(toml + "\n[video]\nsettle_s = 0.0\n")
    early = imaging.process_run(timed, tmp_path / "out-early")
    assert (early.status == "error").all()
    (timed / "run.toml").write_text(toml + "\n[video]\nsettle = 0.5\n")
    with pytest.raises(InputError, match="run.toml.*video.settle.*did you mean"):
        acquisition.load_run(timed)
    (timed / "run.toml").write_text(toml)
    with pytest.raises(InputError, match="run.toml.*video.settle_s"):
        acquisition.resolve_frames(acquisition.load_run(timed))


def test_frame_addresses_and_bad_frames(tmp_path):
    stack = tmp_path / "s.tif"
    tifffile.imwrite(stack, np.full((2, 32, 32), 200, np.uint8), photometric="minisblack")
    grey, bits = imaging.load_photo(Frame(stack, 1))
    assert bits == 8 and grey.shape == (32, 32) and np.allclose(grey, 200 / 255)
    assert str(Frame(stack, 1)) == f"{stack}#1" and Frame(stack, 1).name == "s.tif#1"
    assert acquisition.image_stem("s.tif#1") == Frame(stack, 1).stem == "s_frame000001"
    assert acquisition.image_stem("tap_000016.png") == "tap_000016"
    with pytest.raises(imaging.PhotoError, match=r"s.tif#2: the stack has 2 pages"):
        imaging.load_photo(f"{stack}#2")
    with pytest.raises(imaging.PhotoError, match="no such"):
        imaging.load_photo(tmp_path / "v.mp4#0")
    # A still whose own name has a '#' is a still.
    cv2.imwrite(str(tmp_path / "odd#3.png"), np.full((32, 32), 10, np.uint8))
    assert imaging.load_photo(tmp_path / "odd#3.png")[0].shape == (32, 32)
