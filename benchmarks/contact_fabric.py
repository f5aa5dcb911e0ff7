"""The beads' contacts' own stretch along y in DEM packings, against the uncertainty claimed.

    python benchmarks/contact_fabric.py [RUN ...]

`imaging._frame.lattice_aspect` reads a stretch along y from the beads'
contacts; its sigma's floor, the packing's own anisotropy, was measured on
`imaging.synthetic.dense_packing` beds. Here it meets packings that code did
not make: the DEM's (`sim`) beds of the bundled sample experiment, tapped and
settled, in their true positions (``truth/photos/tap_*.json``). Prints per
run the mean stretch / sigma, then over all photos the rms stretch, the mean
sigma, the spread of stretch / sigma (1 if the sigma is right) and the photos
beyond two and three sigmas, each named.

Last run (the ten bundled runs, 150 photos of 180 beads, ~310 contacts
each): rms stretch 1.7e-4 against a mean sigma of 3.0e-4, stretch / sigma
mean -0.19 and sd 0.47 (the sigma conservative by two on these beds), one
photo beyond three sigmas: nu25hz_g12.0 tap 25, -1.86e-3 at 5.2 sigmas with
212 contacts, a bed whose contacts lean toward the vertical.
"""

import argparse
import json
from pathlib import Path

import numpy as np

from imaging._frame import lattice_aspect

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "experiment"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", help="run folders' names (default: all)")
    args = parser.parse_args(argv)
    runs = [SAMPLE / name for name in args.runs] or sorted(p.parent.parent for p in
                                                             SAMPLE.glob("*/truth/synth.json"))
    rows = []
    for run in runs:
        for path in sorted((run / "truth" / "photos").glob("tap_*.json")):
            truth = json.loads(path.read_text())
            stretch, sigma, n = lattice_aspect(np.asarray(truth["x_mm"]),
                                               np.asarray(truth["y_mm"]), truth["nominal_d_mm"])
            rows.append((run.name, path.stem, stretch, sigma, n))
    for name in dict.fromkeys(r[0] for r in rows):
        z = [r[2] / r[3] for r in rows if r[0] == name]
        print(f"{name:14} photos {len(z):3d}  stretch / sigma mean {np.mean(z):+.2f}")
    stretch, sigma = np.array([r[2] for r in rows]), np.array([r[3] for r in rows])
    z = stretch / sigma
    print(f"{len(rows)} photos, {np.mean([r[4] for r in rows]):.0f} contacts each: rms stretch "
          f"{np.sqrt(np.mean(stretch ** 2)):.1e}, mean sigma {sigma.mean():.1e}; stretch / sigma "
          f"mean {z.mean():+.2f}, sd {z.std():.2f}; beyond 2 sigma {int((abs(z) > 2).sum())}, "
          f"beyond 3 {int((abs(z) > 3).sum())}")
    for (run, tap, a, s, n), zz in zip(rows, z):
        if abs(zz) > 2:
            print(f"  {run} {tap}: {a:+.2e} at {zz:+.1f} sigma, {n} contacts")


if __name__ == "__main__":
    main()
