"""Run folders: ``run.toml``, ``images/`` and optional ``accel/``, matched by tap number.

A run folder is one pulse setting applied to one bed for many taps::

    RUN/
      run.toml     see `read_run_config`
      images/      one photo per tap; the tap number is the last integer in the file name
      accel/       optional: one CSV per tap, same numbering, columns t_s and a

Problems with the files (gaps in the numbering, two files for one tap, a
trace without a photo, a photo without a trace, a file without a number, a
link to nothing, a folder named like a photo, an ``images/`` folder that is
missing or empty) are collected in `RunFolder.problems`, not raised: a run
with a missing photo is still a run. Only a missing or bad ``run.toml`` is
fatal here; a command with nothing to do in a run (``tapbed process`` and a
run without photos) says so itself.
"""

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from ._config import RunConfig, read_run_config
from .errors import InputError

__all__ = ["IMAGE_SUFFIXES", "RunFolder", "load_run", "tap_number"]

IMAGE_SUFFIXES = (".png", ".tif", ".tiff", ".jpg", ".jpeg")
"""Photo file types a run's ``images/`` may hold (case-insensitive)."""

TRACE_SUFFIXES = (".csv",)

_INTEGER = re.compile(r"\d+")


def tap_number(name):
    """The tap number of a file: the last integer in its name, extension excluded.

    Parameters
    ----------
    name : str or path-like
        A file name or path, e.g. ``"IMG_0042.png"`` or ``"run3_tap17.csv"``.

    Returns
    -------
    int or None
        The number, or None when the name holds no digits.
    """
    found = _INTEGER.findall(Path(name).stem)
    return int(found[-1]) if found else None


@dataclass(frozen=True)
class RunFolder:
    """A loaded run folder.

    Attributes
    ----------
    path : pathlib.Path
        The run folder.
    config : RunConfig
        Its validated ``run.toml``.
    images : dict of int -> pathlib.Path
        Tap number -> photo, in tap order.
    traces : dict of int -> pathlib.Path
        Tap number -> accelerometer CSV, in tap order; empty without ``accel/``.
    problems : list of str
        What is wrong with the files but not fatal, one sentence each.
    """

    path: Path
    config: RunConfig
    images: dict = field(default_factory=dict)
    traces: dict = field(default_factory=dict)
    problems: list = field(default_factory=list)

    def __post_init__(self):
        if not isinstance(self.config, RunConfig):
            raise TypeError(f"config must be a RunConfig, got {type(self.config).__name__}")
        object.__setattr__(self, "path", Path(self.path))

    @property
    def name(self):
        """The run's name: its folder's name."""
        return self.path.resolve().name

    @property
    def taps(self):
        """Every tap number seen, photos and traces together, sorted."""
        return sorted(set(self.images) | set(self.traces))


def _ranges(numbers):
    """``[1, 2, 3, 7, 9, 10]`` -> ``"1-3, 7, 9-10"``."""
    numbers = sorted(numbers)
    parts, start = [], None
    for k, n in enumerate(numbers):
        if start is None:
            start = n
        if k + 1 == len(numbers) or numbers[k + 1] != n + 1:
            parts.append(str(n) if n == start else f"{start}-{n}")
            start = None
    return ", ".join(parts)


def _scan(folder, suffixes, kind, problems):
    """Tap number -> file for the files of ``folder`` with one of ``suffixes``."""
    found, duplicates, unnumbered, foreign, unusable = {}, {}, [], [], []
    for path in sorted(folder.iterdir()):
        if path.name.startswith("."):
            continue
        if not path.is_file():
            # Only what looks like one of the files is worth a word: a
            # sub-folder of notes is not, a folder "tap_0003.png" is.
            if path.is_symlink() and not path.exists():
                unusable.append(f"{path.name} (a link to {os.readlink(path)}, which does "
                                "not exist)")
            elif path.suffix.lower() in suffixes:
                unusable.append(f"{path.name} (a {'folder' if path.is_dir() else 'special file'}"
                                f", not a {kind})")
            continue
        if path.suffix.lower() not in suffixes:
            foreign.append(path.name)
            continue
        tap = tap_number(path.name)
        if tap is None:
            unnumbered.append(path.name)
        elif tap in found:
            duplicates.setdefault(tap, [found[tap].name]).append(path.name)
        else:
            found[tap] = path
    rel = folder.name
    if unusable:
        problems.append(f"{rel}/: {len(unusable)} {kind}(s) that cannot be read, ignored: "
                        f"{', '.join(unusable)}")
    for tap, names in duplicates.items():
        problems.append(f"{rel}/: tap {tap} has {len(names)} {kind}s ({', '.join(names)}); "
                        f"using {names[0]}")
    if unnumbered:
        problems.append(f"{rel}/: {len(unnumbered)} {kind}(s) without a tap number in the "
                        f"name, ignored ({', '.join(unnumbered[:3])}"
                        f"{', ...' if len(unnumbered) > 3 else ''})")
    if foreign:
        problems.append(f"{rel}/: {len(foreign)} file(s) that are not {kind}s "
                        f"({', '.join(suffixes)}), ignored ({', '.join(foreign[:3])}"
                        f"{', ...' if len(foreign) > 3 else ''})")
    return dict(sorted(found.items()))


def load_run(path):
    """Load and check a run folder.

    Parameters
    ----------
    path : str or path-like
        The run folder (the directory holding ``run.toml``).

    Returns
    -------
    RunFolder
        With ``problems`` listing gaps in the tap numbering, duplicate taps,
        traces without photos, photos without traces, and ignored files.

    Raises
    ------
    InputError
        When the folder does not exist or its ``run.toml`` is missing or bad.
    """
    path = Path(path)
    if not path.is_dir():
        raise InputError(path, None, "expected a run folder (a directory holding run.toml, "
                                     "images/ and optionally accel/)")
    config = read_run_config(path / "run.toml")
    problems = []
    images_dir, accel_dir = path / "images", path / "accel"
    images = _scan(images_dir, IMAGE_SUFFIXES, "photo", problems) if images_dir.is_dir() else {}
    if not images_dir.is_dir():
        problems.append("images/: missing; no photos to process")
    elif not images:
        problems.append(f"images/: no photos ({', '.join(IMAGE_SUFFIXES)} files with a tap "
                        "number in the name)")
    traces = _scan(accel_dir, TRACE_SUFFIXES, "trace", problems) if accel_dir.is_dir() else {}
    if images:
        gaps = sorted(set(range(min(images), max(images) + 1)) - set(images))
        if gaps:
            problems.append(f"images/: {len(gaps)} tap(s) missing from the numbering "
                            f"{min(images)}-{max(images)}: {_ranges(gaps)}")
    if accel_dir.is_dir():
        orphans = sorted(set(traces) - set(images))
        if orphans:
            problems.append(f"accel/: {len(orphans)} trace(s) without a photo: taps "
                            f"{_ranges(orphans)}")
        unmeasured = sorted(set(images) - set(traces))
        if unmeasured:
            problems.append(f"images/: {len(unmeasured)} photo(s) without a trace: taps "
                            f"{_ranges(unmeasured)}")
    return RunFolder(path=path, config=config, images=images, traces=traces,
                     problems=problems)
