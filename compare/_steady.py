"""Steady state of one tap series: transient, mean, Delta, correlated error bar.

A tapped bed relaxes from its initial packing towards a steady state, and
successive taps in that state are correlated (a tap rearranges only part of
the bed). So the statistics of a series are: drop the transient (MSER-5,
White 1997, overridable), then the mean, the standard deviation (the paper's
Delta) and an error bar on the mean that counts the correlation through the
integrated autocorrelation time (Sokal's automatic window). Block averaging
(Flyvbjerg and Petersen 1989) is computed beside it as a cross-check.

Why MSER: it needs no model of the relaxation and no tuning constant, it is the
published rule that performs best in comparisons of truncation heuristics for
monotone transients like compaction (Hoad, Robinson and Davies 2010), and it
costs one pass. Its known weakness, truncating too much on a short stationary
series, is held in check by never cutting more than half the series.
"""

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "SteadyState",
    "RunEnsemble",
    "mser_truncation",
    "integrated_autocorr_time",
    "block_sem",
    "steady_state",
    "combine_runs",
]


@dataclass(frozen=True)
class SteadyState:
    """Statistics of the steady part of one series.

    Attributes
    ----------
    n_total : int
        Length of the series given, [taps].
    transient : int
        Taps dropped at the start, [taps].
    n : int
        Taps kept, ``n_total - transient``.
    mean : float
        Mean over the kept taps, [units of the series].
    std : float
        Standard deviation over the kept taps (ddof = 1), the paper's Delta.
    sem : float
        Error bar on the mean, ``std * sqrt(2 tau_int / n)``.
    tau_int : float
        Integrated autocorrelation time, [taps]; 0.5 for uncorrelated taps.
    sem_block : float
        Error bar on the mean from block averaging (a cross-check of ``sem``).
    reliable : bool
        False when the series is shorter than about 20 ``tau_int`` (Sokal's
        window did not settle), so ``sem`` is a rough estimate.
    drift : float
        Mean of the second half of the kept taps minus that of the first, in
        units of its error (each half's ``s sqrt(2 tau / n_half)``, with s and
        tau the standard deviation and integrated autocorrelation time of the
        kept taps about a fitted straight line): a z-score of a trend left
        after the transient, about N(0, 1) for a steady series. NaN for fewer
        than 30 kept taps, where tau is too poorly known for a z-score (a
        steady AR(1) series of 15 taps, coefficient 0.3, crosses 3 in 4% of
        cases).
    """

    n_total: int
    transient: int
    n: int
    mean: float
    std: float
    sem: float
    tau_int: float
    sem_block: float
    reliable: bool
    drift: float

    @property
    def delta_err(self):
        """Approximate error of ``std``: ``std * sqrt(tau_int / n)`` (Gaussian, n_eff = n / 2 tau)."""
        return self.std * math.sqrt(self.tau_int / self.n) if self.n > 0 else math.nan


@dataclass(frozen=True)
class RunEnsemble:
    """Independent runs of one state (same Gamma, nu) combined as the paper does.

    Attributes
    ----------
    n_runs : int
        Number of independent runs.
    mean : float
        Mean of the runs' steady means.
    spread : float
        Standard deviation of the runs' means (ddof = 1); the paper's error
        bar. NaN for a single run.
    sem : float
        Error of ``mean``: the larger of ``spread / sqrt(n_runs)`` and
        ``sqrt(sum sem_i^2) / n_runs`` (the runs' own correlated errors); the
        single run's ``sem`` when there is one run.
    delta : float
        Mean of the runs' standard deviations (the paper's Delta).
    delta_spread : float
        Standard deviation of the runs' Delta (NaN for one run).
    delta_err : float
        Error of ``delta``, combined the same way as ``sem``.
    """

    n_runs: int
    mean: float
    spread: float
    sem: float
    delta: float
    delta_spread: float
    delta_err: float


def mser_truncation(x, batch=5, max_fraction=0.5):
    """Number of initial taps to drop, by MSER-m (White 1997).

    The series is cut into batches of ``batch`` taps; the truncation ``d``
    (in batches) minimises ``sum_{j > d} (b_j - mean_{j > d} b)^2 / (K - d)^2``
    over the batch means ``b``, i.e. the squared error bar of the remaining
    mean: keeping biased early taps widens the spread faster than dropping
    them shrinks the count.

    Parameters
    ----------
    x : (n,) array_like
        The series, one value per tap.
    batch : int
        Batch size m [taps]; 5 is the usual choice (MSER-5).
    max_fraction : float
        Never cut more than this fraction of the series.

    Returns
    -------
    int
        Taps to drop, a multiple of ``batch``, ``0 <= d <= max_fraction n``.
    """
    x = np.asarray(x, dtype=float)
    k = len(x) // batch
    if k < 4:
        return 0
    # Batches aligned to the end so the remainder falls inside the transient.
    start = len(x) - k * batch
    b = x[start:].reshape(k, batch).mean(axis=1)
    d_max = int(max_fraction * k)
    tail_sum = np.cumsum(b[::-1])[::-1]
    tail_sq = np.cumsum((b * b)[::-1])[::-1]
    d = np.arange(d_max + 1)
    m = k - d
    sse = tail_sq[d] - tail_sum[d] ** 2 / m
    stat = sse / m.astype(float) ** 2
    best = int(np.argmin(stat))
    return start + best * batch if best > 0 else 0


def _autocorrelation(x):
    """Normalised autocorrelation function rho(k), k = 0..n-1, via FFT."""
    x = np.asarray(x, dtype=float) - np.mean(x)
    n = len(x)
    size = 1 << (2 * n - 1).bit_length()
    f = np.fft.rfft(x, size)
    acov = np.fft.irfft(f * np.conj(f), size)[:n]
    if acov[0] <= 0:
        return np.zeros(n)
    return acov / acov[0]


def integrated_autocorr_time(x, c=5.0):
    """Integrated autocorrelation time with Sokal's automatic window.

    ``tau_int(M) = 1/2 + sum_{k=1}^{M} rho(k)``, with the smallest window
    ``M >= c tau_int(M)``: long enough to hold the correlation, short enough
    that the noise in ``rho`` at large lags does not swamp the sum.
    For an AR(1) series with coefficient a, ``tau_int = (1 + a) / (2 (1 - a))``.

    Parameters
    ----------
    x : (n,) array_like
        The series.
    c : float
        Window constant; 5 is Sokal's recommendation for near-exponential
        decay.

    Returns
    -------
    tau : float
        ``tau_int`` in taps, at least 0.5 (anti-correlation is not credited).
    reliable : bool
        Whether the window settled inside the series and ``n >= 20 tau``.
    """
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n < 4:
        return 0.5, False
    rho = _autocorrelation(x)
    tau = 0.5 + np.cumsum(rho[1:])
    m = np.arange(1, n)
    ok = m >= c * tau
    if not ok.any():
        return max(0.5, float(tau[-1])), False
    t = max(0.5, float(tau[int(np.argmax(ok))]))
    return t, bool(n >= 20 * t)


def block_sem(x, min_blocks=16):
    """Error bar on the mean by block averaging (Flyvbjerg and Petersen 1989).

    Block means over blocks of 1, 2, 4, ... taps; the naive error of the block
    means grows with the block length until blocks are longer than the
    correlation, then stays flat. The first level whose value is within its
    own error of the next level's is taken as the plateau.

    Parameters
    ----------
    x : (n,) array_like
        The series.
    min_blocks : int
        Coarsest level used: at least this many blocks.

    Returns
    -------
    float
        The error bar, in the units of ``x``; NaN when the series is shorter
        than ``min_blocks`` (too short to block-average).
    """
    x = np.asarray(x, dtype=float)
    if len(x) < max(min_blocks, 2):
        return math.nan
    levels = []
    while len(x) >= max(min_blocks, 2):
        nb = len(x)
        s = np.std(x, ddof=1) / math.sqrt(nb)
        levels.append((s, s / math.sqrt(2.0 * (nb - 1))))
        x = 0.5 * (x[: nb // 2 * 2 : 2] + x[1 : nb // 2 * 2 : 2])
    for (s, e), (s_next, _) in zip(levels, levels[1:]):
        if s + e >= s_next:
            return float(s)
    return float(levels[-1][0])


def steady_state(x, transient=None, min_transient=0):
    """Steady-state statistics of one tap series.

    Parameters
    ----------
    x : (n,) array_like
        The series, one value per tap, in tap order.
    transient : int or None
        Taps to drop at the start. None: ``min_transient`` plus the MSER-5
        truncation of what follows.
    min_transient : int
        Taps known to be equilibration (e.g. a sweep's unmeasured taps).

    Returns
    -------
    SteadyState
    """
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n_total = len(x)
    if transient is None:
        start = min(int(min_transient), n_total)
        transient = start + mser_truncation(x[start:])
    transient = int(min(max(transient, 0), n_total))
    kept = x[transient:]
    n = len(kept)
    if n == 0:
        nan = math.nan
        return SteadyState(n_total, transient, 0, nan, nan, nan, nan, nan, False, nan)
    mean = float(np.mean(kept))
    std = float(np.std(kept, ddof=1)) if n > 1 else math.nan
    tau, reliable = integrated_autocorr_time(kept)
    sem = std * math.sqrt(2.0 * tau / n) if n > 1 else math.nan
    return SteadyState(n_total, transient, n, mean, std, sem, tau, block_sem(kept), reliable,
                       _drift(kept))


def _drift(kept):
    """Second-half mean minus first-half mean over its error (see `SteadyState.drift`)."""
    half = len(kept) // 2
    if half < 15:
        return math.nan
    # The error comes from the residuals of a straight line: a trend left in
    # would inflate both the variance and tau_int and hide itself.
    t = np.arange(len(kept), dtype=float)
    resid = kept - np.polyval(np.polyfit(t, kept, 1), t)
    tau, _ = integrated_autocorr_time(resid)
    var = 2.0 * np.var(resid, ddof=2) * 2.0 * tau / half
    diff = float(kept[-half:].mean() - kept[:half].mean())
    if var > 0:
        return diff / math.sqrt(var)
    return 0.0 if diff == 0 else math.copysign(math.inf, diff)


def combine_runs(states):
    """Combine the steady states of independent runs of the same state.

    Parameters
    ----------
    states : sequence of SteadyState
        One per independent run, all of the same quantity.

    Returns
    -------
    RunEnsemble
    """
    states = [s for s in states if s.n > 0]
    r = len(states)
    if r == 0:
        nan = math.nan
        return RunEnsemble(0, nan, nan, nan, nan, nan, nan)
    means = np.array([s.mean for s in states])
    stds = np.array([s.std for s in states])
    if r == 1:
        s = states[0]
        return RunEnsemble(1, s.mean, math.nan, s.sem, s.std, math.nan, s.delta_err)
    spread = float(np.std(means, ddof=1))
    # A run of a single tap has no std: the Delta statistics use the runs that have one.
    finite = stds[np.isfinite(stds)]
    delta_mean = float(finite.mean()) if finite.size else math.nan
    delta_spread = float(np.std(finite, ddof=1)) if finite.size > 1 else math.nan
    # With few runs the spread is itself very uncertain (2 runs: one degree of
    # freedom), so the error is never taken below what the runs' own
    # correlated error bars imply; a spread larger than that (runs stuck in
    # different states, as at low Gamma) wins.
    within = math.sqrt(sum(s.sem ** 2 for s in states)) / r
    within_delta = math.sqrt(sum(s.delta_err ** 2 for s in states)) / r
    return RunEnsemble(r, float(means.mean()), spread, max(spread / math.sqrt(r), within),
                       delta_mean, delta_spread,
                       max(delta_spread / math.sqrt(r), within_delta))
