"""Accelerometer traces -> per-tap peak acceleration Gamma and pulse frequency nu.

The rig's accelerometer, on the base of the cell, records each tap: a flat
pre-trigger baseline (with an offset and mains hum), the half-sine pulse
``Gamma sin(2 pi nu (t - t0))`` for ``t0 <= t <= t0 + 1/(2 nu)``, then the
shaker's recoil lobe and ringing. Only the pulse is the tap; what follows it
depends on the shaker and is not modelled, so the fit uses the samples from
the pre-trigger up to just before the pulse ends.

The fit is least squares (maximum likelihood for white noise) of::

    a(t) = Gamma * halfsine(t; t0, nu) + b + sum_f (c_f sin 2 pi f t + s_f cos 2 pi f t)

with ``f`` the mains frequencies (50 and 60 Hz by default). ``Gamma``, the
baseline ``b`` and the hum coefficients enter linearly and are solved exactly
for each trial ``(t0, nu)`` (variable projection), so the non-linear search is
two-dimensional and starts from the pulse's width at half maximum.
"""

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from .errors import InputError
from .protocol import G_MM_PER_S2

__all__ = ["Pulse", "analyze_trace", "from_g", "measure_pulses", "read_trace", "to_g"]

G_M_PER_S2 = G_MM_PER_S2 / 1000.0
"""Standard gravity in m/s^2."""

PULSE_COLUMNS = ("tap", "gamma", "nu", "clipped", "status", "error")
"""Columns of `measure_pulses` and of ``pulses.csv`` (part of the data contract)."""

MIN_SAMPLES = 16
MIN_PULSE_SAMPLES = 8
_STATUSES = ("ok", "clipped", "error")


def _check_units(units, sensitivity_mv_per_g):
    if units not in ("g", "m/s2", "V"):
        raise ValueError(f"units must be 'g', 'm/s2' or 'V', got {units!r}")
    if units == "V" and not (sensitivity_mv_per_g is not None and sensitivity_mv_per_g > 0):
        raise ValueError(f"units 'V' need sensitivity_mv_per_g > 0 (mV/g), "
                         f"got {sensitivity_mv_per_g!r}")


def to_g(a, units="g", sensitivity_mv_per_g=None):
    """Acceleration in g from the accelerometer's units.

    Parameters
    ----------
    a : array_like of float
        Samples in ``units``.
    units : {"g", "m/s2", "V"}
        ``"g"``: already in g; ``"m/s2"``: divided by standard gravity
        (9.80665 m/s^2); ``"V"``: volts, divided by the sensitivity.
    sensitivity_mv_per_g : float, optional
        The accelerometer's sensitivity in mV/g, required for ``"V"``.

    Returns
    -------
    ndarray of float, [g]
    """
    _check_units(units, sensitivity_mv_per_g)
    a = np.asarray(a, dtype=float)
    if units == "m/s2":
        return a / G_M_PER_S2
    if units == "V":
        return a * 1000.0 / sensitivity_mv_per_g
    return a


def from_g(a_g, units="g", sensitivity_mv_per_g=None):
    """Acceleration in the accelerometer's units from g: the inverse of `to_g`."""
    _check_units(units, sensitivity_mv_per_g)
    a_g = np.asarray(a_g, dtype=float)
    if units == "m/s2":
        return a_g * G_M_PER_S2
    if units == "V":
        return a_g * sensitivity_mv_per_g / 1000.0
    return a_g


@dataclass(frozen=True)
class Pulse:
    """One tap's pulse as the accelerometer saw it.

    Attributes
    ----------
    gamma : float
        Peak acceleration above the baseline, in g (``Gamma = a_peak / g``);
        NaN when ``status == "error"``. Unreliable when ``clipped``: it is then
        the half-sine fitted to the unclipped samples, at least the clip level.
    nu : float
        Pulse frequency in Hz (the pulse lasts ``1 / (2 nu)``); NaN on error.
    clipped : bool
        The sensor or the recorder saturated during the pulse.
    status : {"ok", "clipped", "error"}
    error : str
        Why there is no result (``status == "error"``), else ``""``.
    gamma_err, nu_err : float
        Standard errors of ``gamma`` [g] and ``nu`` [Hz] from the fit's
        covariance and its residual noise; NaN on error.
    t0_s : float
        Start of the pulse in the trace's time base [s]; NaN on error.
    """

    gamma: float
    nu: float
    clipped: bool
    status: str
    error: str = ""
    gamma_err: float = math.nan
    nu_err: float = math.nan
    t0_s: float = math.nan

    def __post_init__(self):
        if self.status not in _STATUSES:
            raise ValueError(f"status must be one of {_STATUSES}, got {self.status!r}")
        if (self.status == "error") != bool(self.error):
            raise ValueError("error must say why exactly when status is 'error', got "
                             f"status {self.status!r} and error {self.error!r}")
        if self.status != "error" and not (self.gamma > 0 and self.nu > 0):
            raise ValueError(f"a measured pulse needs gamma > 0 and nu > 0 Hz, got "
                             f"gamma {self.gamma!r}, nu {self.nu!r}")
        object.__setattr__(self, "clipped", bool(self.clipped))

    @classmethod
    def failed(cls, why, clipped=False):
        """A tap without a result, for the reason ``why``."""
        return cls(math.nan, math.nan, clipped, "error", why)


def read_trace(path):
    """Read an accelerometer trace CSV with columns ``t_s`` and ``a``.

    Parameters
    ----------
    path : str or path-like
        The CSV; a header row naming ``t_s`` (time, s) and ``a`` (acceleration
        in the run's accelerometer units), other columns ignored, ``#`` comments
        allowed.

    Returns
    -------
    t_s, a : (N,) ndarray of float
        Strictly increasing times [s] and the samples, N >= 16.

    Raises
    ------
    InputError
        Naming the file and the column when the file is missing, unreadable,
        lacks a column, holds a non-number, or its times do not increase.
    """
    try:
        frame = pd.read_csv(path, comment="#", skipinitialspace=True, dtype=str)
    except FileNotFoundError:
        raise InputError(path, None, "missing; expected a CSV with columns t_s and a") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise InputError(path, None, f"expected a CSV with columns t_s and a, "
                                     f"could not parse it ({str(err).strip()})") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    out = []
    for column, what in (("t_s", "times in s"), ("a", "accelerations")):
        if column not in frame.columns:
            raise InputError(path, column, f"missing column; expected columns t_s and a, "
                                           f"found {', '.join(frame.columns) or 'none'}")
        values = pd.to_numeric(frame[column].str.strip(), errors="coerce").to_numpy(float)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            # Row numbers as a spreadsheet shows them: the header is row 1.
            raise InputError(path, column, f"expected finite numbers ({what}), row "
                                           f"{bad[0] + 2} holds {frame[column].iloc[bad[0]]!r}")
        out.append(values)
    t, a = out
    if t.size < MIN_SAMPLES:
        raise InputError(path, "t_s", f"expected at least {MIN_SAMPLES} samples, got {t.size}")
    step = np.flatnonzero(np.diff(t) <= 0)
    if step.size:
        raise InputError(path, "t_s", f"expected strictly increasing times in s, row "
                                      f"{step[0] + 3} ({t[step[0] + 1]:g}) does not follow "
                                      f"row {step[0] + 2} ({t[step[0]]:g})")
    return t, a


def _halfsine(t, t0, nu):
    phase = 2.0 * math.pi * nu * (t - t0)
    inside = (phase >= 0.0) & (phase <= math.pi)
    return np.where(inside, np.sin(np.clip(phase, 0.0, math.pi)), 0.0), phase, inside


def _design(t, t0, nu, mains_hz):
    s, _, _ = _halfsine(t, t0, nu)
    cols = [s, np.ones_like(t)]
    # Hum phases are free, so time from the window's start keeps the arguments small.
    th = t - t[0]
    for f in mains_hz:
        cols += [np.sin(2.0 * math.pi * f * th), np.cos(2.0 * math.pi * f * th)]
    return np.column_stack(cols)


def _longest_run(mask):
    """Length and start of the longest run of True in a boolean array."""
    if not mask.any():
        return 0, 0
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    k = int(np.argmax(ends - starts))
    return int(ends[k] - starts[k]), int(starts[k])


def _moving_average(y, k):
    if k <= 1:
        return y
    kernel = np.ones(k) / k
    return np.convolve(np.pad(y, k // 2, mode="edge"), kernel, mode="valid")[:y.size]


def _first_guess(t, y, keep):
    """``(t0, nu, peak)`` from the pulse's width at half maximum, or a reason string."""
    base = np.median(y)
    # High-frequency noise from sample-to-sample steps: blind to the pulse, hum and offset.
    steps = np.diff(y)
    sigma = 1.4826 * np.median(np.abs(steps - np.median(steps))) / math.sqrt(2.0)
    smooth = _moving_average(y, 5)
    work = np.where(keep, smooth, -np.inf)
    ip = int(np.argmax(work))
    peak = smooth[ip] - base
    if not peak > 8.0 * sigma:
        return (f"no pulse found: the highest excursion, {peak:.3g} g above the baseline, "
                f"is within 8 times the noise ({sigma:.3g} g)")
    half = base + 0.5 * peak
    left = ip
    while left > 0 and (smooth[left - 1] > half or not keep[left - 1]):
        left -= 1
    right = ip
    while right < y.size - 1 and (smooth[right + 1] > half or not keep[right + 1]):
        right += 1
    if left == 0 or right == y.size - 1:
        return ("no complete pulse found: the highest lobe starts before or ends after "
                "the recorded trace")

    def crossing(i, j):
        # Linear interpolation of the half-maximum crossing between samples i and j.
        return t[i] + (half - smooth[i]) * (t[j] - t[i]) / (smooth[j] - smooth[i])

    t_left, t_right = crossing(left, left - 1), crossing(right, right + 1)
    # A half-sine is above half its peak for the middle third of its duration.
    duration = 1.5 * (t_right - t_left)
    return 0.5 * (t_left + t_right) - 0.5 * duration, 0.5 / duration, peak


def analyze_trace(t_s, a, units="g", sensitivity_mv_per_g=None, *, mains_hz=(50.0, 60.0),
                  min_significance=20.0):
    """Fit the half-sine pulse of one tap's accelerometer trace.

    Parameters
    ----------
    t_s : (N,) array_like of float
        Sample times [s], strictly increasing.
    a : (N,) array_like of float
        Samples in ``units``; the pulse points up (positive).
    units : {"g", "m/s2", "V"}
        Units of ``a`` (see `to_g`).
    sensitivity_mv_per_g : float, optional
        Sensitivity in mV/g, required for ``units="V"``.
    mains_hz : sequence of float, optional
        Mains-hum frequencies [Hz] fitted alongside the pulse; ``()`` for none.
    min_significance : float, optional
        A pulse is reported only if ``gamma / gamma_err`` reaches this; below
        it the trace holds no pulse distinguishable from noise.

    Returns
    -------
    Pulse
        ``status`` "ok"; "clipped" when the sensor saturated during the pulse
        (the clipped samples are left out of the fit and ``gamma`` is
        unreliable); "error" with the reason when no pulse is found.
    """
    t = np.asarray(t_s, dtype=float).reshape(-1)
    y = to_g(a, units, sensitivity_mv_per_g).reshape(-1)
    if t.shape != y.shape:
        raise ValueError(f"t_s and a must have the same length, got {t.size} and {y.size}")
    if t.size < MIN_SAMPLES:
        return Pulse.failed(f"trace too short: {t.size} samples, need {MIN_SAMPLES}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        return Pulse.failed("trace holds NaN or infinite samples")
    if np.any(np.diff(t) <= 0):
        return Pulse.failed("sample times do not increase")
    mains_hz = tuple(float(f) for f in mains_hz)

    # Saturation shows as a flat top: 3 or more consecutive samples at the
    # maximum. Noise makes exact repeats of the maximum improbable otherwise.
    # The top must stand above the trace's typical level (its median): a
    # pulse is a small part of a trace, and a flat or dead channel, whose
    # maximum is its every sample, saturated nothing.
    top = y.max()
    at_top = y >= top - 1e-9 * max(1.0, abs(top))
    run_length, run_start = _longest_run(at_top)
    clipped = run_length >= 3 and top > np.median(y)
    keep = ~at_top if clipped else np.ones(y.size, bool)

    guess = _first_guess(t, y, keep)
    if isinstance(guess, str):
        return Pulse.failed(guess, clipped)
    t0, nu, _ = guess

    duration = 0.5 / nu
    if t0 - t[0] < 0.5 * duration:
        # Without a baseline before the pulse, offset and hum are confounded with it.
        return Pulse.failed(f"pulse starts {1e3 * (t0 - t[0]):.3g} ms into the trace; need "
                            f"a pre-trigger baseline of at least half the pulse "
                            f"({500 * duration:.3g} ms)", clipped)
    pre = max(2.0 * duration, 4.0 / min(mains_hz)) if mains_hz else 2.0 * duration
    # Stop 3% of the pulse short of its end: the recoil starts right after it,
    # and the end estimate must not let a recoil sample into the window.
    for _ in range(3):
        duration = 0.5 / nu
        window = (t >= t0 - pre) & (t <= t0 + 0.97 * duration) & keep
        tw, yw = t[window], y[window]
        n_pulse = int(np.count_nonzero((tw >= t0) & (tw <= t0 + duration)))
        if n_pulse < MIN_PULSE_SAMPLES:
            return Pulse.failed(f"pulse too short to fit: {n_pulse} samples in it, "
                                f"need {MIN_PULSE_SAMPLES} (sample faster)", clipped)

        def residual(p, tw=tw, yw=yw):
            x = _design(tw, p[0], p[1], mains_hz)
            beta = np.linalg.lstsq(x, yw, rcond=None)[0]
            return x @ beta - yw

        fit = least_squares(residual, (t0, nu), x_scale=(0.01 * duration, 0.01 * nu),
                            method="lm")
        moved = abs(fit.x[0] - t0) + abs(0.5 / fit.x[1] - duration)
        t0, nu = float(fit.x[0]), float(fit.x[1])
        if not nu > 0:
            return Pulse.failed("no pulse found: the half-sine fit did not converge", clipped)
        if moved < 1e-3 * duration:
            break

    x = _design(tw, t0, nu, mains_hz)
    beta = np.linalg.lstsq(x, yw, rcond=None)[0]
    gamma = float(beta[0])
    res = yw - x @ beta
    # Full Jacobian (Gamma, t0, nu, linear nuisances) for the covariance.
    s, phase, inside = _halfsine(tw, t0, nu)
    c = np.where(inside, np.cos(np.clip(phase, 0.0, math.pi)), 0.0)
    jac = np.column_stack([x[:, 0], -gamma * 2 * math.pi * nu * c,
                           gamma * 2 * math.pi * (tw - t0) * c, x[:, 1:]])
    dof = max(tw.size - jac.shape[1], 1)
    sigma2 = float(res @ res) / dof
    try:
        cov = np.linalg.inv(jac.T @ jac) * sigma2
    except np.linalg.LinAlgError:
        return Pulse.failed("no pulse found: the fit is degenerate", clipped)
    gamma_err, nu_err = math.sqrt(max(cov[0, 0], 0.0)), math.sqrt(max(cov[2, 2], 0.0))
    if not gamma > min_significance * gamma_err:
        return Pulse.failed(f"no pulse found: the best half-sine, {gamma:.3g} g, is not "
                            f"{min_significance:g} times its uncertainty ({gamma_err:.3g} g)",
                            clipped)
    if clipped and not t0 <= t[run_start] <= t0 + 0.5 / nu:
        # Saturation outside the pulse (a glitch, the ringing) leaves Gamma sound.
        clipped = False
    return Pulse(gamma, nu, clipped, "clipped" if clipped else "ok", "",
                 gamma_err, nu_err, t0)


def measure_pulses(run, *, progress=None):
    """Gamma and nu of every trace of a run folder.

    Parameters
    ----------
    run : RunFolder
        A loaded run (see `load_run`); its ``[accelerometer]`` table gives the
        traces' units.
    progress : callable, optional
        Wraps the iterable of taps (e.g. ``tqdm.tqdm``) to show progress.

    Returns
    -------
    pandas.DataFrame
        One row per trace, in tap order, with columns ``tap`` (int), ``gamma``
        [g], ``nu`` [Hz], ``clipped`` (bool), ``status`` ("ok", "clipped" or
        "error") and ``error`` (why, ``""`` when there is a result). A trace
        that cannot be read or holds no pulse is an error for its tap only.
    """
    acc = run.config.accelerometer
    rows = []
    taps = list(run.traces.items())
    for tap, path in (progress(taps) if progress else taps):
        try:
            t, a = read_trace(path)
            pulse = analyze_trace(t, a, acc.units, acc.sensitivity_mv_per_g)
        except InputError as err:
            pulse = Pulse.failed(str(err))
        rows.append((tap, pulse.gamma, pulse.nu, pulse.clipped, pulse.status, pulse.error))
    frame = pd.DataFrame(rows, columns=list(PULSE_COLUMNS))
    return frame.astype({"tap": "int64", "gamma": "float64", "nu": "float64",
                         "clipped": "bool", "status": "object", "error": "object"})
