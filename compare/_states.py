"""From tap tables to steady states: one row per (source, nu, Gamma), with bootstrap replicates.

Each run of constant (Gamma, nu) is one series; its transient is dropped (the
larger of the MSER cuts of phi and, for simulations, Tr Sigma: a state is
steady only when both are) and its steady statistics computed. Runs of the same
(Gamma, nu) are independent replicas and are combined as the paper does. Runs
whose protocol has several segments (the tap-history protocol) are kept apart,
segment by segment.

The bootstrap replicates behind every uncertainty of a derived quantity
(phi_min, Gamma_min, zero crossings) resample whole independent runs when a
state has two or more, and blocks of taps longer than the correlation time when
it has one.
"""

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ._steady import combine_runs, steady_state

__all__ = [
    "SIM_QUANTITIES",
    "EXP_QUANTITIES",
    "Series",
    "States",
    "simulation_series",
    "experiment_series",
    "build_states",
    "history_segments",
]

SIM_QUANTITIES = ("phi", "Tr_Sigma", "Sigma_xx", "Sigma_xy", "Sigma_yx", "Sigma_yy",
                  "sigma_xx", "sigma_xy", "sigma_yx", "sigma_yy", "z", "wall_support")
"""Per-tap quantities summarised for simulations (those the table has)."""

EXP_QUANTITIES = ("phi",)
"""Per-tap quantities summarised for experiments."""

_TRANSIENT_KEYS = ("phi", "Tr_Sigma")


@dataclass(frozen=True)
class Series:
    """One run at constant (Gamma, nu), or one segment of a protocol run.

    Attributes
    ----------
    source : str
        ``"simulation"`` or ``"experiment"``.
    origin : str
        The folder the run came from.
    run : str
        Run (task) name.
    replica : int
        Independent-run index.
    nu : float
        Pulse frequency (sqrt(g/d) for simulations, Hz for experiments).
    gamma : float
        Peak acceleration [g]: the run's median measured value.
    gamma_std : float
        Tap-to-tap standard deviation of the measured Gamma (0 in simulations).
    taps : (n,) ndarray of int
        Tap numbers.
    values : dict
        Quantity name -> (n,) float array, one value per tap.
    n_equilibration : int
        Leading taps marked as equilibration (not measured).
    segment : int
        Protocol segment index (0 for constant runs).
    """

    source: str
    origin: str
    run: str
    replica: int
    nu: float
    gamma: float
    gamma_std: float
    taps: np.ndarray
    values: dict
    n_equilibration: int
    segment: int = 0


@dataclass(frozen=True)
class States:
    """Steady states and the runs behind them.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per state, sorted by source, nu, gamma. Columns: ``source,
        nu, gamma, gamma_std, n_runs, n_taps, transient``, and for each
        quantity Q: ``Q`` (mean over runs), ``Q_err`` (its error: spread /
        sqrt(runs), or the correlated error for one run), ``Q_spread`` (std over
        runs), ``Q_delta`` (mean over runs of the within-run std, the paper's
        Delta Q), ``Q_delta_err``, plus ``tau_phi`` [taps].
    runs : pandas.DataFrame
        One row per run: source, origin, run, replica, nu, gamma, state
        (row of ``table``), transient, n, and each quantity's mean, std, sem,
        tau and drift (`SteadyState.drift`: second-half minus first-half mean of
        the kept taps, in units of its error).
    boot : dict or None
        ``(Q, "mean" | "delta") -> (B, n_states)`` bootstrap replicates of the
        column ``Q`` or ``Q_delta``; None when not computed.
    """

    table: pd.DataFrame
    runs: pd.DataFrame
    boot: dict | None = None


def _cluster(values, rel_tol):
    """Group sorted-close values: a new group starts past ``rel_tol`` of the group's first."""
    order = np.argsort(values, kind="stable")
    labels = np.empty(len(values), dtype=int)
    label, first = -1, None
    for i in order:
        v = values[i]
        if first is None or abs(v - first) > rel_tol * max(abs(first), 1e-300):
            label, first = label + 1, v
        labels[i] = label
    return labels


def simulation_series(data):
    """Split a simulation table into constant runs and protocol runs.

    Parameters
    ----------
    data : SimulationData

    Returns
    -------
    constant : list of Series
        Runs with a single (Gamma, nu); unsettled taps are left out.
    protocol : list of list of Series
        Runs with several segments, each as its list of segment series.
    """
    constant, protocol = [], []
    quantities = [q for q in SIM_QUANTITIES if q in data.taps.columns]
    for (run, replica), rows in data.taps.groupby(["run", "replica"], sort=True):
        rows = rows[rows["settled"]]
        if rows.empty:
            continue
        settings = rows.groupby("segment", sort=True)[["gamma", "nu"]].median()
        # Equilibration and measured taps of a sweep task may be written as two
        # segments of the same setting: that is still one constant run.
        if len(settings.round(9).drop_duplicates()) > 1:
            protocol.append([_sim_series(data, run, replica, srows, seg, quantities)
                             for seg, srows in rows.groupby("segment", sort=True)])
        else:
            constant.append(_sim_series(data, run, replica, rows, 0, quantities))
    return constant, protocol


def _sim_series(data, run, replica, rows, segment, quantities):
    measured = rows["measured"].to_numpy()
    n_eq = int(np.argmax(measured)) if measured.any() else len(rows)
    return Series("simulation", str(data.source), str(run), int(replica),
                  float(rows["nu"].median()), float(rows["gamma"].median()), 0.0,
                  rows["tap"].to_numpy(), {q: rows[q].to_numpy(float) for q in quantities},
                  n_eq, int(segment))


def experiment_series(data):
    """One series per experimental run.

    Parameters
    ----------
    data : ExperimentData

    Returns
    -------
    list of Series
        Gamma and nu are the run's medians of the measured values.
    """
    out = []
    for run, rows in data.taps.groupby("run", sort=True):
        out.append(Series(
            "experiment", str(data.source), str(run), 0, float(rows["nu"].median()),
            float(rows["gamma"].median()), float(rows["gamma"].std(ddof=1)) if len(rows) > 1
            else 0.0, rows["tap"].to_numpy(), {"phi": rows["phi"].to_numpy(float)}, 0))
    return out


def _series_stats(series, transient):
    """Steady state of every quantity of a series, with one common transient."""
    if transient is None:
        cuts = [steady_state(series.values[q], None, series.n_equilibration).transient
                for q in _TRANSIENT_KEYS if q in series.values]
        transient = max(cuts)
    return {q: steady_state(v, transient) for q, v in series.values.items()}, transient


def _block_boot(x, tau, n_boot, rng):
    """Block-bootstrap replicates of (mean, std) of one steady series."""
    n = len(x)
    length = max(1, math.ceil(2.0 * tau))
    nb = n // length
    if nb < 2:
        return np.full(n_boot, np.mean(x)), np.full(n_boot, np.std(x, ddof=1) if n > 1 else np.nan)
    blocks = x[n - nb * length:].reshape(nb, length)
    sample = blocks[rng.integers(0, nb, size=(n_boot, nb))].reshape(n_boot, -1)
    return sample.mean(axis=1), sample.std(axis=1, ddof=1)


def build_states(series, transient=None, n_boot=200, seed=0, gamma_tol=0.03, nu_tol=0.03):
    """Steady states of every (source, nu, Gamma), combining independent runs.

    Parameters
    ----------
    series : sequence of Series
        Constant-protocol runs (of one or both sources).
    transient : int or None
        Taps to drop at the start of every run; None detects it (MSER-5 after
        the run's equilibration taps).
    n_boot : int
        Bootstrap replicates per state (0: none).
    seed : int
        Seed of the bootstrap generator, so a report is reproducible.
    gamma_tol, nu_tol : float
        Relative tolerance within which measured Gamma (or nu) of two runs
        count as the same setting: measured values scatter from run to run.

    Returns
    -------
    States
    """
    rng = np.random.default_rng(seed)
    rows = []
    for s in series:
        stats, cut = _series_stats(s, transient)
        row = {"source": s.source, "origin": s.origin, "run": s.run, "replica": s.replica,
               "nu_run": s.nu, "gamma_run": s.gamma, "gamma_std_run": s.gamma_std,
               "transient": cut, "n": stats["phi"].n, "_series": s, "_stats": stats}
        for q, st in stats.items():
            row.update({f"{q}_mean": st.mean, f"{q}_std": st.std, f"{q}_sem": st.sem,
                        f"{q}_tau": st.tau_int, f"{q}_drift": st.drift})
        rows.append(row)
    runs = pd.DataFrame(rows)
    if runs.empty:
        return States(pd.DataFrame(columns=["source", "nu", "gamma"]), runs, {} if n_boot else None)
    state_of = np.empty(len(runs), dtype=int)
    keys = []
    for src, part in runs.groupby("source", sort=True):
        nu_lab = _cluster(part["nu_run"].to_numpy(), nu_tol)
        for lab in np.unique(nu_lab):
            sub = part[nu_lab == lab]
            g_lab = _cluster(sub["gamma_run"].to_numpy(), gamma_tol)
            # One nu per cluster, so every state of a curve carries the same nu.
            nu = float(sub["nu_run"].median())
            for gl in np.unique(g_lab):
                idx = sub.index[g_lab == gl]
                keys.append((src, nu, float(runs.loc[idx, "gamma_run"].mean()), idx))
    keys.sort(key=lambda k: (k[0], k[1], k[2]))
    table_rows = []
    boot = {} if n_boot else None
    for i, (src, nu, gamma, idx) in enumerate(keys):
        state_of[idx] = i
        members = runs.loc[idx]
        quantities = list(members.iloc[0]["_stats"])
        trow = {"source": src, "nu": nu, "gamma": gamma,
                "gamma_std": float(np.sqrt(np.mean(members["gamma_std_run"] ** 2))),
                "n_runs": len(members), "n_taps": int(members["n"].sum()),
                "transient": float(members["transient"].mean()),
                "tau_phi": float(members["phi_tau"].mean())}
        for q in quantities:
            ens = combine_runs([st[q] for st in members["_stats"]])
            trow.update({q: ens.mean, f"{q}_err": ens.sem, f"{q}_spread": ens.spread,
                         f"{q}_delta": ens.delta, f"{q}_delta_err": ens.delta_err})
            if boot is not None:
                mb, db = _state_boot(members, q, n_boot, rng)
                boot.setdefault((q, "mean"), {})[i] = mb
                boot.setdefault((q, "delta"), {})[i] = db
        table_rows.append(trow)
    table = pd.DataFrame(table_rows)
    if boot is not None:
        n = len(table)
        boot = {k: np.column_stack([v.get(j, np.full(n_boot, np.nan)) for j in range(n)])
                for k, v in boot.items()}
    runs = runs.assign(state=state_of).drop(columns=["_series", "_stats"])
    runs = runs.rename(columns={"nu_run": "nu", "gamma_run": "gamma", "gamma_std_run": "gamma_std"})
    return States(table, runs, boot)


def _state_boot(members, q, n_boot, rng):
    """Bootstrap replicates of a state's mean and Delta of quantity q.

    Two levels: runs are resampled with replacement and each drawn run
    contributes a block-bootstrap replicate of its own taps. With a handful of
    runs, resampling runs alone has too few distinct draws and misses the
    within-run noise; the two-level scheme is slightly conservative instead.
    """
    means, stds = [], []
    for series, stats in zip(members["_series"], members["_stats"]):
        st = stats[q]
        x = series.values[q]
        x = x[np.isfinite(x)][st.transient:]
        if len(x) == 0:
            continue
        m, s = _block_boot(x, st.tau_int, n_boot, rng)
        means.append(m)
        stds.append(s)
    if not means:
        return np.full(n_boot, np.nan), np.full(n_boot, np.nan)
    means, stds = np.array(means), np.array(stds)
    pick = rng.integers(0, len(means), size=(n_boot, len(means)))
    col = np.arange(n_boot)[:, None]
    return means[pick, col].mean(axis=1), stds[pick, col].mean(axis=1)


def history_segments(protocol_run, transient=None):
    """Steady statistics of each segment of a protocol run (the tap-history figure).

    Parameters
    ----------
    protocol_run : list of Series
        The segments of one run, in order.
    transient : int or None
        As in `build_states`, applied to each segment.

    Returns
    -------
    pandas.DataFrame
        One row per segment: ``origin`` (the folder), ``run, replica,
        segment, gamma, nu, first_tap, last_tap, transient``, and for phi and
        Tr_Sigma ``Q, Q_delta, Q_err``.
    """
    rows = []
    for s in protocol_run:
        stats, cut = _series_stats(s, transient)
        row = {"origin": s.origin, "run": s.run, "replica": s.replica, "segment": s.segment,
               "gamma": s.gamma, "nu": s.nu, "first_tap": int(s.taps[0]),
               "last_tap": int(s.taps[-1]), "transient": cut}
        for q in _TRANSIENT_KEYS:
            if q in stats:
                st = stats[q]
                row.update({q: st.mean, f"{q}_delta": st.std, f"{q}_err": st.sem})
        rows.append(row)
    return pd.DataFrame(rows)
