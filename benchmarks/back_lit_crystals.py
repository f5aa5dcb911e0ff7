"""Back-lit beds of the paper's cell, crystalline in part: the beads found, and phi.

    python benchmarks/back_lit_crystals.py [--seeds 30-37] [--effect "key 2"]
    python benchmarks/back_lit_crystals.py --seeds 1-21 --effect rig   (~4 minutes)

Back light makes glass beads dark rims around a bright lens spot, and in a
crystal the interstice between three beads rings like a bead: the first
candidates may sit there and hide the beads around it, and the first match
then turns down patches of beads whose neighbours it does not model. This
draws the rig benchmark's photos (`imaging_accuracy.make_rig_photo`: 28 mm,
900 beads, the whole rig in view) under back light at 26 and 48 px per bead,
one per packing seed, with one effect of that benchmark (default: the
2-degree keystone), and prints per photo the status, recall and precision
within d/4, centroid rms, phi - true phi and phi_err, and beside them the
same scores of cv2.HoughCircles, a detector written apart from ours (tuned
per bead size on a back-lit photo of another seed, as the rig benchmark
tunes it; its centres mapped to the cell by the true camera); then how many
have recall = precision = 1, how many are ok and off by more than 5e-4, and
how many are off by more than two phi_err. ~1 minute on one core.

Last run (`OMP_NUM_THREADS=1 python benchmarks/back_lit_crystals.py`):
16 of 16 with recall = precision = 1, none ok and wrong (13 before the bed
the frame is read from was grown down through a crystal the strength cut
had left out, its beads then the cell's first candidates: seeds 31 and 37
at 48 px per bead lost half the bed, recall 0.22 and 0.30, and seed 32 at
26 px was an error); one off by more than two phi_err by a hair (seed 31 at
26 px, -7.1e-4 against 3.5e-4: all beads found, the keystone's
foreshortening read from a crystal's contacts; none at eec5699; since
0fb71ca, the centroids' part of phi_err one axis's, seed 33 at 48 px, -6.8e-4
against 3.2e-4; all 16 read phi low, by 2e-5 to 6.8e-4). HoughCircles on the same
photos: recall 0.50-0.69 at 26 px (rms 0.041-0.048 d), 0.994-1.000 at 48
px (rms 0.017-0.021 d). Again after the threefold test (commit 02cfe4c): the
same 16 of 16, one off by more than two phi_err (seed 33 at 48 px, -6.9e-4
against 3.2e-4).

Clean rig photos of 21 packings (`--seeds 1-21 --effect rig`, commit
02cfe4c): 42 of 42 with recall = precision = 1, none ok and wrong, none off
by more than two phi_err; 40 ok, seed 8's two photos warnings (its contacts
lean 2e-3 from the vertical, taken for a back light's parallax: phi 1.6e-3
low against 8-9e-4). Before the threefold test (05b9df0): 37 of 42; seed 13
at 26 px an error (the bed found on the crystal's interstices), seeds 5 and
9 at 26 px recall 0.11 and 0.61, seeds 13 and 21 at 48 px 0.997 and 0.90,
each a warning. HoughCircles: recall 0.46-0.79 at 26 px, 0.98-1.00 at 48.
"""

import argparse
import sys

from imaging import PhotoError, ProcessConfig, process_image, synthetic_rig
import numpy as np

from imaging_accuracy import (CELL_MM, N_BEADS, RIG_EFFECTS, make_rig_photo, rig_hough,
                              tune_hough)


def seed_range(text):
    """``"30-37"`` -> range(30, 38); ``"33"`` -> range(33, 34)."""
    first, _, last = text.partition("-")
    return range(int(first), int(last or first) + 1)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seed_range, default=seed_range("30-37"),
                        help="packing seeds, FIRST-LAST (default 30-37)")
    parser.add_argument("--effect", choices=sorted(RIG_EFFECTS), default="key 2",
                        help="the rig benchmark's effect (default 'key 2')")
    args = parser.parse_args(argv)
    config = ProcessConfig(cell_width_mm=CELL_MM, bead_count=N_BEADS)
    sizes = (26, 48)
    hough_params = {}
    for px_per_bead in sizes:
        image, truth = make_rig_photo("back", px_per_bead, {}, args.seeds[0] + 50)
        hough_params[px_per_bead] = tune_hough(image, dict(
            truth, cell_left_px=-np.inf, cell_right_px=np.inf, floor_px=np.inf))
    print(f"{'':9} {'tapbed.imaging':^56} | {'cv2.HoughCircles (tuned)':^23}")
    print(f"{'seed':>4} {'px/d':>4} {'status':8} {'recall':>7} {'prec':>7} {'rms d':>7} "
          f"{'phi err':>8} {'phi_err':>8} | {'recall':>7} {'prec':>7} {'rms d':>7}")
    clean = wrong = beyond = total = 0
    for seed in args.seeds:
        for px_per_bead in sizes:
            total += 1
            image, truth = make_rig_photo("back", px_per_bead, RIG_EFFECTS[args.effect], seed)
            theirs = synthetic_rig.score_rig(
                *rig_hough(image, truth, hough_params[px_per_bead])[2:], truth)
            peer = (f"{theirs['recall']:7.4f} {theirs['precision']:7.4f} "
                    f"{theirs['rms_d']:7.4f}")
            try:
                result = process_image(image, config)
            except PhotoError as err:
                print(f"{seed:4d} {px_per_bead:4d} error    {str(err)[:45]:56} | {peer}",
                      flush=True)
                continue
            score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
            err = result.phi - truth["phi"]
            clean += score["recall"] == 1.0 and score["precision"] == 1.0
            wrong += result.status == "ok" and abs(err) > 5e-4
            beyond += abs(err) > 2 * result.phi_err
            print(f"{seed:4d} {px_per_bead:4d} {result.status:8} {score['recall']:7.4f} "
                  f"{score['precision']:7.4f} {score['rms_d']:7.4f} {err:+8.1e} "
                  f"{result.phi_err:8.1e} | {peer}", flush=True)
    print(f"\n{clean} of {total} with recall = precision = 1; ok and off by more than 5e-4: "
          f"{wrong}; off by more than 2 phi_err: {beyond}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
