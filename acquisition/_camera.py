"""A lab's camera model: the file ``tapbed calibrate`` writes and ``run.toml`` points to.

A lab calibrates its camera once (``tapbed calibrate``, OpenCV's
``calibrateCamera`` on chessboard or circle-grid photos) and every run taken
with that camera and lens setting names the file in its ``run.toml``::

    [camera]
    model = "../camera.toml"     # relative to the run folder

The file is plain TOML, readable and editable by hand (OpenCV's pinhole
model; pixel (0, 0) centred at 0, x = column, y = row)::

    format = "tapbed-camera"
    format_version = 1
    image_width = 1920            # px, the photos' size the model is valid for
    image_height = 1080
    camera_matrix = [[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]     # px
    dist_coeffs = [k1, k2, p1, p2, k3]    # OpenCV's order: 4, 5, 8, 12 or 14 values
    rms_px = 0.12                 # rms reprojection error of the calibration, px

    [calibration]                 # optional: how it was made (not read back)
    board = "chessboard"
    ...
    [versions]                    # optional: tapbed, opencv, numpy, python

Only this module reads and writes it; `imaging` applies it to points.
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomli_w

from ._io import atomic_path
from ._toml import check_integer, check_number, describe, read_toml, unknown_keys
from .errors import InputError

__all__ = ["CAMERA_FORMAT", "CameraModel", "read_camera_model", "write_camera_model"]

CAMERA_FORMAT = "tapbed-camera"
CAMERA_FORMAT_VERSION = 1
# The lengths OpenCV accepts for a distortion vector.
DIST_LENGTHS = (4, 5, 8, 12, 14)
_KEYS = ("format", "format_version", "image_width", "image_height", "camera_matrix",
         "dist_coeffs", "rms_px", "calibration", "versions")


def _missing(problem):
    # A checker's "expected X, got None" for a key not in the file.
    return ("missing; " + problem.replace(", got None", "")) if problem.endswith("got None") \
        else problem


def _problems(data):
    """Every problem of a parsed camera file as ``[(field, expected)]``, and the clean values."""
    problems = unknown_keys(data, _KEYS)
    clean = {}
    if data.get("format") != CAMERA_FORMAT:
        problems.append(("format", f"expected {CAMERA_FORMAT!r} (a file from tapbed "
                                   f"calibrate), got {describe(data.get('format'))}"))
    version = data.get("format_version")
    if version != CAMERA_FORMAT_VERSION or isinstance(version, bool):
        problems.append(("format_version", f"expected {CAMERA_FORMAT_VERSION} (this tapbed "
                                           f"reads version {CAMERA_FORMAT_VERSION}), got "
                                           f"{describe(version)}"))
    for key in ("image_width", "image_height"):
        value, problem = check_integer(data.get(key), 1, what="a size in px, an integer")
        if problem:
            problems.append((key, _missing(problem)))
        clean[key] = value
    value, problem = check_number(data.get("rms_px"), "px", 0, what="an rms error")
    if problem:
        problems.append(("rms_px", _missing(problem)))
    clean["rms_px"] = value
    k = data.get("camera_matrix")
    shape_ok = (isinstance(k, list) and len(k) == 3
                and all(isinstance(row, list) and len(row) == 3 for row in k))
    if not shape_ok:
        problems.append(("camera_matrix", f"expected 3 rows of 3 numbers [[fx, 0, cx], [0, fy, "
                                          f"cy], [0, 0, 1]] px, got {describe(k)}"))
    else:
        bad = [(i, j) for i in range(3) for j in range(3) if check_number(k[i][j])[1]]
        if bad:
            i, j = bad[0]
            problems.append((f"camera_matrix[{i}][{j}]",
                             f"expected a number, got {describe(k[i][j])}"))
        else:
            m = np.array(k, dtype=float)
            if not (m[0, 0] > 0 and m[1, 1] > 0):
                problems.append(("camera_matrix", f"expected focal lengths fx, fy > 0 px, got "
                                                  f"{m[0, 0]:g}, {m[1, 1]:g}"))
            if not np.array_equal(m[2], [0.0, 0.0, 1.0]) or m[1, 0] != 0.0:
                problems.append(("camera_matrix", "expected OpenCV's form [[fx, s, cx], "
                                                  "[0, fy, cy], [0, 0, 1]]"))
            clean["camera_matrix"] = m
    dist = data.get("dist_coeffs")
    if not isinstance(dist, list) or len(dist) not in DIST_LENGTHS:
        problems.append(("dist_coeffs", f"expected a list of {', '.join(map(str, DIST_LENGTHS))}"
                                        f" numbers (OpenCV's k1, k2, p1, p2[, k3, ...]), got "
                                        f"{describe(dist)}"
                                        + (f" of {len(dist)}" if isinstance(dist, list) else "")))
    else:
        bad = [i for i, v in enumerate(dist) if check_number(v)[1]]
        if bad:
            problems.append((f"dist_coeffs[{bad[0]}]",
                             f"expected a number, got {describe(dist[bad[0]])}"))
        clean["dist_coeffs"] = tuple(float(v) for v in dist) if not bad else None
    for key in ("calibration", "versions"):
        if key in data and not isinstance(data[key], dict):
            problems.append((key, f"expected a table [{key}], got {describe(data[key])}"))
    m = clean.get("camera_matrix")
    w, h = clean.get("image_width"), clean.get("image_height")
    if m is not None and w is not None and h is not None:
        if not (0 <= m[0, 2] <= w - 1 and 0 <= m[1, 2] <= h - 1):
            problems.append(("camera_matrix", f"expected the principal point (cx, cy) inside "
                                              f"the {w} x {h} px photo, got ({m[0, 2]:g}, "
                                              f"{m[1, 2]:g})"))
    return problems, clean


@dataclass(frozen=True, eq=False)
class CameraModel:
    """An OpenCV camera model: pinhole matrix, lens distortion, the photos' size.

    Parameters
    ----------
    camera_matrix : (3, 3) array_like, [px]
        ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``.
    dist_coeffs : sequence of float
        OpenCV's distortion vector (k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tx,
        ty]]]]), 4, 5, 8, 12 or 14 values; radial terms in normalised
        coordinates (pixel offset / focal length).
    image_size : tuple of 2 int, [px]
        ``(width, height)`` of the photos the model was made from; it holds
        for photos of that size only.
    rms_px : float, [px]
        The calibration's rms reprojection error.
    calibration : dict
        How it was made (board, pattern, views), kept in the file.
    versions : dict
        Versions it was made with.
    source : str or None
        The file it was read from, for messages.
    """

    camera_matrix: np.ndarray
    dist_coeffs: tuple
    image_size: tuple
    rms_px: float = 0.0
    calibration: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)
    source: str | None = None

    def __post_init__(self):
        k = np.asarray(self.camera_matrix, dtype=float)
        size = tuple(self.image_size)
        data = {"format": CAMERA_FORMAT, "format_version": CAMERA_FORMAT_VERSION,
                "image_width": size[0] if len(size) == 2 else None,
                "image_height": size[1] if len(size) == 2 else None,
                "camera_matrix": k.tolist() if k.shape == (3, 3) else None,
                "dist_coeffs": [float(v) for v in np.ravel(self.dist_coeffs)],
                "rms_px": self.rms_px}
        problems, clean = _problems(data)
        if problems:
            raise InputError(self.source, *problems[0], more=problems[1:])
        object.__setattr__(self, "camera_matrix", clean["camera_matrix"])
        object.__setattr__(self, "dist_coeffs", clean["dist_coeffs"])
        object.__setattr__(self, "image_size", (clean["image_width"], clean["image_height"]))
        object.__setattr__(self, "rms_px", clean["rms_px"])

    def to_dict(self):
        """The file's TOML form."""
        out = {"format": CAMERA_FORMAT, "format_version": CAMERA_FORMAT_VERSION,
               "image_width": self.image_size[0], "image_height": self.image_size[1],
               "camera_matrix": self.camera_matrix.tolist(),
               "dist_coeffs": list(self.dist_coeffs), "rms_px": self.rms_px}
        if self.calibration:
            out["calibration"] = self.calibration
        if self.versions:
            out["versions"] = self.versions
        return out

    def check_size(self, width, height, what):
        """Raise `InputError` unless a photo of ``width`` x ``height`` px fits the model.

        ``what`` names the photo in the message.
        """
        if (width, height) != tuple(self.image_size):
            raise InputError(self.source, "image_width, image_height",
                             f"the model is for {self.image_size[0]} x {self.image_size[1]} px "
                             f"photos, {what} is {width} x {height} px: calibrate with photos "
                             "of the run's camera setting (same resolution, no crop)")


def read_camera_model(path):
    """Read and validate a camera model file.

    Parameters
    ----------
    path : str or path-like
        The file (``tapbed calibrate -o``).

    Returns
    -------
    CameraModel

    Raises
    ------
    InputError
        The file is missing or not TOML, or a field is missing, mistyped or
        out of range: one line per problem naming the file, the field and
        what was expected.
    """
    data = read_toml(path, "a camera model from tapbed calibrate")
    problems, clean = _problems(data)
    if problems:
        raise InputError(path, *problems[0], more=problems[1:])
    return CameraModel(camera_matrix=clean["camera_matrix"], dist_coeffs=clean["dist_coeffs"],
                       image_size=(clean["image_width"], clean["image_height"]),
                       rms_px=clean["rms_px"], calibration=data.get("calibration", {}),
                       versions=data.get("versions", {}), source=str(path))


def write_camera_model(model, path):
    """Write a `CameraModel` as TOML, atomically; returns the path written."""
    path = Path(path)
    data = model.to_dict()

    def numbers(values):
        # repr of a float is valid TOML and round-trips exactly.
        return "[" + ", ".join(repr(float(v)) for v in values) + "]"

    k = data.pop("camera_matrix")
    lines = [
        "# tapbed camera model (OpenCV pinhole + distortion); see tapbed calibrate --help.",
        "# camera_matrix and rms_px in px, pixel (0, 0) centred at 0; dist_coeffs in",
        "# OpenCV's order (k1, k2, p1, p2, k3, ...), on normalised coordinates.",
        f'format = "{data.pop("format")}"',
        f"format_version = {data.pop('format_version')}",
        f"image_width = {data.pop('image_width')}",
        f"image_height = {data.pop('image_height')}",
        "camera_matrix = [" + ", ".join(numbers(row) for row in k) + "]",
        f"dist_coeffs = {numbers(data.pop('dist_coeffs'))}",
        f"rms_px = {float(data.pop('rms_px'))!r}",
        "", "",
    ]
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + tomli_w.dumps(data))
    return path
