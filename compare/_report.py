"""The experiment-vs-simulation report: one self-contained index.html, figures and tables beside it.

Layout of the output folder::

    index.html        opens offline; no script or style from the network
    figures/*.png     one per figure
    tables/*.csv      the numbers behind every figure, the states, minima, claims
    thumbnails/*.png  one overlay photo per experimental run, reduced
"""

import contextlib
import datetime
import html
import json
import math
import shutil
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from acquisition import InputError, atomic_write

from ._claims import (NOT_ENOUGH, NOT_SUPPORTED, SUPPORTED, curve_minima, evaluate_claims,
                      rescaled_curves)
from ._collapse import collapse_metric
from ._figures import (UNITS, comparison_figure, experiment_figures, simulation_figures,
                       thumbnail)
from ._io import load_experiment, load_simulation
from ._states import build_states, experiment_series, history_segments, simulation_series

__all__ = ["Report", "build_report"]

_SUBFOLDERS = ("figures", "tables", "thumbnails")
"""The report's own folders inside its output folder (module docstring)."""

# |drift| above which a run is reported as still relaxing: a steady run of
# AR(1) taps passes it in 98-99% of cases at 100 taps (tests/compare/test_steady.py),
# so a handful of flags in a sweep of dozens of runs is more than chance.
DRIFT_Z = 3.0


@dataclass(frozen=True)
class Report:
    """What `build_report` wrote.

    Attributes
    ----------
    index : Path
        The HTML page.
    figures : tuple of FigureFile
        Every figure, in page order.
    tables : dict
        Table name -> CSV path (states, runs, minima, claims, ...).
    claims : tuple of Claim
        The claims table.
    minima : dict
        ``(source, nu) -> MinimumFit`` of phi.
    notes : tuple of str
        Notes shown at the top (given and generated).
    """

    index: Path
    figures: tuple
    tables: dict
    claims: tuple
    minima: dict
    notes: tuple


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1150px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
figure{margin:1.2em 0;padding:.6em;border:1px solid #e3e3e3;border-radius:4px}
figure img{max-width:100%;height:auto;display:block}
figcaption{font-size:.9em;color:#444;margin-top:.4em}
img.missing{outline:3px solid #c00}
table{border-collapse:collapse;font-size:.88em;margin:.8em 0}
td,th{border:1px solid #ccc;padding:.3em .5em;vertical-align:top;text-align:left}
th{background:#f3f3f3}
.supported{background:#e3f4e3}.not-supported{background:#fbe3e3}.not-enough-data{background:#f6f0d8}
.thumbs{display:flex;flex-wrap:wrap;gap:.8em}.thumbs figure{width:330px}
.note{background:#eef3fb;border-left:4px solid #6b8fd6;padding:.5em .8em;margin:.4em 0}
code{background:#f5f5f5;padding:0 .2em}
"""

# Marks every image that did not load, so a reader sees a broken figure at a
# glance (and a headless browser test can check them all).
_SCRIPT = """
window.addEventListener('load', function () {
  var imgs = document.images, bad = 0;
  for (var i = 0; i < imgs.length; i++) {
    var ok = imgs[i].complete && imgs[i].naturalWidth > 0;
    imgs[i].setAttribute('data-loaded', ok ? 'yes' : 'no');
    if (!ok) { imgs[i].className += ' missing'; bad++; }
  }
  document.body.setAttribute('data-images', imgs.length + ' images, ' + bad + ' missing');
});
"""


def _e(text):
    return html.escape(str(text))


def _figure_html(f, out):
    rel_png = f.png.relative_to(out).as_posix()
    rel_csv = f.csv.relative_to(out).as_posix()
    return (f'<figure id="{_e(f.name)}"><img src="{_e(rel_png)}" alt="{_e(f.title)}">'
            f"<figcaption><b>{_e(f.title)}.</b> {_e(f.caption)} "
            f'Data: <a href="{_e(rel_csv)}">{_e(rel_csv)}</a></figcaption></figure>')


def _table_html(df, columns, formats=None):
    formats = formats or {}
    head = "".join(f"<th>{_e(c)}</th>" for c in columns)
    rows = []
    for _, r in df.iterrows():
        cells = []
        for c in columns:
            v = r[c]
            if isinstance(v, float):
                v = "" if not math.isfinite(v) else formats.get(c, "{:.4g}").format(v)
            cells.append(f"<td>{_e(v)}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{head}</tr>{''.join(rows)}</table>"


def _claims_html(claims):
    rows = []
    for c in claims:
        cls = c.verdict.replace(" ", "-")
        detail = _e(c.evidence)
        if c.missing:
            detail += f"<br><i>Missing:</i> {_e(c.missing)}"
        rows.append(f'<tr class="{cls}"><td>{_e(c.claim)}</td><td>{_e(c.data)}</td>'
                    f"<td><b>{_e(c.verdict)}</b></td><td>{detail}</td><td>{_e(c.rule)}</td></tr>")
    return ("<table><tr><th>claim (paper)</th><th>data</th><th>verdict</th><th>numbers</th>"
            "<th>rule</th></tr>" + "".join(rows) + "</table>")


def _label(labels, path):
    if not labels:
        return ""
    for key, value in labels.items():
        if Path(key).resolve() == Path(path).resolve():
            return value
    return ""


def _minima_table(minima):
    rows = []
    for (source, nu), f in sorted(minima.items()):
        rows.append({"source": source, "nu": nu, "nu_unit": UNITS[source], "found": f.found,
                     "resolved": f.resolved, "phi_min": f.value_min, "phi_min_err": f.value_min_err,
                     "gamma_min": f.gamma_min, "gamma_min_err": f.gamma_min_err,
                     "points_in_fit": f.n_points, "bootstrap_found": f.boot_found,
                     "rise_low": f.z_low, "rise_high": f.z_high, "message": f.message})
    return pd.DataFrame(rows, columns=["source", "nu", "nu_unit", "found", "resolved", "phi_min",
                                       "phi_min_err", "gamma_min", "gamma_min_err",
                                       "points_in_fit", "bootstrap_found", "rise_low",
                                       "rise_high", "message"])


def _drift_note(source, runs):
    """A note naming the runs whose phi still drifts after their transient (empty if none)."""
    flagged = runs[runs["phi_drift"].abs() > DRIFT_Z]
    if flagged.empty:
        return []
    names = ", ".join(f"{r.run} ({r.phi_drift:+.1f})" for r in flagged.itertuples())
    return [f"{source}: {len(flagged)} of {len(runs)} runs still drift after their transient "
            f"(phi drift |z| > {DRIFT_Z:g}: second half of the kept taps against the first, "
            f"runs table column phi_drift): {names}. Their states are not steady at this "
            "length; a longer equilibration would move them."]


_METHODS = """
<h2 id="methods">How the numbers are made</h2>
<ul>
<li><b>Transient.</b> Each run's first taps are dropped by MSER-5 (White 1997): the cut that
minimises the squared error bar of the remaining mean, over batches of 5 taps, never more than
half the run; for sweeps, after the taps marked as equilibration. phi and Tr Sigma get one common
cut (the larger). Override with <code>transient=</code> (<code>--transient</code>).</li>
<li><b>Steady state of a run.</b> mean; Delta = standard deviation over the kept taps (the
paper's Delta); error bar of the mean = Delta sqrt(2 tau_int / n) with the integrated
autocorrelation time tau_int from Sokal's automatic window (c = 5); block averaging is in
<code>tables/runs_*.csv</code> as a cross-check.</li>
<li><b>Drift</b> (<code>*_drift</code> in <code>tables/runs_*.csv</code>): the second half of a run's
kept taps minus the first, over its error (standard deviation and tau_int of the taps about a
fitted straight line, so that a trend does not hide itself); about N(0, 1) for a steady run.
Runs with |phi drift| &gt; 3 are listed at the top as still relaxing.</li>
<li><b>Independent runs</b> of one (Gamma, nu) are averaged (means and Deltas); their standard
deviation is the paper's error bar (<code>*_spread</code> in the tables). Error of the average: the
larger of spread / sqrt(runs) and the runs' own correlated errors.</li>
<li><b>phi_min, Gamma_min</b>: weighted quadratic in ln Gamma through the lowest point and two
neighbours on each side; uncertainty by a bootstrap (runs resampled, and blocks of taps
longer than 2 tau_int within each run), repeating the whole procedure on each replicate.</li>
<li><b>Collapse ratio D</b>: rms difference between curves (interpolated in ln x over their common
range) divided by the rms variation of the curves; D = 0 is perfect, D &le; 0.3 is called a
collapse (one master curve carries ~90% of the variance).</li>
</ul>
"""


def build_report(exp_dirs=(), sim_dirs=(), out_dir="report", *, notes=(), labels=None,
                 transient=None, n_boot=200, seed=0, title="tapbed report"):
    """Read experiments and simulations, compute everything, and write the report.

    Parameters
    ----------
    exp_dirs : sequence of path-like
        Processed experiment folders (``phi.csv``).
    sim_dirs : sequence of path-like
        Simulation sweep folders (``sweep.csv``) or run folders (``taps.csv``).
    out_dir : path-like
        Folder to write; created if needed. ``index.html`` is its page.
    notes : sequence of str
        Lines shown at the top of the report (e.g. "the companion simulation
        was run now, 2 min on 2 cores").
    labels : dict, optional
        Folder -> provenance text shown next to it in the data-sources table,
        e.g. ``{"sample_data/sim": "bundled", "out/sim": "computed now"}``.
    transient : int or None
        Taps to drop at the start of every run; None detects the transient.
    n_boot : int
        Bootstrap replicates.
    seed : int
        Seed of the bootstrap (a report is reproducible).
    title : str
        Page title.

    Returns
    -------
    Report

    Raises
    ------
    acquisition.InputError
        For a missing folder, table or column, or a ``transient`` that
        leaves a run no taps; raised before anything is written.
    """
    out = Path(out_dir)
    exps = [load_experiment(d) for d in exp_dirs]
    sims = [load_simulation(d) for d in sim_dirs]
    constant, protocols = [], []
    for s in sims:
        c, p = simulation_series(s)
        constant.extend(c)
        protocols.extend((s, run) for run in p)
    exp_series = [x for e in exps for x in experiment_series(e)]
    _check_transient(transient, constant + exp_series + [seg for _, run in protocols
                                                         for seg in run])
    # Every input is checked: only now is anything written, so a rejected
    # report leaves nothing behind; a report that fails half-way into a new
    # folder takes the folder with it.
    with _new_folder(out):
        return _build(out, exps, sims, constant, protocols, exp_series, list(notes), labels,
                      transient, n_boot, seed, title)


def _check_transient(transient, series):
    """Refuse a transient that leaves some run (or protocol segment) no taps."""
    if transient is None or not series:
        return
    short = min(series, key=lambda x: len(x.taps))
    if transient >= len(short.taps):
        what = f"segment {short.segment} of run" if short.segment else "run"
        raise InputError(None, "--transient",
                         f"fewer taps than the shortest run has: {transient} leaves no taps of "
                         f"{what} {short.run} in {short.origin}, which has {len(short.taps)} "
                         "usable taps")


@contextlib.contextmanager
def _new_folder(out):
    created = not out.exists()
    try:
        yield
    except BaseException:
        if created:
            shutil.rmtree(out, ignore_errors=True)
        raise


def _build(out, exps, sims, constant, protocols, exp_series, notes, labels, transient, n_boot,
           seed, title):
    """Compute every state, figure and table and write the report into ``out``."""
    for sub in _SUBFOLDERS:
        (out / sub).mkdir(parents=True, exist_ok=True)
    sim = build_states(constant, transient, n_boot, seed) if constant else None
    exp = build_states(exp_series, transient, n_boot, seed + 1) if exp_series else None
    history, history_figs = [], []
    for s, run in protocols:
        segs = history_segments(run, transient)
        history.append(segs)
        rows = s.taps[(s.taps["run"] == run[0].run) & (s.taps["replica"] == run[0].replica)]
        # Two folders may each hold a run of the same name (history_r00): the
        # folder's name keeps their figures apart.
        history_figs.append((f"{Path(s.source).name} {run[0].run}", rows[rows["settled"]], segs))

    sim_min = curve_minima(sim, "simulation") if sim is not None else {}
    exp_min = curve_minima(exp, "experiment") if exp is not None else {}
    claims = evaluate_claims(sim, exp, history, sim_min, exp_min)
    minima = {**{("simulation", nu): f for nu, f in sim_min.items()},
              **{("experiment", nu): f for nu, f in exp_min.items()}}

    tables = {}

    def write(name, df):
        path = out / "tables" / f"{name}.csv"
        atomic_write(path, df.to_csv(index=False))
        tables[name] = path

    figures = {"experiment": [], "simulation": [], "comparison": []}
    if exp is not None:
        write("states_experiment", exp.table)
        write("runs_experiment", exp.runs)
        taps = pd.concat([e.taps.assign(origin=str(e.source)) for e in exps], ignore_index=True)
        figures["experiment"] = experiment_figures(exp, taps, out)
    if sim is not None:
        write("states_simulation", sim.table)
        write("runs_simulation", sim.runs)
    if sim is not None or history_figs:
        figures["simulation"] = simulation_figures(sim, history_figs, out)
    if history:
        write("history_segments", pd.concat(history, ignore_index=True))
    sim_curves = rescaled_curves(sim, "simulation", sim_min, " " + UNITS["simulation"])
    exp_curves = rescaled_curves(exp, "experiment", exp_min, " " + UNITS["experiment"])
    collapse = collapse_metric(exp_curves + sim_curves) if len(exp_curves + sim_curves) >= 2 \
        else None
    if sim_curves or exp_curves:
        figures["comparison"] = [comparison_figure(exp_curves + sim_curves, collapse, out)]
    write("minima", _minima_table(minima))
    write("claims", pd.DataFrame([c.__dict__ for c in claims]))

    thumbs = []
    for e in exps:
        for run, src in sorted(e.thumbnails.items()):
            safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in run)
            dst = out / "thumbnails" / f"{len(thumbs):03d}_{safe}.png"
            thumbnail(src, dst)
            thumbs.append((run, dst))

    for e in exps:
        if e.n_rejected:
            why = ", ".join(f"{count} {reason}" for reason, count in e.rejected.items())
            notes.append(f"{e.source}: {e.n_rejected} of {e.n_rows} photos left out ({why}); "
                         "only photos with status ok enter the steady states.")
    for s in sims:
        bad = int((~s.taps["settled"]).sum())
        if bad:
            notes.append(f"{s.source}: {bad} taps did not reach mechanical equilibrium within the "
                         "cap (settled = False) and are left out.")
    for source, states in (("experiment", exp), ("simulation", sim)):
        if states is not None:
            notes.extend(_drift_note(source, states.runs))
    if not exps:
        notes.append("No experiment folder was given (--exp): the experiment section is empty.")
    if not sims:
        notes.append("No simulation folder was given (--sim): the simulation section is empty.")

    page = _page(title, out, exps, sims, labels, notes, exp, sim, figures, thumbs, claims,
                 minima, collapse, tables)
    index = out / "index.html"
    atomic_write(index, page.encode("utf-8"))
    atomic_write(out / "report.json", json.dumps({
        "generated": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "experiments": [str(e.source) for e in exps], "simulations": [str(s.source) for s in sims],
        "labels": {str(k): v for k, v in (labels or {}).items()}, "notes": notes,
        "transient": transient, "n_boot": n_boot, "seed": seed,
        "verdicts": {f"{c.key} ({c.data})": c.verdict for c in claims}}, indent=2))
    all_figs = tuple(figures["experiment"] + figures["simulation"] + figures["comparison"])
    _remove_stale(out, {*tables.values(), *(f.png for f in all_figs), *(f.csv for f in all_figs),
                        *(path for _, path in thumbs)})
    return Report(index, all_figs, tables, claims, minima, tuple(notes))


def _remove_stale(out, written):
    """Remove what an earlier report left in ``out`` that this one did not write.

    A report rewritten into its folder from other data (fewer runs, no
    experiment) would otherwise keep the old figures, tables and thumbnails
    beside the new ones, as if they were results of this data. Done after
    the new page is in place, so the page on disk never links a missing file.
    """
    written = {Path(p).resolve() for p in written}
    for sub in _SUBFOLDERS:
        for path in (out / sub).iterdir():
            if path.suffix in (".png", ".csv") and path.is_file() and \
                    path.resolve() not in written:
                path.unlink()


def _page(title, out, exps, sims, labels, notes, exp, sim, figures, thumbs, claims, minima,
          collapse, tables):
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>{_e(title)}</title><style>{_CSS}</style><script>{_SCRIPT}</script></head>"
             f"<body><h1>{_e(title)}</h1><p>Generated {now}. Steady states of tapped quasi-2D "
             "granular beds, checked against Pugnaloni, Damas, Zuriguel and Maza, Papers in "
             "Physics 3, 030004 (2011).</p>"]
    counts = {v: sum(c.verdict == v for c in claims) for v in (SUPPORTED, NOT_SUPPORTED,
                                                               NOT_ENOUGH)}
    parts.append(f"<p><a href='#claims'>Claims</a>: {counts[SUPPORTED]} supported, "
                 f"{counts[NOT_SUPPORTED]} not supported, {counts[NOT_ENOUGH]} not enough data. "
                 "Sections: <a href='#experiment'>experiment</a>, <a href='#simulation'>"
                 "simulation</a>, <a href='#comparison'>comparison</a>, <a href='#methods'>"
                 "methods</a>.</p>")
    for n in notes:
        parts.append(f"<div class='note'>{_e(n)}</div>")
    src_rows = []
    for e in exps:
        src_rows.append({"kind": "experiment", "folder": str(e.source),
                         "provenance": _label(labels, e.source),
                         "contents": f"{e.taps['run'].nunique()} runs, {len(e.taps)} usable taps"})
    for s in sims:
        src_rows.append({"kind": f"simulation {s.kind}", "folder": str(s.source),
                         "provenance": _label(labels, s.source),
                         "contents": f"{s.taps.groupby(['run', 'replica']).ngroups} runs, "
                                     f"{len(s.taps)} taps"})
    parts.append("<h2 id='sources'>Data</h2>")
    if src_rows:
        parts.append(_table_html(pd.DataFrame(src_rows), ["kind", "folder", "provenance",
                                                           "contents"]))

    parts.append("<h2 id='experiment'>Experiment</h2>")
    if exp is None:
        parts.append("<p>No experiment data.</p>")
    else:
        parts.append("<p>nu in Hz, Gamma measured by the accelerometer where available.</p>")
        parts.extend(_figure_html(f, out) for f in figures["experiment"])
        if thumbs:
            parts.append("<h3>One overlay photo per run</h3><div class='thumbs'>")
            for run, path in thumbs:
                rel = path.relative_to(out).as_posix()
                parts.append(f"<figure><img src='{_e(rel)}' alt='overlay of {_e(run)}'>"
                             f"<figcaption>{_e(run)}</figcaption></figure>")
            parts.append("</div>")
        parts.append(_table_html(exp.table, ["nu", "gamma", "n_runs", "n_taps", "phi", "phi_err",
                                             "phi_delta"], {"phi": "{:.5f}", "phi_err": "{:.2g}",
                                                            "phi_delta": "{:.3g}"}))

    parts.append("<h2 id='simulation'>Simulation</h2>")
    if not figures["simulation"]:
        parts.append("<p>No simulation data.</p>")
    else:
        parts.append("<p>Units: nu in sqrt(g/d), Sigma in m g d, sigma = Sigma / V in m g / d, "
                     "V = N pi d^2 / (4 phi).</p>")
        parts.extend(_figure_html(f, out) for f in figures["simulation"])

    parts.append("<h2 id='comparison'>Comparison</h2>")
    if minima:
        mt = _minima_table(minima)
        parts.append(_table_html(mt, ["source", "nu", "nu_unit", "resolved", "phi_min",
                                      "phi_min_err", "gamma_min", "gamma_min_err", "message"],
                                 {"phi_min": "{:.5f}", "phi_min_err": "{:.2g}",
                                  "gamma_min": "{:.3g}", "gamma_min_err": "{:.2g}"}))
    if figures["comparison"]:
        parts.extend(_figure_html(f, out) for f in figures["comparison"])
        if collapse is not None and math.isfinite(collapse.ratio):
            parts.append(f"<p>Collapse of all rescaled curves: D = {collapse.ratio:.2f} "
                         f"(chi2/point {collapse.chi2_per_point:.2g}, {collapse.n_pairs} "
                         "pairs).</p>")
    else:
        parts.append("<p>No curve with a resolved minimum to rescale.</p>")

    parts.append("<h2 id='claims'>Claims of the paper, checked</h2>")
    parts.append(_claims_html(claims))
    parts.append(_METHODS)
    parts.append("<h2 id='tables'>Tables</h2><ul>")
    listed = sorted({p.relative_to(out).as_posix() for p in tables.values()} |
                    {p.relative_to(out).as_posix() for fs in figures.values() for p in
                     (f.csv for f in fs)})
    parts.extend(f"<li><a href='{_e(p)}'>{_e(p)}</a></li>" for p in listed)
    parts.append("</ul></body></html>")
    return "\n".join(parts)
