"""The bundled sample experiment as a rig photographs it: phi against the truth, per run.

    python benchmarks/sample_rig.py [RUN ...]

Every photographed tap of each run of ``sample_data/experiment`` (all ten unless named)
is drawn again from its DEM snapshot (``truth/sim/snapshots``) with the whole rig in view
(`imaging.synthetic_rig.render_rig`, what ``tapbed synth --renderer rig`` makes of it:
the same settings and photo seed), processed as ``tapbed process`` does with the run's
``run.toml``, and scored against the renderer's truth. The bundled photos themselves
are cropped to the cell (``--renderer plain``); this is the sample's cell, 12 mm at
26 px per mm, as a lab's camera sees it. Nothing is written.

Prints per run: photos, how many ok, warning and error, the mean and rms of
phi - true phi and the rms phi_err; then over all photos the median, 90th percentile
and largest abs(phi - true phi), those ok and off by more than 5e-4, and those off by
more than two phi_err. ~2 minutes on one core.

Last run (`OMP_NUM_THREADS=1 python benchmarks/sample_rig.py`, 2 shared cores): 144 of
150 photos measured, 6 errors (no cell found: the bed 11.1-11.2 beads wide, or its
beads not lined up along a wall; a floor or a wall found a bead off the face the beads
touch), 3 ok and 141 warnings (phi_err above 5e-4, the walls' part alone is 4.2e-4 in a
12 mm cell at 26 px per mm; the contacts' stretch; a bead too many or too few); mean
phi - true phi +0.8e-4 to +6.5e-4 per run; abs(phi - true phi) median 3.2e-4, 90th
percentile 8.1e-4, largest 3.8e-3; none ok and off by more than 5e-4, none off by more
than two phi_err. At commit bba0d3a, before the faces' profiles across beads the bed's
candidates missed were left out: the same 144, 0 ok, median 6.3e-4, 90th percentile
1.9e-3, largest 4.9e-3, every run's mean +1e-5 to +1.2e-3. The bundled photos, cropped
to the cell, give a median of 8.3e-5 (sample_data/experiment/README.md).
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from acquisition import read_run_config
from imaging import PhotoError, process_image
from imaging._batch import _photo_settings, _process_config
from tapbed.synth import render_photo

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "experiment"


def photos(run):
    """(image, truth) of every photographed tap of ``run``, drawn with the rig in view."""
    config = read_run_config(run / "run.toml")
    settings = {**json.loads((run / "truth" / "synth.json").read_text())["settings"],
                "renderer": "rig"}
    sim = run / "truth" / "sim"
    for snap in sorted((sim / "snapshots").glob("tap_*.npz")):
        yield render_photo(sim, config, settings, int(snap.stem.split("_")[1]))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", help="run folders' names (default: all)")
    args = parser.parse_args(argv)
    runs = [SAMPLE / name for name in args.runs] or sorted(SAMPLE.glob("nu*"))
    print(f"{'run':14} {'photos':>6} {'ok':>3} {'warn':>4} {'err':>3} {'mean dphi':>10} "
          f"{'rms dphi':>9} {'rms phi_err':>11}")
    err, sigma, status = [], [], []
    for run in runs:
        # As tapbed process takes the run's run.toml.
        config = _process_config(_photo_settings(read_run_config(run / "run.toml")))
        e, s, st = [], [], []
        for image, truth in photos(run):
            try:
                result = process_image(image, config)
            except PhotoError:
                st.append("error")
                continue
            st.append(result.status)
            e.append(result.phi - truth["phi"])
            s.append(result.phi_err)
        e, s = np.array(e), np.array(s)
        print(f"{run.name:14} {len(st):6d} {st.count('ok'):3d} {st.count('warning'):4d} "
              f"{st.count('error'):3d} {np.mean(e):+10.1e} {np.sqrt(np.mean(e ** 2)):9.1e} "
              f"{np.sqrt(np.mean(s ** 2)):11.1e}", flush=True)
        err.extend(e)
        sigma.extend(s)
        status.extend(x for x in st if x != "error")
    err, sigma, status = np.abs(err), np.array(sigma), np.array(status)
    print(f"\n{len(err)} photos measured: abs(phi - true phi) median {np.median(err):.1e}, 90th "
          f"percentile {np.percentile(err, 90):.1e}, largest {err.max():.1e}; "
          f"ok and off by more than 5e-4: {int(np.sum((status == 'ok') & (err > 5e-4)))}; "
          f"off by more than 2 phi_err: {int(np.sum(err > 2 * sigma))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
