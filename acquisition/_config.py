"""``run.toml``: what was done to the bed, validated field by field.

A run folder's ``run.toml`` (DESIGN section 4) has six tables::

    [cell]           width_mm, height_mm, gap_mm
    [beads]          diameter_mm, count
    [pulse]          nu_hz, gamma, shape = "half-sine"
    [camera]         px_per_mm                       (optional table and key)
    [window]         margin_mm = 4                   (optional)
    [accelerometer]  units = "g" | "m/s2" | "V", sensitivity_mv_per_g (for "V")

Each table is a frozen dataclass validated on construction. `read_run_config`
checks every field of a file before building them, so one bad file yields one
`InputError` listing every problem, one line each (file, field, what was
expected); unknown keys are problems too, with a did-you-mean hint.
"""

import difflib
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

import tomli_w

from ._io import atomic_path
from .errors import InputError

__all__ = [
    "AccelerometerConfig",
    "BeadsConfig",
    "CameraConfig",
    "CellConfig",
    "PulseConfig",
    "RunConfig",
    "WindowConfig",
    "read_run_config",
    "write_run_config",
]

ACCEL_UNITS = ("g", "m/s2", "V")
PULSE_SHAPES = ("half-sine",)


# --- one checker per kind of field; each returns (value, problem or None) ---

def _describe(value):
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    return repr(value)


def _number(value, unit, lo=None, lo_open=False, hi=None, hi_open=False):
    rng = []
    if lo is not None:
        rng.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        rng.append(f"{'<' if hi_open else '<='} {hi:g}")
    unit_s = f" {unit}" if unit else ""
    want = f"a number{' ' + ' and '.join(rng) if rng else ''}{unit_s}"
    # bool is an int in Python but never a meaningful length or frequency.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None, f"expected {want}, got {_describe(value)}"
    value = float(value)
    bad = (not math.isfinite(value)
           or (lo is not None and (value <= lo if lo_open else value < lo))
           or (hi is not None and (value >= hi if hi_open else value > hi)))
    if bad:
        return None, f"expected {want}, got {value:g}"
    return value, None


def _integer(value, lo):
    want = f"an integer >= {lo}"
    if isinstance(value, bool) or not isinstance(value, int):
        return None, f"expected {want}, got {_describe(value)}"
    if value < lo:
        return None, f"expected {want}, got {value}"
    return value, None


def _choice(value, choices):
    want = "one of " + ", ".join(repr(c) for c in choices)
    if value not in choices or not isinstance(value, str):
        tip = _hint(str(value), choices, cutoff=0.3)
        return None, f"expected {want}, got {_describe(value)}{tip}"
    return value, None


# Every field of every table: (checker, required, default). The dataclasses
# and the file reader both use this table, so a rule is written once.
_SPEC = {
    "cell": {
        "width_mm": (lambda v: _number(v, "mm", 0, lo_open=True), True, None),
        "height_mm": (lambda v: _number(v, "mm", 0, lo_open=True), True, None),
        "gap_mm": (lambda v: _number(v, "mm", 0, lo_open=True), True, None),
    },
    "beads": {
        "diameter_mm": (lambda v: _number(v, "mm", 0, lo_open=True), True, None),
        "count": (lambda v: _integer(v, 1), True, None),
    },
    "pulse": {
        "nu_hz": (lambda v: _number(v, "Hz", 0, lo_open=True), True, None),
        "gamma": (lambda v: _number(v, "(peak acceleration in g)", 0, lo_open=True), True, None),
        "shape": (lambda v: _choice(v, PULSE_SHAPES), False, "half-sine"),
    },
    "camera": {
        "px_per_mm": (lambda v: _number(v, "px/mm", 0, lo_open=True), False, None),
    },
    "window": {
        "margin_mm": (lambda v: _number(v, "mm", 0), False, 4.0),
    },
    "accelerometer": {
        "units": (lambda v: _choice(v, ACCEL_UNITS), False, "g"),
        "sensitivity_mv_per_g": (lambda v: _number(v, "mV/g", 0, lo_open=True), False, None),
    },
}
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
    """The camera: ``px_per_mm`` (> 0) or None when imaging should measure the scale."""

    px_per_mm: float | None = None

    def __post_init__(self):
        _validate("camera", self)


@dataclass(frozen=True)
class WindowConfig:
    """The measuring window: ``margin_mm`` (>= 0, mm) inside walls, floor and free surface."""

    margin_mm: float = 4.0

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
    """

    cell: CellConfig
    beads: BeadsConfig
    pulse: PulseConfig
    camera: CameraConfig = field(default_factory=CameraConfig)
    window: WindowConfig = field(default_factory=WindowConfig)
    accelerometer: AccelerometerConfig = field(default_factory=AccelerometerConfig)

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
                "accelerometer": AccelerometerConfig}


def _as_plain(table):
    return {f.name: getattr(table, f.name) for f in fields(table)
            if getattr(table, f.name) is not None}


def _hint(key, known, cutoff=0.5):
    # Case-blind: "G" for "g" and "nu_Hz" for "nu_hz" are the usual slips.
    lower = {k.lower(): k for k in known}
    close = difflib.get_close_matches(key.lower(), list(lower), n=1, cutoff=cutoff)
    return f" (did you mean {lower[close[0]]!r}?)" if close else ""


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
    problems = []
    for key in data:
        if key not in _SPEC:
            problems.append((key, f"unknown table{_hint(key, list(_SPEC))}; "
                                  f"expected one of {', '.join(_SPEC)}"))
    tables = {}
    for table, spec in _SPEC.items():
        values = data.get(table, {})
        if not isinstance(values, dict):
            problems.append((table, f"expected a table [{table}], got {_describe(values)}"))
            values = {}
        elif table in _REQUIRED_TABLES and table not in data:
            problems.append((table, f"missing table [{table}] with "
                                    f"{', '.join(k for k, s in spec.items() if s[1])}"))
            tables[table] = {}
            continue
        for key in values:
            if key not in spec:
                problems.append((f"{table}.{key}", f"unknown key{_hint(key, list(spec))}; "
                                                   f"expected one of {', '.join(spec)}"))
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
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise InputError(path, None, "missing; a run folder needs a run.toml "
                                     "with [cell], [beads] and [pulse]") from None
    except IsADirectoryError:
        raise InputError(path, None, "expected a run.toml file, got a directory") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(path, None, f"not valid TOML ({err})") from None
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
