"""The cross-check table: one row per compared quantity, with its verdict.

A row compares each engine's value with a reference, the closed form where
there is one (``theory``), else the two engines with each other. Rows whose
engines follow different laws (a soft contact against a rigid impulse) name
the law in ``quantity`` and leave the other engine's value empty (NaN).
"""

import math
from dataclasses import dataclass

import pandas as pd

__all__ = ["COLUMNS", "Check", "SceneResult", "check", "format_table", "to_frame"]

COLUMNS = ("scene", "quantity", "tapbed", "pymunk", "theory", "tolerance", "mode", "verdict",
           "why")
"""Columns of ``crosscheck.csv``."""


@dataclass(frozen=True)
class Check:
    """One compared quantity.

    Attributes
    ----------
    scene, quantity : str
        What is compared (``quantity`` carries its unit).
    tapbed, pymunk, theory : float
        The values; NaN where an engine does not take part or there is no
        closed form.
    tolerance : float
        Allowed deviation from the reference, in the quantity's unit
        (``mode = "abs"``) or as a fraction of the reference (``"rel"``); for
        ``mode = "below"`` each value must lie below ``theory - tolerance``.
    mode : {"abs", "rel", "below"}
    why : str
        What the models' differences and the numerics allow, i.e. why this
        tolerance.
    passed : bool
    """

    scene: str
    quantity: str
    tapbed: float
    pymunk: float
    theory: float
    tolerance: float
    mode: str
    why: str
    passed: bool

    @property
    def verdict(self):
        """``"pass"`` or ``"FAIL"``."""
        return "pass" if self.passed else "FAIL"


@dataclass(frozen=True)
class SceneResult:
    """A scene's checks and the traces its figure draws.

    Attributes
    ----------
    name : str
    checks : tuple of Check
    traces : dict
        Arrays for the figure, by name (positions [d], times [sqrt(d/g)]).
    """

    name: str
    checks: tuple
    traces: dict


def _within(value, ref, tolerance, mode):
    if mode == "below":
        return value < ref - tolerance
    allowed = tolerance * abs(ref) if mode == "rel" else tolerance
    return abs(value - ref) <= allowed


def check(scene, quantity, tapbed, pymunk, theory, tolerance, mode, why):
    """A `Check` with its verdict.

    Each engine's value that is present is held against ``theory``; without a
    theory, ``tapbed`` is held against ``pymunk``. A row with nothing to
    compare fails (a check that cannot fail is no check).
    """
    if mode not in ("abs", "rel", "below"):
        raise ValueError(f"mode must be 'abs', 'rel' or 'below', got {mode!r}")
    tapbed, pymunk, theory = float(tapbed), float(pymunk), float(theory)
    values = [v for v in (tapbed, pymunk) if not math.isnan(v)]
    if not math.isnan(theory):
        passed = bool(values) and all(_within(v, theory, tolerance, mode) for v in values)
    elif len(values) == 2 and mode != "below":
        passed = _within(tapbed, pymunk, tolerance, mode)
    else:
        passed = False
    return Check(scene, quantity, tapbed, pymunk, theory, float(tolerance), mode, why,
                 bool(passed))


def to_frame(checks):
    """The checks as a pandas frame with the columns `COLUMNS`."""
    rows = [{"scene": c.scene, "quantity": c.quantity, "tapbed": c.tapbed, "pymunk": c.pymunk,
             "theory": c.theory, "tolerance": c.tolerance, "mode": c.mode,
             "verdict": c.verdict, "why": c.why} for c in checks]
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _num(v):
    return "-" if math.isnan(v) else f"{v:.6g}"


def _tol(c):
    if c.mode == "rel":
        return f"±{100 * c.tolerance:.3g}%"
    if c.mode == "below":
        return f"< theory - {c.tolerance:.3g}" if c.tolerance else "< theory"
    return f"±{c.tolerance:.3g}"


def format_table(checks):
    """A plain-text table: scene, quantity, tapbed, pymunk, theory, tolerance, verdict."""
    head = ("scene", "quantity", "tapbed", "pymunk", "theory", "tolerance", "verdict")
    rows = [(c.scene, c.quantity, _num(c.tapbed), _num(c.pymunk), _num(c.theory), _tol(c),
             c.verdict) for c in checks]
    widths = [max(len(r[k]) for r in (head, *rows)) for k in range(len(head))]
    lines = ["  ".join(s.ljust(w) for s, w in zip(r, widths)).rstrip() for r in (head, *rows)]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
