"""Ensembles of run folders side by side: tapbed against LAMMPS, or any two sets.

    python benchmarks/peer_ensemble.py --skip 20 \
        --runs tapbed sample_data/simulation/peer/tapbed_g4.9_s2? \
        --runs LAMMPS sample_data/simulation/peer/lammps_g4.9_s2? [--plot FIG.png]

A run folder is what ``tapbed simulate`` or ``benchmarks/lammps_peer.py`` writes
(``taps.csv``). For each run: the steady phi, Tr Sigma, Sigma_yy, contact number z and
the side walls' vertical force (``left_fy + right_fy``, [m g]: the weight the walls'
friction carries) over its settled taps after ``--skip`` (mean and block-averaged error,
`compare.steady_state`), and its capped taps. For each set: `compare.combine_runs` (mean of the runs, their
sd, and the error of the mean). Between the first two sets: the difference in
combined standard errors. Tap by tap: the mean and sd over each set's runs, printed
per block of ten taps and drawn with ``--plot``.
"""

import argparse
import math
import sys
from pathlib import Path

import pandas as pd

from acquisition import InputError
from compare import combine_runs, load_run, steady_state

QUANTITIES = {"phi": ".4f", "Tr Sigma": ".0f", "Sigma_yy": ".0f", "z": ".3f", "walls fy": ".1f"}


def read_run(folder):
    """The run's taps (`compare.load_run`) with ``Tr Sigma`` [m g d] and ``walls fy``
    [m g] added (NaN where the run has no wall columns)."""
    taps = load_run(Path(folder) / "taps.csv")
    taps["Tr Sigma"] = taps["Sigma_xx"] + taps["Sigma_yy"]
    walls = {"left_fy", "right_fy"} <= set(taps.columns)
    taps["walls fy"] = taps["left_fy"] + taps["right_fy"] if walls else math.nan
    return taps


def run_states(taps, skip):
    """Steady states of one run's settled taps after tap ``skip``, per quantity."""
    late = taps[(taps["tap"] > skip) & taps["settled"]]
    return {q: steady_state(late[q].to_numpy(float), transient=0) for q in QUANTITIES}


def ensemble(runs, skip):
    """Per-run states, the combined ensemble per quantity, and the capped taps.

    Parameters
    ----------
    runs : dict of str -> DataFrame
        Run name -> its taps (`read_run`).
    skip : int
        Taps left out at the start of every run (the compaction transient).

    Returns
    -------
    per_run : dict of str -> dict of str -> SteadyState
    combined : dict of str -> RunEnsemble
    capped : tuple of int
        Capped taps (``settled = False``) and all taps, over every run.
    """
    per_run = {name: run_states(taps, skip) for name, taps in runs.items()}
    combined = {q: combine_runs([s[q] for s in per_run.values()]) for q in QUANTITIES}
    capped = sum(int((~t["settled"]).sum()) for t in runs.values())
    return per_run, combined, (capped, sum(len(t) for t in runs.values()))


def tap_by_tap(runs, quantity):
    """Mean and sd (ddof = 1) over the runs of ``quantity`` at every tap number."""
    table = pd.DataFrame({name: t.set_index("tap")[quantity] for name, t in runs.items()})
    return pd.DataFrame({"mean": table.mean(axis=1), "sd": table.std(axis=1, ddof=1),
                         "runs": table.count(axis=1)})


def n_runs(runs, used=None):
    """``"5 runs"``; ``"4 of 5 runs"`` where only ``used`` of them have steady taps."""
    total = f"{len(runs)} run" + ("" if len(runs) == 1 else "s")
    return total if used is None or used == len(runs) else f"{used} of {total}"


def z_score(a, b):
    """(b - a) in combined standard errors of two `RunEnsemble`s."""
    return (b.mean - a.mean) / math.hypot(a.sem, b.sem)


def print_tables(sets, skip):
    print(f"steady states over the settled taps after tap {skip}: mean +- block-averaged "
          "error per run; per set, the mean of the runs +- its error (the larger of sd/sqrt(n) "
          "and the runs' own errors), and the runs' sd")
    results = {}
    for label, runs in sets.items():
        per_run, combined, (capped, total) = ensemble(runs, skip)
        results[label] = combined
        print(f"\n| {label} run | " + " | ".join(QUANTITIES) + " | capped |")
        print("|---" * (len(QUANTITIES) + 2) + "|")
        for name, states in per_run.items():
            cells = [f"{s.mean:{QUANTITIES[q]}} +- {s.sem:{QUANTITIES[q]}}"
                     for q, s in states.items()]
            n_capped = int((~runs[name]["settled"]).sum())
            print(f"| {name} | " + " | ".join(cells) + f" | {n_capped}/{len(runs[name])} |")
        cells = [f"**{e.mean:{QUANTITIES[q]}} +- {e.sem:{QUANTITIES[q]}}** "
                 f"(sd {e.spread:{QUANTITIES[q]}})" for q, e in combined.items()]
        print(f"| **{label}, {n_runs(runs, combined['phi'].n_runs)}** | " + " | ".join(cells)
              + f" | {capped}/{total} ({100 * capped / total:.1f}%) |")
    labels = list(results)
    if len(labels) >= 2:
        a, b = results[labels[0]], results[labels[1]]
        print(f"\n{labels[1]} - {labels[0]} in combined errors: "
              + ", ".join(f"{q} {z_score(a[q], b[q]):+.2f}" for q in QUANTITIES))
    print("\ntap by tap, per block of 10 taps: mean over runs and taps (mean sd over runs)")
    for q, fmt in QUANTITIES.items():
        print(f"{q:>9} " + "".join(f"{label:>28}" for label in sets))
        series = {label: tap_by_tap(runs, q) for label, runs in sets.items()}
        last = max(int(s.index.max()) for s in series.values())
        for start in range(1, last + 1, 10):
            row = []
            for s in series.values():
                block = s.loc[start:start + 9]
                row.append(f"{block['mean'].mean():{fmt}} ({block['sd'].mean():{fmt}})"
                           if len(block) else "")
            print(f"{start:>4}-{start + 9:<4} " + "".join(f"{c:>28}" for c in row))


def plot(sets, skip, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(QUANTITIES), 1, figsize=(7, 2.4 * len(QUANTITIES)),
                             sharex=True)
    for ax, q in zip(axes, QUANTITIES):
        for label, runs in sets.items():
            s = tap_by_tap(runs, q)
            line, = ax.plot(s.index, s["mean"], label=f"{label} ({n_runs(runs)})")
            ax.fill_between(s.index, s["mean"] - s["sd"], s["mean"] + s["sd"],
                            color=line.get_color(), alpha=0.25, lw=0)
        ax.axvline(skip + 0.5, color="0.5", ls=":", lw=1)
        ax.set_ylabel(q + (" [m g d]" if q == "Tr Sigma" else ""))
    axes[0].legend(frameon=False)
    axes[0].set_title("mean over runs, band: sd over runs; dotted: start of the steady window",
                      fontsize=9)
    axes[-1].set_xlabel("tap")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", nargs="+", action="append", required=True,
                        metavar=("LABEL", "RUN_DIR"),
                        help="a set's label and its run folders (give --runs once per set)")
    parser.add_argument("--skip", type=int, default=20,
                        help="taps left out at the start of every run")
    parser.add_argument("--plot", help="tap-by-tap figure (PNG)")
    args = parser.parse_args(argv)
    sets = {}
    for label, *folders in args.runs:
        if not folders:
            parser.error(f"--runs {label}: no run folders")
        missing = [f for f in folders if not (Path(f) / "taps.csv").is_file()]
        if missing:
            print(f"error: {missing[0]}: no taps.csv (expected a run folder)", file=sys.stderr)
            return 2
        try:
            sets[label] = {Path(f).name: read_run(f) for f in folders}
        except InputError as err:
            print(f"error: {err}", file=sys.stderr)
            return 2
    print_tables(sets, args.skip)
    if args.plot:
        plot(sets, args.skip, args.plot)
        print(f"\nfigure -> {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
