"""The one config layer: TOML files, known keys and typed values, each problem an `InputError`.

Every config of tapbed (``run.toml``, ``tapbed simulate --config``, a sweep
TOML, a protocol) is read with `read_toml` and checked with the functions
here, so a problem reads the same wherever it is found: the file, the field
(``material.mu``, ``protocol.segments[0].taps``) and what was expected.

The checkers (`check_number`, `check_integer`, `check_choice`) return
``(clean value, problem)``: a reader that reports every problem of a file at
once (``run.toml``) collects them; one that stops at the first raises it with
`require`.
"""

import difflib
import math
import numbers
import tomllib
from pathlib import Path

from .errors import InputError

__all__ = ["check_choice", "check_integer", "check_number", "check_points", "check_text",
           "describe", "did_you_mean", "read_toml", "require", "unknown_keys"]


def read_toml(path, what="a TOML file"):
    """Read and parse a TOML file, every failure an `InputError` naming the file.

    Parameters
    ----------
    path : str or path-like
        The file.
    what : str
        What the file should be, in words (``"a run.toml with [cell], [beads]
        and [pulse]"``), for the messages.

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    InputError
        The path is missing, is a folder, cannot be read, is not UTF-8 text
        (TOML is UTF-8 by definition) or is not valid TOML.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(path, None, f"missing; expected {what}") from None
    except IsADirectoryError:
        raise InputError(path, None, f"is a folder; expected {what}") from None
    except OSError as err:
        raise InputError(path, None, f"cannot be read ({err.strerror}); expected {what}") from None
    try:
        # utf-8-sig: Windows editors start UTF-8 files with a byte-order mark.
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = raw[:err.start].count(b"\n") + 1
        raise InputError(path, None, f"not UTF-8 text (byte 0x{raw[err.start]:02x} on line "
                                     f"{line}); TOML files are UTF-8: save it as UTF-8") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(path, None, f"not valid TOML ({err})") from None


def describe(value):
    """A value as a message shows it: ``the string 'x'``, ``a table``, ``-3``."""
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    return repr(value)


def did_you_mean(key, known, cutoff=0.5):
    """`` (did you mean 'k'?)`` for the known key closest to ``key``, or ``""``.

    Case-blind: ``G`` for ``g`` and ``nu_Hz`` for ``nu_hz`` are the usual slips.
    """
    lower = {str(k).lower(): k for k in known}
    close = difflib.get_close_matches(str(key).lower(), list(lower), n=1, cutoff=cutoff)
    return f" (did you mean {lower[close[0]]!r}?)" if close else ""


def unknown_keys(table, known, where="", kind="key"):
    """The problems ``[(field, expected)]`` of the keys of ``table`` not in ``known``.

    Parameters
    ----------
    table : dict
        A parsed TOML table.
    known : sequence of str
        The keys it may have, in the order the message lists them.
    where : str
        The table's place, prefixed to each field (``"material."``).
    kind : str
        What a key is here, for the message (``"key"``, ``"table"``).
    """
    return [(f"{where}{key}", f"unknown {kind}{did_you_mean(key, known)}; "
                              f"expected one of {', '.join(known)}")
            for key in table if key not in known]


def _wanted(what, lo, lo_open, hi, hi_open, unit):
    bounds = []
    if lo is not None:
        bounds.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        bounds.append(f"{'<' if hi_open else '<='} {hi:g}")
    return " ".join(p for p in (what, " and ".join(bounds), unit) if p)


def check_number(value, unit="", lo=None, lo_open=False, hi=None, hi_open=False,
                 what="a number"):
    """A finite real number in a range.

    Parameters
    ----------
    value : object
        The value as parsed: an int, a float or a numpy scalar (a bool is not
        a number here, though Python says so).
    unit : str
        Its unit, shown after the range (``"mm"``, ``"[m g/d]"``).
    lo, hi : float, optional
        Bounds; ``lo_open``/``hi_open`` exclude them.
    what : str
        The kind of number, in words (``"a friction coefficient"``).

    Returns
    -------
    (float or None, str or None)
        The value as a float and None, or None and the problem.
    """
    want = _wanted(what, lo, lo_open, hi, hi_open, unit)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None, f"expected {want}, got {describe(value)}"
    number = float(value)
    bad = (not math.isfinite(number)
           or (lo is not None and (number <= lo if lo_open else number < lo))
           or (hi is not None and (number >= hi if hi_open else number > hi)))
    if bad:
        return None, f"expected {want}, got {number:g}"
    return number, None


def check_integer(value, lo=None, hi=None, what="an integer"):
    """An integer in ``[lo, hi]`` (a float such as 3.0 is not one); see `check_number`."""
    want = _wanted(what, lo, False, hi, False, "")
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        return None, f"expected {want}, got {describe(value)}"
    value = int(value)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        return None, f"expected {want}, got {value}"
    return value, None


def check_choice(value, choices):
    """One of the strings ``choices``; see `check_number`."""
    if not isinstance(value, str) or value not in choices:
        tip = did_you_mean(value, choices, cutoff=0.3) if isinstance(value, str) else ""
        return None, (f"expected one of {', '.join(repr(c) for c in choices)}, "
                      f"got {describe(value)}{tip}")
    return value, None


def check_bool(value):
    """``true`` or ``false``; see `check_number`."""
    if not isinstance(value, bool):
        return None, f"expected true or false, got {describe(value)}"
    return value, None


def check_text(value, what="a string"):
    """A non-empty string; see `check_number`."""
    if not isinstance(value, str) or not value.strip():
        return None, f"expected {what}, got {describe(value)}"
    return value, None


def check_points(value, least=1, most=None, what="a list of points [[x, y], ...]"):
    """A list of ``least``..``most`` points ``[x, y]`` of finite numbers; see `check_number`.

    Returns the points as a list of ``[float, float]``.
    """
    if not isinstance(value, list):
        return None, f"expected {what}, got {describe(value)}"
    points = []
    for k, point in enumerate(value):
        if (not isinstance(point, list) or len(point) != 2
                or any(check_number(v)[1] for v in point)):
            return None, f"expected {what}; point {k} is {describe(point)}" + (
                f" {point!r}" if isinstance(point, list) else "")
        points.append([float(point[0]), float(point[1])])
    if len(points) < least or (most is not None and len(points) > most):
        count = f"{least}" if most == least else f">= {least}"
        return None, f"expected {what} ({count} points), got {len(points)}"
    return points, None


def require(checked, source, field):
    """The clean value of a checker's ``(value, problem)``, or its problem raised.

    Raises
    ------
    InputError
        ``source: field: problem`` when the check found one.
    """
    value, problem = checked
    if problem:
        raise InputError(source, field, problem)
    return value
