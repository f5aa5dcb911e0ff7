"""``run.toml``: what was done to the bed, validated field by field.

A run folder's ``run.toml`` (DESIGN section 4) has these tables::

    [cell]           width_mm, height_mm, gap_mm
    [beads]          diameter_mm, count
    [pulse]          nu_hz, gamma, shape = "half-sine"
    [camera]         px_per_mm, model, focal_length_mm, pixel_pitch_um,
                     fixed = true  (optional table and keys)
    [window]         margin_mm = 4, phi_err_max = 5e-4  (optional)
    [accelerometer]  units = "g" | "m/s2" | "V", sensitivity_mv_per_g (for "V")
    [video]          settle_s, offset_s              (optional)
    [roi]            rect or polygon, corners, corners_height_mm, corners_err_px
                     (optional)

``camera.model`` is the path of a camera model file (``tapbed calibrate``,
`acquisition.read_camera_model`), relative to the run folder; several runs
(a whole lab) may name one file. Without one, ``camera.focal_length_mm``
and ``camera.pixel_pitch_um`` (the lens's nominal focal length and the
photos' pixels on the sensor, from a data sheet; a photo's EXIF tags give
them otherwise) make a keystone's foreshortening known. ``camera.fixed``
(default true) says the camera and the cell keep their places between taps:
the cell's frame is then fitted once over several of the run's photos
(`imaging.fit_run_frame`), each photo placed in it. ``[roi]`` is in photo px (x = column, y =
row, pixel (0, 0) centred at 0): ``rect = [x0, y0, x1, y1]`` or ``polygon =
[[x, y], ...]``, the region of interest (nothing outside it is looked at);
``corners = [[x, y] x 4]``, the cell's inner corners by hand (bottom-left,
bottom-right, top-right, top-left as the photo shows them), the top ones
``corners_height_mm`` above the floor, each placed to ``corners_err_px``
(default 1 px); they take precedence over the faces found.

Each table is a frozen dataclass validated on construction. `read_run_config`
checks every field of a file before building them, so one bad file yields one
`InputError` listing every problem, one line each (file, field, what was
expected); unknown keys are problems too, with a did-you-mean hint.
"""

import math
from dataclasses import dataclass, field, fields
from pathlib import Path

import tomli_w

from ._io import atomic_path
from ._toml import (check_bool, check_choice, check_integer, check_number, check_points,
                    check_text, describe, read_toml, unknown_keys)
from .errors import InputError

__all__ = [
    "AccelerometerConfig",
    "BeadsConfig",
    "CameraConfig",
    "CellConfig",
    "PulseConfig",
    "RoiConfig",
    "RunConfig",
    "WindowConfig",
    "read_run_config",
    "write_run_config",
]

ACCEL_UNITS = ("g", "m/s2", "V")
PULSE_SHAPES = ("half-sine",)


# Every field of every table: (checker, required, default). The dataclasses
# and the file reader both use this table, so a rule is written once.
_SPEC = {
    "cell": {
        "width_mm": (lambda v: check_number(v, "mm", 0, lo_open=True), True, None),
        "height_mm": (lambda v: check_number(v, "mm", 0, lo_open=True), True, None),
        "gap_mm": (lambda v: check_number(v, "mm", 0, lo_open=True), True, None),
    },
    "beads": {
        "diameter_mm": (lambda v: check_number(v, "mm", 0, lo_open=True), True, None),
        "count": (lambda v: check_integer(v, 1), True, None),
    },
    "pulse": {
        "nu_hz": (lambda v: check_number(v, "Hz", 0, lo_open=True), True, None),
        "gamma": (lambda v: check_number(v, "(peak acceleration in g)", 0, lo_open=True),
                  True, None),
        "shape": (lambda v: check_choice(v, PULSE_SHAPES), False, "half-sine"),
    },
    "camera": {
        "px_per_mm": (lambda v: check_number(v, "px/mm", 0, lo_open=True), False, None),
        "model": (lambda v: check_text(v, "the path of a camera model file (tapbed calibrate), "
                                          "relative to the run folder"), False, None),
        "focal_length_mm": (lambda v: check_number(v, "mm", 0, lo_open=True), False, None),
        "pixel_pitch_um": (lambda v: check_number(v, "um", 0, lo_open=True), False, None),
        "fixed": (check_bool, False, True),
    },
    "window": {
        "margin_mm": (lambda v: check_number(v, "mm", 0), False, 4.0),
        "phi_err_max": (lambda v: check_number(v, "", 0, lo_open=True, hi=1,
                                               what="an uncertainty of phi"), False, 5e-4),
    },
    "accelerometer": {
        "units": (lambda v: check_choice(v, ACCEL_UNITS), False, "g"),
        "sensitivity_mv_per_g": (lambda v: check_number(v, "mV/g", 0, lo_open=True), False, None),
    },
    "video": {
        "settle_s": (lambda v: check_number(v, "s", 0), False, None),
        "offset_s": (lambda v: check_number(v, "s"), False, None),
    },
    "roi": {
        "rect": (lambda v: _check_rect(v), False, None),
        "polygon": (lambda v: check_points(v, 3, what="a polygon [[x, y], ...] of >= 3 points "
                                                      "in px"), False, None),
        "corners": (lambda v: _check_corners(v), False, None),
        "corners_height_mm": (lambda v: check_number(v, "mm", 0, lo_open=True), False, None),
        "corners_err_px": (lambda v: check_number(v, "px", 0, lo_open=True), False, None),
    },
}


def _cross_turns(points):
    # z of the cross product at each vertex of the closed polygon `points`.
    turns = []
    for k in range(len(points)):
        (ax, ay), (bx, by), (cx, cy) = (points[k], points[(k + 1) % len(points)],
                                        points[(k + 2) % len(points)])
        turns.append((bx - ax) * (cy - by) - (by - ay) * (cx - bx))
    return turns


def corners_problem(points):
    """Why four corners are not the cell's, in the order asked, or None.

    In the photo (y down), bottom-left -> bottom-right -> top-right ->
    top-left turns the same way at every corner (each cross product < 0)
    for a convex quadrilateral given in that order; any other order, or a
    quadrilateral that is not convex, has a turn of the other sign.
    """
    if len(points) != 4:
        return f"expected the cell's 4 inner corners, got {len(points)} point(s)"
    if not all(t < 0 for t in _cross_turns(points)):
        return ("expected a convex quadrilateral given bottom-left, bottom-right, top-right, "
                "top-left as the photo shows them (x to the right, y down)")
    return None


def _check_corners(value):
    points, problem = check_points(value, 4, 4, what="4 points [[x, y], ...] in px")
    if problem:
        return None, problem
    problem = corners_problem(points)
    return (None, problem) if problem else (points, None)


def _check_rect(value):
    want = "a rectangle [x0, y0, x1, y1] in px with x0 < x1 and y0 < y1"
    if (not isinstance(value, list) or len(value) != 4
            or any(check_number(v)[1] for v in value)):
        return None, f"expected {want}, got {describe(value)}"
    x0, y0, x1, y1 = (float(v) for v in value)
    if not (x0 < x1 and y0 < y1):
        return None, f"expected {want}, got [{x0:g}, {y0:g}, {x1:g}, {y1:g}]"
    return [x0, y0, x1, y1], None
_REQUIRED_TABLES = ("cell", "beads", "pulse")


def _check_table(table, values):
    """Check one table's fields; return (clean values, [(field, problem)])."""
    clean, problems = {}, []
    for name, (check, required, default) in _SPEC[table].items():
        if name not in values or values[name] is None:
            if required:
                check_msg = check(None)[1].replace(", got None", "")
                problems.append((f"{table}.{name}", f"missing; {check_msg}"))
            clean[name] = default
            continue
        value, problem = check(values[name])
        if problem:
            problems.append((f"{table}.{name}", problem))
        clean[name] = value
    return clean, problems


def _cross_checks(t):
    """Rules that tie fields together; ``t`` holds the clean tables."""
    problems = []
    cell, beads, window, acc = t["cell"], t["beads"], t["window"], t["accelerometer"]
    d, gap = beads.get("diameter_mm"), cell.get("gap_mm")
    if d is not None and gap is not None and not d <= gap < 2 * d:
        # A quasi-2D bed is one bead thick: the gap must let a bead in and
        # keep two from sitting side by side in depth.
        problems.append(("cell.gap_mm", f"expected a gap between the bead diameter "
                                        f"{d:g} mm and twice it (< {2 * d:g} mm) for a "
                                        f"one-bead-thick cell, got {gap:g} mm"))
    width, height = cell.get("width_mm"), cell.get("height_mm")
    if d is not None and width is not None and width < d:
        problems.append(("cell.width_mm", f"expected a width >= the bead diameter "
                                          f"{d:g} mm, got {width:g} mm"))
    margin = window.get("margin_mm")
    if margin is not None and width is not None and not 2 * margin < width:
        problems.append(("window.margin_mm", f"expected a margin < half the cell width "
                                             f"({width / 2:g} mm), got {margin:g} mm"))
    count = beads.get("count")
    if None not in (d, width, height, count):
        # Hexagonal packing, pi / (2 sqrt 3), is the densest a monolayer gets.
        capacity = width * height * math.pi / (2 * math.sqrt(3)) / (math.pi * d * d / 4)
        if count > capacity:
            problems.append(("beads.count", f"expected at most {int(capacity)} beads of "
                                            f"{d:g} mm in a {width:g} x {height:g} mm cell "
                                            f"(hexagonal packing), got {count}"))
    if acc.get("units") == "V" and acc.get("sensitivity_mv_per_g") is None:
        problems.append(("accelerometer.sensitivity_mv_per_g",
                         'missing; expected a number > 0 mV/g when units = "V"'))
    return problems + _camera_checks(t["camera"]) + _roi_checks(t["roi"], height)


def _camera_checks(camera):
    focal, pitch = camera.get("focal_length_mm"), camera.get("pixel_pitch_um")
    if (focal is None) != (pitch is None):
        given, missing = (("focal_length_mm", "pixel_pitch_um") if pitch is None
                          else ("pixel_pitch_um", "focal_length_mm"))
        return [(f"camera.{missing}", f"missing; expected a number > 0 "
                                      f"{'um' if pitch is None else 'mm'} with camera.{given}")]
    if focal is not None and camera.get("model") is not None:
        return [("camera.focal_length_mm", "expected either camera.model or camera."
                                           "focal_length_mm, got both (the model's camera "
                                           "matrix has the focal length)")]
    return []


def _roi_checks(roi, cell_height):
    problems = []
    if roi.get("rect") is not None and roi.get("polygon") is not None:
        problems.append(("roi.polygon", "expected either roi.rect or roi.polygon, got both"))
    corners, top = roi.get("corners"), roi.get("corners_height_mm")
    if corners is not None and top is None:
        problems.append(("roi.corners_height_mm", "missing; expected the height of the top "
                                                  "corners above the floor, a number > 0 mm"))
    if top is not None and corners is None:
        problems.append(("roi.corners", "missing; expected the 4 inner corners that "
                                        "roi.corners_height_mm refers to"))
    if top is not None and cell_height is not None and top > cell_height:
        problems.append(("roi.corners_height_mm", f"expected at most the cell's height "
                                                  f"{cell_height:g} mm, got {top:g} mm"))
    return problems


def _validate(table, obj):
    """Validate a config dataclass on construction (source unknown: no file)."""
    values = {f.name: getattr(obj, f.name) for f in fields(obj)}
    clean, problems = _check_table(table, values)
    if problems:
        raise InputError(None, *problems[0], more=problems[1:])
    for name, value in clean.items():
        object.__setattr__(obj, name, value)


@dataclass(frozen=True)
class CellConfig:
    """The cell's inside: ``width_mm`` and ``height_mm`` (> 0, mm), ``gap_mm``
    (front-to-back plate separation, mm; the paper's cell has 1.15 d)."""

    width_mm: float
    height_mm: float
    gap_mm: float

    def __post_init__(self):
        _validate("cell", self)


@dataclass(frozen=True)
class BeadsConfig:
    """The beads: ``diameter_mm`` (> 0, mm) and ``count`` (integer >= 1)."""

    diameter_mm: float
    count: int

    def __post_init__(self):
        _validate("beads", self)


@dataclass(frozen=True)
class PulseConfig:
    """The commanded pulse: ``nu_hz`` (> 0, Hz; the pulse lasts ``1/(2 nu)``),
    ``gamma`` (peak acceleration in g, > 0) and ``shape`` (``"half-sine"``)."""

    nu_hz: float
    gamma: float
    shape: str = "half-sine"

    def __post_init__(self):
        _validate("pulse", self)


@dataclass(frozen=True)
class CameraConfig:
    """The camera: ``px_per_mm`` (> 0) or None when imaging should measure the scale;
    ``model``, the path of a camera model file (`read_camera_model`) relative
    to the run folder, or None; without one, ``focal_length_mm`` (> 0, mm) and
    ``pixel_pitch_um`` (> 0, um), the lens's nominal focal length and the
    photos' pixels on the sensor, or None (the photos' EXIF tags then);
    ``fixed``, whether the camera and the cell stay put between taps (the
    cell's frame is then the run's, fitted over several photos)."""

    px_per_mm: float | None = None
    model: str | None = None
    focal_length_mm: float | None = None
    pixel_pitch_um: float | None = None
    fixed: bool = True

    def __post_init__(self):
        _validate("camera", self)
        problems = _camera_checks(_as_plain(self))
        if problems:
            raise InputError(None, *problems[0], more=problems[1:])


@dataclass(frozen=True)
class WindowConfig:
    """The measuring window and how sure its phi must be.

    ``margin_mm`` (>= 0, mm): the window's distance inside walls, floor and
    free surface. ``phi_err_max`` (> 0): the largest one-sigma uncertainty
    of a photo's phi that is still ``ok``; a photo past it is a ``warning``
    (default 5e-4; the paper states phi to +-0.001).
    """

    margin_mm: float = 4.0
    phi_err_max: float = 5e-4

    def __post_init__(self):
        _validate("window", self)


@dataclass(frozen=True)
class AccelerometerConfig:
    """The accelerometer traces' ``units``: ``"g"``, ``"m/s2"`` or ``"V"``; for
    volts, ``sensitivity_mv_per_g`` (> 0, mV/g) converts them."""

    units: str = "g"
    sensitivity_mv_per_g: float | None = None

    def __post_init__(self):
        _validate("accelerometer", self)
        if self.units == "V" and self.sensitivity_mv_per_g is None:
            raise InputError(None, "accelerometer.sensitivity_mv_per_g",
                             'missing; expected a number > 0 mV/g when units = "V"')


@dataclass(frozen=True)
class VideoConfig:
    """How a video's frames are matched to taps when no ``frames.csv`` says so
    (`acquisition.resolve_frames`): ``settle_s`` (>= 0, s), the wait after a
    pulse ends before the bed is photographed, and ``offset_s`` (s, default 0),
    the video's time at the traces' ``t_s = 0``; None where not given."""

    settle_s: float | None = None
    offset_s: float | None = None

    def __post_init__(self):
        _validate("video", self)


@dataclass(frozen=True)
class RoiConfig:
    """Where imaging looks in the photos, [px] (x = column, y = row).

    ``rect`` ``[x0, y0, x1, y1]`` or ``polygon`` ``[[x, y], ...]`` (not
    both): the region of interest. ``corners``: the cell's inner corners
    (bottom-left, bottom-right, top-right, top-left), the top ones
    ``corners_height_mm`` [mm] above the floor, each placed to
    ``corners_err_px`` (None: 1 px). None where not given.
    """

    rect: list | None = None
    polygon: list | None = None
    corners: list | None = None
    corners_height_mm: float | None = None
    corners_err_px: float | None = None

    def __post_init__(self):
        _validate("roi", self)
        problems = _roi_checks(_as_plain(self), None)
        if problems:
            raise InputError(None, *problems[0], more=problems[1:])


@dataclass(frozen=True)
class RunConfig:
    """A whole ``run.toml``: one pulse setting applied to one bed.

    Parameters
    ----------
    cell : CellConfig
    beads : BeadsConfig
    pulse : PulseConfig
    camera : CameraConfig, optional
    window : WindowConfig, optional
    accelerometer : AccelerometerConfig, optional
    video : VideoConfig, optional
    roi : RoiConfig, optional
    """

    cell: CellConfig
    beads: BeadsConfig
    pulse: PulseConfig
    camera: CameraConfig = field(default_factory=CameraConfig)
    window: WindowConfig = field(default_factory=WindowConfig)
    accelerometer: AccelerometerConfig = field(default_factory=AccelerometerConfig)
    video: VideoConfig = field(default_factory=VideoConfig)
    roi: RoiConfig = field(default_factory=RoiConfig)

    def __post_init__(self):
        for name, kind in _TABLE_TYPES.items():
            if not isinstance(getattr(self, name), kind):
                raise InputError(None, name, f"expected a {kind.__name__}, "
                                             f"got {type(getattr(self, name)).__name__}")
        problems = _cross_checks({n: _as_plain(getattr(self, n)) for n in _TABLE_TYPES})
        if problems:
            raise InputError(None, *problems[0], more=problems[1:])

    def to_dict(self):
        """The TOML form: a dict of tables, without the keys that are None."""
        return {name: _as_plain(getattr(self, name)) for name in _TABLE_TYPES
                if _as_plain(getattr(self, name))}

    @property
    def cell_width_d(self):
        """Cell width in bead diameters, the simulation's box width [d]."""
        return self.cell.width_mm / self.beads.diameter_mm


_TABLE_TYPES = {"cell": CellConfig, "beads": BeadsConfig, "pulse": PulseConfig,
                "camera": CameraConfig, "window": WindowConfig,
                "accelerometer": AccelerometerConfig, "video": VideoConfig, "roi": RoiConfig}


def _as_plain(table):
    return {f.name: getattr(table, f.name) for f in fields(table)
            if getattr(table, f.name) is not None}


def config_from_dict(data, source=None):
    """Build a `RunConfig` from a parsed ``run.toml``, reporting every problem at once.

    Parameters
    ----------
    data : dict
        The parsed TOML document.
    source : str or path-like, optional
        The file it came from, named in the error.

    Raises
    ------
    InputError
        Listing every missing, mistyped, out-of-range or unknown field.
    """
    problems = unknown_keys(data, list(_SPEC), kind="table")
    tables = {}
    for table, spec in _SPEC.items():
        values = data.get(table, {})
        if not isinstance(values, dict):
            problems.append((table, f"expected a table [{table}], got {describe(values)}"))
            values = {}
        elif table in _REQUIRED_TABLES and table not in data:
            problems.append((table, f"missing table [{table}] with "
                                    f"{', '.join(k for k, s in spec.items() if s[1])}"))
            tables[table] = {}
            continue
        problems.extend(unknown_keys(values, list(spec), f"{table}."))
        tables[table], found = _check_table(table, values)
        problems.extend(found)
    if not problems:
        problems.extend(_cross_checks(tables))
    if problems:
        raise InputError(source, *problems[0], more=problems[1:])
    return RunConfig(**{name: kind(**tables[name]) for name, kind in _TABLE_TYPES.items()})


def read_run_config(path):
    """Read and validate a ``run.toml``.

    Parameters
    ----------
    path : str or path-like
        The ``run.toml`` file.

    Returns
    -------
    RunConfig

    Raises
    ------
    InputError
        When the file is missing, is not TOML, or has bad fields: one line
        per problem, naming the file, the field and what was expected.
    """
    data = read_toml(path, "a run.toml with [cell], [beads] and [pulse]")
    return config_from_dict(data, source=path)


def write_run_config(config, path):
    """Write a `RunConfig` as ``run.toml``, atomically (temporary file, then rename).

    Parameters
    ----------
    config : RunConfig
    path : str or path-like
        The file to write; a directory means ``<path>/run.toml``.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "run.toml"
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        tomli_w.dump(config.to_dict(), fh)
    return path
