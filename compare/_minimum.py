"""The minimum of a curve y(Gamma): phi_min and Gamma_min, and other turning points.

phi(Gamma) at fixed nu is smooth around its minimum and the points are spaced
roughly evenly in log Gamma, so the minimum is located by a weighted quadratic
in x = ln Gamma through the lowest point and its neighbours. Its uncertainty
comes from repeating the whole procedure (lowest point, window, fit) on
bootstrap replicates of the points, so a minimum that hops between grid points
under resampling shows up as a large error or as a low ``boot_found``.
"""

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["MinimumFit", "ZeroCrossing", "fit_minimum", "zero_crossing", "count_minima"]


@dataclass(frozen=True)
class MinimumFit:
    """A local minimum of y(Gamma) at one nu.

    Attributes
    ----------
    quantity : str
        What y is (e.g. ``"phi"``).
    nu : float
        The curve's frequency (sqrt(g/d) or Hz).
    found : bool
        Whether the data have an interior minimum.
    gamma_min : float
        Gamma at the minimum [g]; NaN when not found.
    gamma_min_err : float
        Bootstrap standard deviation of ``gamma_min`` [g].
    log_gamma_min_err : float
        Bootstrap standard deviation of ``ln gamma_min``.
    value_min : float
        y at the minimum (``phi_min`` for phi), units of y.
    value_min_err : float
        Bootstrap standard deviation of ``value_min``.
    n_points : int
        Points in the local fit.
    boot_found : float
        Fraction of bootstrap replicates that also had an interior minimum.
    z_low, z_high : float
        How far, in combined error bars, the first and the last point of the
        searched range lie above the minimum: the evidence that the curve
        rises on both sides.
    message : str
        Why no minimum was found, or notes on the fit; empty when clean.
    """

    quantity: str
    nu: float
    found: bool
    gamma_min: float
    gamma_min_err: float
    log_gamma_min_err: float
    value_min: float
    value_min_err: float
    n_points: int
    boot_found: float
    z_low: float
    z_high: float
    message: str

    @property
    def resolved(self):
        """Found, rising by at least 2 error bars on both sides, and stable under resampling."""
        return bool(self.found and self.z_low >= 2.0 and self.z_high >= 2.0
                    and self.boot_found >= 0.5)


@dataclass(frozen=True)
class ZeroCrossing:
    """Where y(Gamma) changes sign (e.g. sigma_xy at Gamma_shear=0).

    Attributes
    ----------
    found : bool
        Whether a significant sign change was seen.
    gamma_zero : float
        Gamma at the crossing, by linear interpolation in ln Gamma [g].
    log_gamma_zero_err : float
        Bootstrap standard deviation of ``ln gamma_zero``.
    direction : int
        +1 when y goes from negative to positive with Gamma, -1 the other way.
    message : str
        What was seen when no crossing was found.
    """

    found: bool
    gamma_zero: float
    log_gamma_zero_err: float
    direction: int
    message: str


def _core(x, y, w, half_window, candidates):
    """Lowest candidate point, then a quadratic through it and its neighbours.

    Returns (status, x_min, y_min, n_points) with status "ok", "low", "high"
    (the lowest point is at the first or last point) or "flat" (not a local
    minimum of the whole curve).
    """
    cand = np.flatnonzero(candidates & np.isfinite(y))
    if len(cand) == 0:
        return "flat", math.nan, math.nan, 0
    k = int(cand[np.argmin(y[cand])])
    if k == 0:
        return "low", math.nan, math.nan, 0
    if k == len(x) - 1:
        return "high", math.nan, math.nan, 0
    if not (y[k - 1] > y[k] and y[k + 1] > y[k]):
        return "flat", math.nan, math.nan, 0
    lo, hi = max(0, k - half_window), min(len(x), k + half_window + 1)
    xs, ys, ws = x[lo:hi], y[lo:hi], w[lo:hi]
    c2, c1, c0 = np.polyfit(xs, ys, 2, w=ws)
    if c2 <= 0:
        return "ok", float(x[k]), float(y[k]), hi - lo
    # The vertex of a quadratic that leaves the bracket of the lowest point is
    # an extrapolation; the bracket is as far as the data vouch for.
    xm = float(np.clip(-c1 / (2.0 * c2), x[k - 1], x[k + 1]))
    return "ok", xm, float(c0 + c1 * xm + c2 * xm * xm), hi - lo


def fit_minimum(gamma, y, y_err=None, y_boot=None, *, quantity="phi", nu=math.nan,
                half_window=2, search=None, n_boot=200, seed=0, label=None):
    """Locate the minimum of y(Gamma) by a local quadratic in ln Gamma, with bootstrap errors.

    Parameters
    ----------
    gamma : (n,) array_like
        Peak accelerations [g], > 0.
    y : (n,) array_like
        The curve (e.g. steady-state phi).
    y_err : (n,) array_like, optional
        Error bars of ``y``; weights of the fit, and the parametric bootstrap
        when ``y_boot`` is not given.
    y_boot : (B, n) array_like, optional
        Bootstrap replicates of ``y`` (over runs or blocks of taps).
    quantity : str
        Name of y, for messages.
    nu : float
        The curve's frequency, for messages.
    half_window : int
        Neighbours on each side of the lowest point in the fit (2: five points).
    search : (float, float), optional
        Only points with Gamma in this range may be the minimum (to pick the
        local minimum near a known Gamma on a curve with several).
    n_boot : int
        Parametric replicates when only ``y_err`` is given.
    seed : int
        Seed of the parametric bootstrap.
    label : str, optional
        How to name the curve in messages (default ``"<quantity> at nu = <nu>"``).

    Returns
    -------
    MinimumFit
    """
    gamma = np.asarray(gamma, dtype=float)
    order = np.argsort(gamma)
    x = np.log(gamma[order])
    y = np.asarray(y, dtype=float)[order]
    err = None if y_err is None else np.asarray(y_err, dtype=float)[order]
    name = label or f"{quantity} at nu = {nu:.3g}"
    nan = math.nan
    if len(x) < 3:
        return MinimumFit(quantity, nu, False, nan, nan, nan, nan, nan, 0, 0.0, nan, nan,
                          f"{name}: only {len(x)} Gamma value(s); a minimum needs at least 3")
    good_err = err is not None and np.all(np.isfinite(err)) and np.all(err > 0)
    w = 1.0 / err if good_err else np.ones_like(y)
    candidates = np.ones(len(x), bool) if search is None else \
        (gamma[order] >= search[0]) & (gamma[order] <= search[1])
    status, xm, ym, npts = _core(x, y, w, half_window, candidates)
    if status != "ok":
        g = np.exp(x)
        msg = {"low": f"no interior minimum of {name}: the lowest value is at the smallest "
                      f"Gamma measured ({g[0]:.3g}); extend the sweep below Gamma = {g[0]:.3g}",
               "high": f"no interior minimum of {name}: the lowest value is at the largest "
                       f"Gamma measured ({g[-1]:.3g}); extend the sweep above Gamma = {g[-1]:.3g}",
               "flat": f"no local minimum of {name} in the range searched"}[status]
        return MinimumFit(quantity, nu, False, nan, nan, nan, nan, nan, 0, 0.0, nan, nan, msg)
    if y_boot is not None:
        reps = np.asarray(y_boot, dtype=float)[:, order]
    elif good_err:
        rng = np.random.default_rng(seed)
        reps = y + rng.standard_normal((n_boot, len(y))) * err
    else:
        reps = np.empty((0, len(y)))
    xb, yb = [], []
    for r in reps:
        st, a, b, _ = _core(x, r, w, half_window, candidates)
        if st == "ok":
            xb.append(a)
            yb.append(b)
    frac = len(xb) / len(reps) if len(reps) else 0.0
    xb, yb = np.array(xb), np.array(yb)
    many = len(xb) >= 2
    log_err = float(np.std(xb, ddof=1)) if many else nan
    g_err = float(np.std(np.exp(xb), ddof=1)) if many else nan
    v_err = float(np.std(yb, ddof=1)) if many else nan
    if good_err:
        # Evidence of a rise on each side: the first and the last point of the
        # searched range, in combined error bars of that point and the minimum.
        # (The highest point of each side would find "minima" in pure noise.)
        inside = np.flatnonzero(candidates)
        z = (y - ym) / np.hypot(err, v_err if many else 0.0)
        z_low, z_high = float(z[inside[0]]), float(z[inside[-1]])
    else:
        z_low = z_high = nan
    notes = []
    if len(reps) == 0:
        notes.append("no error bars: uncertainty not estimated")
    elif frac < 0.5:
        notes.append(f"only {frac:.0%} of bootstrap replicates have an interior minimum")
    return MinimumFit(quantity, nu, True, float(math.exp(xm)), g_err, log_err, ym, v_err, npts,
                      frac, float(z_low), float(z_high), "; ".join(notes))


def _crossing(x, y, sig, direction=None):
    """First significant sign change (of ``direction`` if given); (x_zero, direction) or (nan, 0)."""
    idx = np.flatnonzero(sig)
    for a, b in zip(idx, idx[1:]):
        if np.sign(y[a]) != np.sign(y[b]) and direction in (None, np.sign(y[b])):
            for i in range(a, b):
                if np.sign(y[i]) != np.sign(y[i + 1]) or y[i + 1] == 0:
                    t = y[i] / (y[i] - y[i + 1])
                    return x[i] + t * (x[i + 1] - x[i]), int(np.sign(y[b]))
    return math.nan, 0


def zero_crossing(gamma, y, y_err, y_boot=None, z=2.0, direction=None):
    """Where y(Gamma) changes sign between two points that differ from 0 significantly.

    Parameters
    ----------
    gamma : (n,) array_like
        Peak accelerations [g], > 0.
    y : (n,) array_like
        The curve (e.g. sigma_xy).
    y_err : (n,) array_like
        Its error bars.
    y_boot : (B, n) array_like, optional
        Bootstrap replicates, for the error of the crossing.
    z : float
        A point counts as non-zero when ``|y| > z y_err``.
    direction : {None, 1, -1}
        Only crossings from - to + (1) or from + to - (-1); None: either.

    Returns
    -------
    ZeroCrossing
    """
    order = np.argsort(np.asarray(gamma, dtype=float))
    x = np.log(np.asarray(gamma, dtype=float)[order])
    y = np.asarray(y, dtype=float)[order]
    err = np.asarray(y_err, dtype=float)[order]
    sig = np.abs(y) > z * err
    wanted = direction
    x0, direction = _crossing(x, y, sig, wanted)
    if direction == 0:
        span = f"for Gamma in [{math.exp(x[0]):.3g}, {math.exp(x[-1]):.3g}]"
        if not sig.any():
            msg = f"within {z:g} error bars of 0 at every Gamma"
        elif np.all(y[sig] > 0) or np.all(y[sig] < 0):
            sign = "positive" if np.all(y[sig] > 0) else "negative"
            msg = f"significantly {sign} only, {span}"
        else:
            msg = f"no sign change from {'- to +' if wanted > 0 else '+ to -'} {span}"
        return ZeroCrossing(False, math.nan, math.nan, 0, msg)
    xb = []
    if y_boot is not None:
        for r in np.asarray(y_boot, dtype=float)[:, order]:
            a, d = _crossing(x, r, sig, wanted)
            if d == direction:
                xb.append(a)
    err_x = float(np.std(xb, ddof=1)) if len(xb) >= 2 else math.nan
    return ZeroCrossing(True, float(math.exp(x0)), err_x, direction, "")


def count_minima(y, y_err, z=2.0):
    """Number of interior local minima that stand out by more than z error bars.

    A zigzag filter: a move counts only when it exceeds ``z`` combined error
    bars from the last turning point, so noise between neighbours makes no
    minima.

    Parameters
    ----------
    y : (n,) array_like
        The curve, in order of Gamma.
    y_err : (n,) array_like
        Its error bars.
    z : float
        Significance of a move, in combined error bars.

    Returns
    -------
    int
    """
    y = np.asarray(y, dtype=float)
    e = np.asarray(y_err, dtype=float)
    if len(y) < 3:
        return 0
    pivot, direction, minima = 0, 0, 0
    for i in range(1, len(y)):
        step = y[i] - y[pivot]
        tol = z * math.hypot(e[i], e[pivot])
        if direction <= 0 and step > tol:
            minima += direction < 0
            direction, pivot = 1, i
        elif direction >= 0 and step < -tol:
            direction, pivot = -1, i
        elif (direction > 0 and y[i] > y[pivot]) or (direction < 0 and y[i] < y[pivot]):
            pivot = i
        elif direction == 0 and abs(step) <= tol and y[i] < y[pivot]:
            pivot = i
    return int(minima)
