"""Tap photos that are frames of a TIFF stack or a video, not stills.

A run's ``images/`` may hold, besides (or instead of) one still per tap:

- multi-page TIFF stacks (8 or 16 bit; ``.tif``, ``.tiff``), one page per tap;
- video files (``.mp4``, ``.avi``, ``.mkv``, ``.mov``), one frame per tap,
  taken with the bed at rest.

Which frame is which tap, first match wins:

1. ``RUN/frames.csv``, given by the user: columns ``tap`` (the tap number),
   ``file`` (the stack or video, a name in ``images/``) and ``frame`` (the
   page or frame index, 0 for the first). It covers every container of the
   run; a container it does not name is not used.
2. A TIFF stack without it: its pages are consecutive taps, the first being
   the tap number in the file's name (1 when the name has none).
3. A video without it: for each tap whose accelerometer trace gives a pulse,
   the first frame at or after the end of the pulse plus a settling delay.
   The delay, and how the traces' clock maps onto the video's, are set in
   the run's ``run.toml`` (`acquisition.VideoConfig`)::

       [video]
       settle_s = 0.5    # required: wait after the pulse ends, [s]
       offset_s = 0.0    # video time of the traces' t_s = 0, [s] (default 0)

   The traces' ``t_s`` must then run on the rig's clock (the same time base
   for every tap), not restart at 0 for each tap. One video per run.

A frame is addressed as ``<file>#<index>`` (``video.mp4#1234``,
``stack.tif#12``): the name in phi.csv's ``image`` column and the path
`imaging.load_photo` reads. Stills and frames may share a run; a tap given
twice keeps the still.
"""

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from ._run import tap_number
from .errors import InputError

__all__ = ["STACK_SUFFIXES", "VIDEO_SUFFIXES", "Frame", "frame_address", "image_stem",
           "resolve_frames"]

STACK_SUFFIXES = (".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov")
FRAMES_COLUMNS = ("tap", "file", "frame")

_ADDRESS = re.compile(r"^(?P<path>.+)#(?P<index>\d+)$")


@dataclass(frozen=True)
class Frame:
    """One page of a TIFF stack or one frame of a video, standing for a tap's photo.

    Attributes
    ----------
    path : pathlib.Path
        The stack or video file.
    index : int
        The page or frame, 0 for the first.
    """

    path: Path
    index: int

    def __post_init__(self):
        object.__setattr__(self, "path", Path(self.path))
        if not (isinstance(self.index, (int, np.integer)) and self.index >= 0):
            raise ValueError(f"a frame index is an integer >= 0, got {self.index!r}")
        object.__setattr__(self, "index", int(self.index))

    @property
    def name(self):
        """``<file name>#<index>``: the frame's name in phi.csv's ``image`` column."""
        return f"{self.path.name}#{self.index}"

    @property
    def stem(self):
        """A file-name stem for what is written per frame (no ``#``, which URLs cut at)."""
        return f"{self.path.stem}_frame{self.index:06d}"

    def stat(self):
        """The container's `os.stat_result` (a frame changes when its file does)."""
        return self.path.stat()

    def __str__(self):
        return f"{self.path}#{self.index}"


def frame_address(path):
    """``(container path, index)`` for a ``file#index`` address, else None.

    A file that exists under the whole name is a still, whatever its name.
    """
    text = str(path)
    match = _ADDRESS.match(text)
    if match is None or Path(text).exists():
        return None
    return Path(match["path"]), int(match["index"])


def image_stem(name):
    """The stem of the files written for a photo named ``name`` in phi.csv's ``image`` column.

    ``tap_000016.png`` -> ``tap_000016``; a frame ``run.mkv#12`` ->
    ``run_frame000012`` (`Frame.stem`), as ``centroids/`` and ``overlays/``
    name them.
    """
    match = _ADDRESS.match(str(name))
    if match is None:
        return Path(str(name)).stem
    return Frame(Path(match["path"]), int(match["index"])).stem


def _stack_pages(path):
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            return len(tif.pages)
    except (OSError, ValueError, tifffile.TiffFileError):
        return 0  # not a readable TIFF: load_run's still, which fails with its reason


def _read_frames_csv(path, containers):
    try:
        table = pd.read_csv(path)
    except (OSError, ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        raise InputError(path, None, f"a CSV table with columns tap, file, frame ({err})") from err
    missing = [c for c in FRAMES_COLUMNS if c not in table.columns]
    if missing:
        raise InputError(path, missing[0], "a column named "
                                           f"{missing[0]!r} (required: tap, file, frame)")
    frames = {}
    for row in table.itertuples(index=False):
        for field in ("tap", "frame"):
            value = getattr(row, field)
            if not (isinstance(value, (int, np.integer)) and value >= 0):
                raise InputError(path, field, f"integers >= 0, got {value!r}")
        if row.file not in containers:
            raise InputError(path, "file", f"a stack or video in images/ "
                                           f"({', '.join(sorted(containers)) or 'none there'}), "
                                           f"got {row.file!r}")
        if int(row.tap) in frames:
            raise InputError(path, "tap", f"one row per tap, got tap {row.tap} twice")
        frames[int(row.tap)] = Frame(containers[row.file], int(row.frame))
    return frames


def _video_settings(run):
    video = run.config.video
    if video.settle_s is None:
        raise InputError(run.path / "run.toml", "video.settle_s",
                         "the wait after a pulse ends, s (a number >= 0), to take one video "
                         "frame per tap from the traces; or a frames.csv")
    return video.settle_s, video.offset_s or 0.0


def _video_rate(path):
    import av

    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            return float(stream.average_rate or stream.guessed_rate)
    except (OSError, IndexError, av.FFmpegError) as err:
        raise InputError(path, None, f"a readable video with one video stream ({err})") from err


def _frames_from_pulses(run, video, problems):
    """Tap -> the first frame at or after its pulse's end plus the settling delay."""
    from ._trace import analyze_trace, read_trace

    settle, offset = _video_settings(run)
    fps = _video_rate(video)
    frames = {}
    for tap, trace in run.traces.items():
        t, a = read_trace(trace)
        pulse = analyze_trace(t, a, run.config.accelerometer.units,
                              run.config.accelerometer.sensitivity_mv_per_g)
        if pulse.status == "error":
            problems.append(f"accel/{trace.name}: no pulse ({pulse.error}), so no frame of "
                            f"{video.name} for tap {tap}")
            continue
        at_rest = pulse.t0_s + 0.5 / pulse.nu + settle + offset
        # A frame k shows the bed at k / fps: the first one not before at_rest.
        frames[tap] = Frame(video, max(0, math.ceil(at_rest * fps - 1e-6)))
    return frames


def resolve_frames(run):
    """``run`` with its stacks' pages and videos' frames among its photos.

    Parameters
    ----------
    run : RunFolder
        As `load_run` gives it.

    Returns
    -------
    RunFolder
        ``images`` maps each tap to a still (`pathlib.Path`) or a `Frame`,
        in tap order; ``problems`` no longer calls the stacks and videos
        ignored files, and says which taps got no frame. ``run`` itself when
        ``images/`` holds neither.

    Raises
    ------
    InputError
        For a bad ``frames.csv`` or ``[video]`` table, or a video without
        either that would say which frame is which tap.
    """
    folder = run.path / "images"
    if not folder.is_dir():
        return run
    containers = {}
    for path in sorted(folder.iterdir()):
        suffix = path.suffix.lower()
        if path.is_file() and (suffix in VIDEO_SUFFIXES
                               or (suffix in STACK_SUFFIXES and _stack_pages(path) > 1)):
            containers[path.name] = path
    frames_csv = run.path / "frames.csv"
    if not containers and not frames_csv.is_file():
        return run
    problems = [p for p in run.problems
                if not any(name in p for name in containers)
                and not p.startswith("images/: no photos")]
    if frames_csv.is_file():
        frames = _read_frames_csv(frames_csv, containers)
    else:
        frames = {}
        videos = [p for p in containers.values() if p.suffix.lower() in VIDEO_SUFFIXES]
        for path in containers.values():
            if path.suffix.lower() in STACK_SUFFIXES:
                first = tap_number(path.name)
                first = 1 if first is None else first
                frames.update({first + k: Frame(path, k) for k in range(_stack_pages(path))})
        if len(videos) > 1:
            raise InputError(folder, None, f"one video per run to take its frames from the "
                                           f"traces, got {len(videos)}; give a frames.csv")
        if videos:
            frames.update(_frames_from_pulses(run, videos[0], problems))
    stills = {tap: p for tap, p in run.images.items() if p.name not in containers}
    twice = sorted(set(stills) & set(frames))
    if twice:
        problems.append(f"images/: {len(twice)} tap(s) with a still and a frame, using the "
                        f"still: taps {', '.join(map(str, twice[:5]))}"
                        f"{', ...' if len(twice) > 5 else ''}")
    images = dict(sorted({**frames, **stills}.items()))
    return replace(run, images=images, problems=problems)
