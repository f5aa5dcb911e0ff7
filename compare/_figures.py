"""The report's figures: each one a PNG and the CSV table of exactly what it plots.

Figures are drawn on `matplotlib.figure.Figure` objects (the Agg canvas), never
through pyplot, so no GUI backend or global state is touched. Units: Gamma in
g; simulated nu in sqrt(g/d), Sigma in m g d, sigma in m g / d (2D stress is a
force per length); experimental nu in Hz.
"""

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
from PIL import Image

from acquisition import atomic_path, atomic_write

__all__ = ["FigureFile", "UNITS", "experiment_figures", "simulation_figures", "comparison_figure",
           "thumbnail"]

UNITS = {"simulation": "sqrt(g/d)", "experiment": "Hz"}
"""Unit of nu per source."""

GAMMA = r"$\Gamma$ (peak acceleration, g)"
PHI = r"packing fraction $\phi$"
DPHI = r"$\Delta\phi$ (std over taps)"
TR = r"Tr $\Sigma$ [m g d]"


@dataclass(frozen=True)
class FigureFile:
    """One figure of the report.

    Attributes
    ----------
    name : str
        File stem, shared by the PNG and the CSV.
    png : Path
        The picture.
    csv : Path
        The table behind it.
    title : str
        Short title.
    caption : str
        What is plotted, with units and what the error bars are.
    """

    name: str
    png: Path
    csv: Path
    title: str
    caption: str


ERRORS = ("Error bars: error of the mean over independent runs (the larger of spread/sqrt(runs) "
          "and the runs' correlated error bars), or the correlated error of a single run.")


def _figure(ncols=1):
    fig = Figure(figsize=(5.4 * ncols, 4.0), layout="constrained", dpi=100)
    axes = fig.subplots(1, ncols, squeeze=False)[0]
    return fig, list(axes)


def _save(fig, table, name, out, title, caption):
    png, csv = out / "figures" / f"{name}.png", out / "tables" / f"{name}.csv"
    # Atomic, as every result: a report killed while rewriting a figure
    # leaves the old picture its old page links to, never half of one.
    with atomic_path(png) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    atomic_write(csv, table.to_csv(index=False))
    return FigureFile(name, png, csv, title, caption)


def _colors(nus):
    cmap = colormaps["viridis"]
    nus = sorted(nus)
    return {nu: cmap(0.1 + 0.75 * i / max(1, len(nus) - 1)) for i, nu in enumerate(nus)}


def _by_nu(table):
    for nu in sorted(table["nu"].unique()):
        yield float(nu), table[table["nu"] == nu].sort_values("gamma")


def _nu_label(nu, source):
    return rf"$\nu$ = {nu:.3g} {UNITS[source]}"


def _curve_plot(ax, table, source, x, y, yerr=None, xerr=None, marker="o", label_suffix="",
                fill=True, colors=None):
    colors = colors or _colors(table["nu"].unique())
    for nu, part in _by_nu(table):
        c = colors[nu]
        ax.errorbar(part[x], part[y], yerr=None if yerr is None else part[yerr],
                    xerr=None if xerr is None else part[xerr], fmt=f"{marker}-", ms=4, capsize=2,
                    lw=1, color=c, mfc=c if fill else "white",
                    label=_nu_label(nu, source) + label_suffix)


def _finish(ax, xlabel, ylabel, logx=False, legend=True):
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if logx:
        # Plain numbers at 1-2-5 steps: "20" reads better than "2 x 10^1".
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax.grid(True, alpha=0.3)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)


def _cols(table, names):
    return table[[c for c in names if c in table.columns]].copy()


def experiment_figures(states, taps, out):
    """Figures of the experiment section.

    Parameters
    ----------
    states : States
        Experimental steady states.
    taps : pandas.DataFrame
        The usable taps of all experimental folders, with ``origin`` (folder)
        and ``run`` columns.
    out : Path
        Report folder (with ``figures/`` and ``tables/``).

    Returns
    -------
    list of FigureFile
    """
    t = states.table
    figs = []
    fig, (ax,) = _figure()
    _curve_plot(ax, t, "experiment", "gamma", "phi", "phi_err", "gamma_std")
    _finish(ax, GAMMA, PHI, logx=True)
    figs.append(_save(fig, _cols(t, ["nu", "gamma", "gamma_std", "phi", "phi_err", "phi_spread",
                                     "n_runs", "n_taps", "transient"]),
                      "exp_phi_vs_gamma", out, "Experiment: steady-state phi vs Gamma",
                      "Steady-state packing fraction against the measured peak acceleration, one "
                      "curve per pulse frequency. Horizontal bars: tap-to-tap std of the measured "
                      "Gamma. " + ERRORS))
    fig, (ax,) = _figure()
    _curve_plot(ax, t, "experiment", "gamma", "phi_delta", "phi_delta_err")
    _finish(ax, GAMMA, DPHI, logx=True)
    figs.append(_save(fig, _cols(t, ["nu", "gamma", "phi_delta", "phi_delta_err", "n_runs"]),
                      "exp_delta_phi_vs_gamma", out, "Experiment: Delta phi vs Gamma",
                      "Fluctuation of phi (std over the steady taps of a run, averaged over runs). "
                      "Compare with the image resolution of phi (about 0.001 in the paper)."))
    hist = _histogram_figure(states, taps, out)
    if hist is not None:
        figs.append(hist)
    figs.append(_series_figure(states, taps, out))
    return figs


def _steady_taps(states, taps):
    """Tap rows of the runs behind ``states`` with their state row and a steady flag."""
    r = states.runs[["origin", "run", "transient", "state"]]
    merged = taps.merge(r, on=["origin", "run"], how="inner")
    order = merged.groupby(["origin", "run"]).cumcount()
    return merged.assign(steady=order >= merged["transient"])


def _histogram_figure(states, taps, out):
    t = states.table
    counts = t.groupby("nu").size()
    if counts.empty or counts.max() < 2:
        return None
    nu = float(counts.idxmax())
    part = t[t["nu"] == nu].sort_values("gamma")
    i_low = part["phi"].idxmin()
    i_high = part["gamma"].idxmax()
    if i_low == i_high:
        i_low = part.index[0]
    rows = _steady_taps(states, taps)
    rows = rows[rows["steady"] & rows["state"].isin([i_low, i_high])]
    fig, (ax,) = _figure()
    bins = np.histogram_bin_edges(rows["phi"], bins=30)
    for i, color in ((i_low, "tab:green"), (i_high, "tab:red")):
        sel = rows[rows["state"] == i]
        ax.hist(sel["phi"], bins=bins, histtype="stepfilled", alpha=0.5, color=color,
                label=rf"$\Gamma$ = {t.at[i, 'gamma']:.3g} ({len(sel)} taps)")
    _finish(ax, PHI, "taps")
    ax.set_title(_nu_label(nu, "experiment"), fontsize=9)
    table = rows[["state", "run", "tap", "phi"]].assign(gamma=rows["state"].map(t["gamma"]),
                                                      nu=nu)
    return _save(fig, table, "exp_phi_histograms", out, "Experiment: histograms of phi",
                 f"Steady-state phi of every tap at nu = {nu:.3g} Hz, for the Gamma of lowest phi "
                 "and for the largest Gamma (the paper's Fig. 6b).")


def _series_figure(states, taps, out):
    rows = _steady_taps(states, taps)
    nus = sorted(states.table["nu"].unique())
    fig, axes = _figure(min(len(nus), 3) or 1)
    gmin, gmax = rows["gamma"].min(), rows["gamma"].max()
    cmap = colormaps["plasma"]
    for ax, nu in zip(axes, nus):
        sel = rows[rows["state"].map(states.table["nu"]) == nu]
        groups = sorted(sel.groupby(["origin", "run"]), key=lambda kv: kv[1]["gamma"].median())
        for _, r in groups:
            g = r["gamma"].median()
            frac = 0.0 if gmax <= gmin else math.log(g / gmin) / math.log(gmax / gmin)
            ax.plot(r["tap"], r["phi"], lw=0.7, color=cmap(0.85 * frac),
                    label=rf"$\Gamma$ = {g:.3g}")
            cut = r.loc[r["steady"], "tap"]
            if len(cut):
                ax.axvline(cut.iloc[0], color=cmap(0.85 * frac), lw=0.6, ls=":")
        ax.set_title(_nu_label(nu, "experiment"), fontsize=9)
        _finish(ax, "tap number", PHI, legend=len(groups) <= 8)
    table = rows[["origin", "run", "tap", "gamma", "nu", "phi", "steady"]]
    return _save(fig, table, "exp_phi_vs_tap", out, "Experiment: phi tap after tap",
                 "phi after every tap of each run (the equilibration picture, the paper's Fig. 2). "
                 "Dotted lines: where the detected transient ends (MSER-5, or as overridden).")


def simulation_figures(states, history, out):
    """The paper's simulation figure set.

    Parameters
    ----------
    states : States or None
        Simulated steady states (None: only the history figures).
    history : sequence of (str, pandas.DataFrame, pandas.DataFrame)
        For each protocol run: its name, its taps (tap, segment, gamma, nu,
        phi, Tr_Sigma) and its `history_segments`.
    out : Path
        Report folder.

    Returns
    -------
    list of FigureFile
    """
    if states is None or states.table.empty:
        return [_history_figure(name, taps, segs, out) for name, taps, segs in history]
    t = states.table
    colors = _colors(t["nu"].unique())
    src = "simulation"
    figs = []

    fig, (a, b) = _figure(2)
    _curve_plot(a, t, src, "gamma", "phi", "phi_err", colors=colors)
    _finish(a, GAMMA, PHI, logx=True)
    _curve_plot(b, t, src, "gamma", "phi_delta", "phi_delta_err", colors=colors)
    _finish(b, GAMMA, DPHI, logx=True)
    figs.append(_save(fig, _cols(t, ["nu", "gamma", "phi", "phi_err", "phi_spread", "phi_delta",
                                     "phi_delta_err", "n_runs", "n_taps", "transient", "tau_phi"]),
                      "sim_phi_vs_gamma", out, "Simulation: phi and Delta phi vs Gamma",
                      "(a) steady-state packing fraction, (b) its fluctuation, against Gamma for "
                      "each nu (the paper's Fig. 7). " + ERRORS))

    fig, (ax,) = _figure()
    _curve_plot(ax, t, src, "phi", "phi_delta", "phi_delta_err", colors=colors)
    _finish(ax, PHI, DPHI)
    figs.append(_save(fig, _cols(t, ["nu", "gamma", "phi", "phi_delta", "phi_delta_err"]),
                      "sim_delta_phi_vs_phi", out, "Simulation: Delta phi vs phi",
                      "Fluctuations against the mean packing fraction (the paper's Fig. 8): the "
                      "branch below Gamma_min and the branch above it."))

    fig, (a, b) = _figure(2)
    _curve_plot(a, t, src, "gamma", "sigma_yy", "sigma_yy_err", colors=colors,
                label_suffix=r", $\sigma_{yy}$")
    _curve_plot(a, t, src, "gamma", "sigma_xx", "sigma_xx_err", marker="s", fill=False,
                colors=colors, label_suffix=r", $\sigma_{xx}$")
    _finish(a, GAMMA, r"$\sigma_{yy}$ (filled), $\sigma_{xx}$ (open) [m g / d]", logx=True)
    _curve_plot(b, t, src, "gamma", "sigma_xy", "sigma_xy_err", colors=colors)
    b.axhline(0, color="k", lw=0.6)
    _finish(b, GAMMA, r"$\sigma_{xy}$ [m g / d]", logx=True)
    figs.append(_save(fig, _cols(t, ["nu", "gamma"] + [f"sigma_{c}{s}" for c in ("xx", "yy", "xy")
                                                       for s in ("", "_err")]),
                      "sim_sigma_vs_gamma", out, "Simulation: stress components vs Gamma",
                      "(a) diagonal components of the stress sigma = Sigma / V, (b) the off-diagonal "
                      "sigma_xy, against Gamma (the paper's Fig. 9). " + ERRORS))

    if "wall_support" in t and np.isfinite(t["wall_support"].to_numpy(float)).any():
        fig, (ax,) = _figure()
        _curve_plot(ax, t, src, "gamma", "wall_support", "wall_support_err", colors=colors)
        ax.axhline(0, color="k", lw=0.6)
        _finish(ax, GAMMA, "weight held by the walls' friction / weight", logx=True)
        figs.append(_save(fig, _cols(t, ["nu", "gamma", "wall_support", "wall_support_err"]),
                          "sim_wall_support_vs_gamma", out, "Simulation: wall friction vs Gamma",
                          "The share of the bed's weight the side walls' friction holds up: "
                          "positive where the walls carry part of the weight (the Janssen "
                          "effect, the paper's sigma_xy > 0), negative where they push the bed "
                          "down after strong taps; its zero is Gamma_shear=0. " + ERRORS))

    fig, (ax,) = _figure()
    _curve_plot(ax, t, src, "gamma", "Tr_Sigma", "Tr_Sigma_err", colors=colors)
    _finish(ax, GAMMA, TR, logx=True)
    figs.append(_save(fig, _cols(t, ["nu", "gamma", "Tr_Sigma", "Tr_Sigma_err", "Tr_Sigma_spread"]),
                      "sim_trace_vs_gamma", out, "Simulation: Tr Sigma vs Gamma",
                      "Trace of the force moment tensor against Gamma (the paper's Fig. 10). "
                      + ERRORS))

    fig, (a, b) = _figure(2)
    _curve_plot(a, t, src, "Tr_Sigma", "Sigma_yy", "Sigma_yy_err", colors=colors,
                label_suffix=r", $\Sigma_{yy}$")
    _curve_plot(a, t, src, "Tr_Sigma", "Sigma_xx", "Sigma_xx_err", marker="s", fill=False,
                colors=colors, label_suffix=r", $\Sigma_{xx}$")
    _finish(a, TR, r"$\Sigma_{yy}$ (filled), $\Sigma_{xx}$ (open) [m g d]")
    _curve_plot(b, t, src, "Tr_Sigma", "Sigma_xy", "Sigma_xy_err", colors=colors)
    b.axhline(0, color="k", lw=0.6)
    _finish(b, TR, r"$\Sigma_{xy}$ [m g d]")
    figs.append(_save(fig, _cols(t, ["nu", "gamma", "Tr_Sigma", "Tr_Sigma_err"] +
                                 [f"Sigma_{c}{s}" for c in ("xx", "yy", "xy", "yx")
                                  for s in ("", "_err")]),
                      "sim_Sigma_vs_trace", out, "Simulation: Sigma components vs Tr Sigma",
                      "The master curves: (a) diagonal, (b) off-diagonal components of the force "
                      "moment tensor against its trace, every Gamma and nu (the paper's Fig. 11)."))

    fig, (a, b) = _figure(2)
    _curve_plot(a, t, src, "gamma", "Tr_Sigma_delta", "Tr_Sigma_delta_err", colors=colors)
    _finish(a, GAMMA, r"$\Delta$Tr $\Sigma$ [m g d]", logx=True)
    _curve_plot(b, t, src, "Tr_Sigma", "Tr_Sigma_delta", "Tr_Sigma_delta_err", colors=colors)
    _finish(b, TR, r"$\Delta$Tr $\Sigma$ [m g d]")
    figs.append(_save(fig, _cols(t, ["nu", "gamma", "Tr_Sigma", "Tr_Sigma_delta",
                                     "Tr_Sigma_delta_err", "Sigma_xx_delta", "Sigma_yy_delta"]),
                      "sim_delta_trace", out, "Simulation: fluctuations of Tr Sigma",
                      "Std over taps of Tr Sigma against (a) Gamma and (b) the mean Tr Sigma "
                      "(the paper's Fig. 13)."))

    fig, (ax,) = _figure()
    for nu, part in _by_nu(t):
        ax.errorbar(part["Tr_Sigma"], part["phi"], xerr=part["Tr_Sigma_err"], yerr=part["phi_err"],
                    fmt="o-", ms=4, capsize=2, lw=1, color=colors[nu], label=_nu_label(nu, src))
    _finish(ax, TR, PHI)
    figs.append(_save(fig, _cols(t, ["nu", "gamma", "Tr_Sigma", "Tr_Sigma_err", "phi", "phi_err"]),
                      "sim_phi_vs_trace", out, "Simulation: the phi-Tr Sigma plane",
                      "Steady states in the phi-Tr Sigma plane (the paper's Fig. 14): equal phi "
                      "with different Tr Sigma and vice versa."))

    for name, taps, segments in history:
        figs.append(_history_figure(name, taps, segments, out))
    return figs


def _history_figure(name, taps, segments, out):
    fig, (a, b) = _figure(2)
    for ax, q, label in ((a, "phi", PHI), (b, "Tr_Sigma", TR)):
        ax.plot(taps["tap"], taps[q], lw=0.5, color="0.35")
        for _, s in segments.iterrows():
            ax.axvspan(s["first_tap"], s["last_tap"], alpha=0.08,
                       color="tab:red" if s["gamma"] > segments["gamma"].min() else "tab:blue")
            start = s["first_tap"] + s["transient"]
            for level, style in ((s[q], "-"), (s[q] - s[f"{q}_delta"], ":"),
                                 (s[q] + s[f"{q}_delta"], ":")):
                ax.hlines(level, start, s["last_tap"], colors="k", linestyles=style, lw=1.2)
            ax.annotate(rf"$\Gamma$={s['gamma']:.3g}", (s["first_tap"], ax.get_ylim()[1]),
                        va="top", fontsize=8)
        _finish(ax, "tap number", label, legend=False)
    nu = segments["nu"].iloc[0]
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in str(name))
    table = taps[["tap", "segment", "gamma", "nu", "phi", "Tr_Sigma"]]
    return _save(fig, table, f"sim_history_{safe}", out, f"Simulation: tap history ({name})",
                 f"(a) phi and (b) Tr Sigma after every tap of a segmented protocol at nu = "
                 f"{nu:.3g} sqrt(g/d) (the paper's Fig. 3). Solid: steady mean of each segment "
                 "after its transient; dotted: mean +- Delta.")


def comparison_figure(curves, collapse, out):
    """The rescaled overlay phi/phi_min vs Gamma/Gamma_min of every experimental and simulated nu.

    Parameters
    ----------
    curves : sequence of Curve
        From `rescaled_curves`; ``group`` tells experiment from simulation.
    collapse : Collapse or None
        Its ratio goes into the title.
    out : Path
        Report folder.

    Returns
    -------
    FigureFile
    """
    fig, (ax,) = _figure()
    rows = []
    groups = {"simulation": [c for c in curves if c.group == "simulation"],
              "experiment": [c for c in curves if c.group == "experiment"]}
    styles = {"simulation": ("o", "viridis", True), "experiment": ("s", "autumn", False)}
    for group, cs in groups.items():
        marker, cmap_name, fill = styles[group]
        cmap = colormaps[cmap_name]
        for i, c in enumerate(cs):
            col = cmap(0.1 + 0.7 * i / max(1, len(cs) - 1))
            ax.errorbar(c.x, c.y, yerr=c.y_err, fmt=f"{marker}-", ms=4, capsize=2, lw=1,
                        color=col, mfc=col if fill else "white", label=c.label)
            rows.append(pd.DataFrame({"source": group, "curve": c.label, "gamma_over_gamma_min": c.x,
                                      "phi_over_phi_min": c.y, "error": c.y_err}))
    ax.axhline(1.0, color="k", lw=0.5)
    ax.axvline(1.0, color="k", lw=0.5)
    if collapse is not None and math.isfinite(collapse.ratio):
        ax.set_title(f"collapse ratio D = {collapse.ratio:.2f} over {collapse.n_pairs} pair(s)",
                     fontsize=9)
    _finish(ax, r"$\Gamma / \Gamma_{min}$", r"$\phi / \phi_{min}$", logx=True)
    table = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(
        columns=["source", "curve", "gamma_over_gamma_min", "phi_over_phi_min", "error"])
    return _save(fig, table, "compare_rescaled", out,
                 "Experiment and simulation: rescaled curves",
                 "phi/phi_min against Gamma/Gamma_min for every nu whose minimum is resolved; "
                 "squares: experiment, circles: simulation. Error bars include the error of "
                 "phi_min.")


def thumbnail(src, dst, width=320):
    """Write a reduced copy of an overlay photo.

    Parameters
    ----------
    src, dst : Path
        Source PNG and destination PNG.
    width : int
        Width of the copy [px]; the aspect ratio is kept.
    """
    with Image.open(src) as im:
        im = im.convert("RGB")
        if im.width > width:
            im = im.resize((width, max(1, round(im.height * width / im.width))))
        with atomic_path(dst) as tmp:
            im.save(tmp, format="PNG")
