"""Rescaled curves phi/phi_min vs Gamma/Gamma_min, and a number for how well curves collapse.

The collapse ratio D compares the curves with each other where their x ranges
overlap: the rms difference between one curve and the other (interpolated
linearly at its points) over the rms variation of the curves about their common
mean. D = 0 is a perfect collapse; two curves of similar variation but no
relation give D of order 1 or more. ``1 - D^2`` is roughly the fraction of the
curves' variance that a single master curve carries. A chi^2 per point of the
same differences against the error bars says whether what is left is noise.
"""

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Curve", "Collapse", "rescale", "collapse_metric"]


@dataclass(frozen=True)
class Curve:
    """One curve: a label and points with error bars on y.

    Attributes
    ----------
    label : str
        Legend text, e.g. ``"simulation, nu = 0.5"``.
    x, y, y_err : (n,) ndarray
        The points (x increasing after `collapse_metric` sorts them).
    group : str
        Which data set the curve belongs to (``"simulation"``, ``"experiment"``).
    """

    label: str
    x: np.ndarray
    y: np.ndarray
    y_err: np.ndarray
    group: str = ""


@dataclass(frozen=True)
class Collapse:
    """How well a set of curves collapses onto one.

    Attributes
    ----------
    ratio : float
        D, rms difference over rms variation (dimensionless); NaN without
        overlap.
    rms_difference : float
        rms of the differences between curves, units of y.
    rms_variation : float
        rms of the curves about their mean over the overlaps, units of y.
    chi2_per_point : float
        Mean of difference^2 / (combined error^2).
    n_pairs : int
        Pairs of curves that overlap (with at least 2 points of each inside
        the common range).
    n_points : int
        Differences used.
    message : str
        Why there is no number, when there is none.
    """

    ratio: float
    rms_difference: float
    rms_variation: float
    chi2_per_point: float
    n_pairs: int
    n_points: int
    message: str


def rescale(gamma, phi, phi_err, fit):
    """phi/phi_min against Gamma/Gamma_min, with the error of phi_min carried in quadrature.

    Parameters
    ----------
    gamma, phi, phi_err : (n,) array_like
        One curve's points; Gamma [g], phi and its error.
    fit : MinimumFit
        The curve's minimum (must be found).

    Returns
    -------
    x, y, y_err : (n,) ndarray
        ``Gamma / Gamma_min``, ``phi / phi_min`` and its error (dimensionless).
    """
    gamma, phi, phi_err = (np.asarray(a, dtype=float) for a in (gamma, phi, phi_err))
    y = phi / fit.value_min
    rel_min = fit.value_min_err / fit.value_min if math.isfinite(fit.value_min_err) else 0.0
    y_err = y * np.hypot(phi_err / phi, rel_min)
    return gamma / fit.gamma_min, y, y_err


def collapse_metric(curves, pairs=None, log_x=True):
    """Collapse ratio D of a set of curves, over the ranges where they overlap.

    Parameters
    ----------
    curves : sequence of Curve
        At least two.
    pairs : sequence of (int, int), optional
        Which pairs to compare (indices into ``curves``); default all pairs.
        E.g. only experiment-simulation pairs.
    log_x : bool
        Interpolate in ln x (for Gamma-like axes spaced in log).

    Returns
    -------
    Collapse
    """
    prepared = []
    for c in curves:
        x = np.asarray(c.x, dtype=float)
        x = np.log(x) if log_x else x
        y, e = np.asarray(c.y, dtype=float), np.asarray(c.y_err, dtype=float)
        ok = np.isfinite(x) & np.isfinite(y)
        o = np.argsort(x[ok])
        e = np.where(np.isfinite(e), e, 0.0)[ok][o]
        prepared.append((x[ok][o], y[ok][o], e))
    if pairs is None:
        pairs = [(i, j) for i in range(len(curves)) for j in range(i + 1, len(curves))]
    diffs, var, ys, used = [], [], [], 0
    for i, j in pairs:
        (xa, ya, ea), (xb, yb, eb) = prepared[i], prepared[j]
        if len(xa) < 2 or len(xb) < 2:
            continue
        lo, hi = max(xa[0], xb[0]), min(xa[-1], xb[-1])
        ina, inb = (xa >= lo) & (xa <= hi), (xb >= lo) & (xb <= hi)
        if ina.sum() < 2 or inb.sum() < 2:
            continue
        used += 1
        for (xp, yp, ep), (xq, yq, eq), inside in (((xa, ya, ea), (xb, yb, eb), ina),
                                                   ((xb, yb, eb), (xa, ya, ea), inb)):
            yi = np.interp(xp[inside], xq, yq)
            ei = np.interp(xp[inside], xq, eq)
            diffs.append(yp[inside] - yi)
            var.append(ep[inside] ** 2 + ei ** 2)
            ys.append(yp[inside])
    nan = math.nan
    if used == 0:
        return Collapse(nan, nan, nan, nan, 0, 0,
                        "no two curves overlap over at least 2 points each")
    d, v, yall = np.concatenate(diffs), np.concatenate(var), np.concatenate(ys)
    rms_d = float(np.sqrt(np.mean(d ** 2)))
    rms_v = float(np.sqrt(np.mean((yall - yall.mean()) ** 2)))
    chi2 = float(np.mean(d ** 2 / v)) if np.all(v > 0) else nan
    ratio = rms_d / rms_v if rms_v > 0 else nan
    return Collapse(ratio, rms_d, rms_v, chi2, used, len(d), "")
