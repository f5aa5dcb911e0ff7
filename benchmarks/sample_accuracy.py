"""The bundled sample experiment's photos against their truth: phi, status, per run.

    python benchmarks/sample_accuracy.py [--cropped] [--workers N] [RUN ...]

Every photo of each run of ``sample_data/experiment`` (all ten unless named) is
processed as ``tapbed process`` does (`imaging.process_runs`, the run's own
``run.toml`` and its ``window.phi_err_max``) and phi is scored against the
renderer's truth (``truth/phi.csv``). The bundled photos show the whole rig
(`imaging.synthetic_rig`: walls with their outer faces, frame, clamps, table,
glare, specks; JPEG at quality 90). With ``--cropped`` the same taps are drawn
again from their DEM snapshots (``truth/sim/snapshots``) by
`imaging.synthetic.render`, cropped to the cell's inner faces as the sample's
photos were before it showed the rig, with the same photo seeds, and those are
processed and scored the same way: the accuracy of each path on one set of
packings. Nothing is written outside a temporary folder.

Prints per run: photos, how many ok, warning and error, the mean and rms of
phi - true phi over the photos measured and the rms phi_err; then over all
photos the median, 90th percentile and largest abs(phi - true phi) of the ok
photos and of all measured, those ok and off by more than the runs'
window.phi_err_max, and those off by more than two phi_err (each named).
~15 s for the bundled photos on 2 cores, ~30 s more with ``--cropped``.
"""

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

import imaging
from acquisition import read_run_config
from tapbed.synth import render_photo

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "experiment"


def cropped_copy(run, into):
    """A run folder in ``into`` holding ``run``'s taps drawn cropped to the cell, as PNG,
    and their truth (``run, tap, phi``)."""
    copy = into / run.name
    (copy / "images").mkdir(parents=True)
    shutil.copy(run / "run.toml", copy / "run.toml")
    config = read_run_config(run / "run.toml")
    settings = {**json.loads((run / "truth" / "synth.json").read_text())["settings"],
                "renderer": "plain"}
    sim = run / "truth" / "sim"
    rows = []
    for snap in sorted((sim / "snapshots").glob("tap_*.npz")):
        tap = int(snap.stem.split("_")[1])
        image, truth = render_photo(sim, config, settings, tap)
        imaging.synthetic.write_photo(copy / "images" / f"{snap.stem}.png", image, truth,
                                      truth_path=into / f"{run.name}_{snap.stem}.json")
        rows.append({"run": run.name, "tap": tap, "phi": truth["phi"]})
    return copy, pd.DataFrame(rows)


def score(folders, truth, workers, out):
    """phi.csv of ``folders`` processed into ``out``, joined with ``truth``'s phi."""
    table = imaging.process_runs(folders, out, workers=workers, overlays=0,
                                 progress=False)["table"]
    return table.merge(truth[["run", "tap", "phi"]], on=["run", "tap"],
                       suffixes=("", "_true"))


def summary(table, limit):
    """Print the per-run lines and the totals of one scored table."""
    table = table.assign(dphi=table["phi"] - table["phi_true"])
    print(f"{'run':14} {'photos':>6} {'ok':>3} {'warn':>4} {'err':>3} {'mean dphi':>10} "
          f"{'rms dphi':>9} {'rms phi_err':>11}")
    for name, rows in table.groupby("run", sort=True):
        measured = rows[rows["status"] != "error"]
        counts = rows["status"].value_counts()
        print(f"{name:14} {len(rows):6d} {counts.get('ok', 0):3d} {counts.get('warning', 0):4d} "
              f"{counts.get('error', 0):3d} {measured['dphi'].mean():+10.1e} "
              f"{np.sqrt(np.mean(measured['dphi'] ** 2)):9.1e} "
              f"{np.sqrt(np.mean(measured['phi_err'] ** 2)):11.1e}")
    measured = table[table["status"] != "error"]
    off = measured["dphi"].abs()
    ok = off[measured["status"] == "ok"]
    print(f"{len(measured)} of {len(table)} photos measured, {len(ok)} ok. abs(phi - true phi): "
          f"ok median {ok.median():.1e}, 90th percentile {ok.quantile(0.9):.1e}, largest "
          f"{ok.max():.1e}; all measured median {off.median():.1e}, 90th percentile "
          f"{off.quantile(0.9):.1e}, largest {off.max():.1e}")
    beyond = measured[off > 2 * measured["phi_err"]]
    print(f"ok and off by more than window.phi_err_max ({limit:g}): {int((ok > limit).sum())}; "
          f"off by more than 2 phi_err: {len(beyond)}"
          + "".join(f"\n  {r.run} tap {r.tap}: {r.status}, phi {r.dphi:+.1e} off, phi_err "
                    f"{r.phi_err:.1e}" for r in beyond.itertuples()))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", help="run folders' names (default: all)")
    parser.add_argument("--cropped", action="store_true",
                        help="also the same taps drawn cropped to the cell")
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    args = parser.parse_args(argv)
    runs = [SAMPLE / name for name in args.runs] or sorted(SAMPLE.glob("nu*"))
    limits = {read_run_config(run / "run.toml").window.phi_err_max for run in runs}
    if len(limits) != 1:
        sys.exit(f"the runs ask for different window.phi_err_max: {sorted(limits)}")
    limit = limits.pop()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        truth = pd.concat([pd.read_csv(run / "truth" / "phi.csv").assign(run=run.name)
                           for run in runs])
        print("The bundled photos (the whole rig in view, JPEG 90):")
        summary(score(runs, truth, args.workers, tmp / "rig"), limit)
        if args.cropped:
            folders, truths = zip(*(cropped_copy(run, tmp / "cropped-runs") for run in runs))
            print("\nThe same taps drawn cropped to the cell's inner faces (PNG):")
            summary(score(list(folders), pd.concat(truths), args.workers, tmp / "cropped"),
                    limit)
    return 0


if __name__ == "__main__":
    sys.exit(main())
