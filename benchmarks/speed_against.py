"""The imaging's speed per megapixel now against an earlier commit's, timed side by side.

Speeds read in separate runs move with the machine (this one's cores by +-10%
from one run to the next), so a ratio between two runs says little. Here the
two versions take turns: the earlier commit (a temporary git worktree put
first on PYTHONPATH) times the plain photos, the checkout times the same
plain photos and the rig photos, each in a process of its own, `--pairs`
times over; every photo's figure is the least CPU time (one thread) over all
its runs. The photos are drawn once, by this checkout's renderers, and handed
to both as arrays.

Photos at 48 px per bead (`--px`), the rig benchmark's seed (11): the plain
photos of `imaging.synthetic` cropped to the cell (front, back, ring light,
gap 1.15 d) and rig photos of `imaging.synthetic_rig` (each light; clean,
rotated 3 degrees, barrel lens, all effects together).

Run:  python benchmarks/speed_against.py              (~3 min: against 15dc7cb,
                                                        the day rig photos were
                                                        first asked for)
      python benchmarks/speed_against.py --rev HEAD~3 --pairs 6
      python benchmarks/speed_against.py --rev a97aa30 --rig
                                                       (the rig photos timed by both)

Last runs (2 cores, nothing else running; commit 22d7f33 against 15dc7cb, 6
pairs, twice, with find_cell's row sums and the rectifying map made faster
in c0f441e): 15dc7cb's plain path median 0.0143-0.0153 s/MPix, the
checkout's 0.0137-0.0140 (0.92-0.96x); the checkout's rig path median
0.0201-0.0203: 1.33-1.41x 15dc7cb's plain path, 1.45-1.46x today's.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from imaging_accuracy import RIG_EFFECTS, make_photo, make_rig_photo

ROOT = Path(__file__).resolve().parents[1]
STYLES = ("front", "back", "ring")
RIG_KINDS = ("rig", "rot 3", "barrel", "all")

# Run in each version's own process: the least CPU seconds per megapixel of
# `runs` passes over the photos, as JSON {name: s/MPix}. Only cell_width_mm
# is passed: older versions take no other keys.
TIMER = """
import json, sys, time
import cv2, numpy as np
cv2.setNumThreads(1)
from imaging import ProcessConfig
from imaging._pipeline import process_image
config = ProcessConfig(cell_width_mm=28.0)
runs, paths = int(sys.argv[1]), sys.argv[2:]
photos = [(p, np.load(p)) for p in paths]
for _, image in photos:
    process_image(image, config)
best = {p: float("inf") for p in paths}
for _ in range(runs):
    for p, image in photos:
        start = time.process_time()
        process_image(image, config)
        best[p] = min(best[p], (time.process_time() - start) / (image.size / 1e6))
import imaging
best["imaging"] = imaging.__file__
print(json.dumps(best))
"""


def draw(folder, px, seed):
    # {name: path} of the plain and the rig photos, saved as .npy.
    paths = {}
    for style in STYLES:
        paths[f"plain {style}"] = make_photo(style, px, 1.15, seed)[0]
        for kind in RIG_KINDS:
            paths[f"rig {style} {kind}"] = make_rig_photo(style, px, RIG_EFFECTS[kind], seed)[0]
    saved = {}
    for name, image in paths.items():
        saved[name] = folder / (name.replace(" ", "_") + ".npy")
        np.save(saved[name], image)
    return saved


def timed(pythonpath, paths, runs, cwd):
    # Run from `cwd`, outside both checkouts: `python -c` puts the working
    # folder ahead of PYTHONPATH, and the checkout's own imaging would be
    # the one imported.
    env = dict(os.environ, PYTHONPATH=str(pythonpath), OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", TIMER, str(runs), *map(str, paths)], env=env,
                         cwd=cwd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rev", default="15dc7cb", help="the earlier commit (default 15dc7cb)")
    parser.add_argument("--pairs", type=int, default=4, help="turns of the two versions")
    parser.add_argument("--runs", type=int, default=3, help="passes over the photos per turn")
    parser.add_argument("--px", type=float, default=48.0, help="px per bead")
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--rig", action="store_true",
                        help="the earlier commit times the rig photos too (one with the rig path)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        photos = draw(tmp, args.px, args.seed)
        plain = photos if args.rig else {n: p for n, p in photos.items()
                                         if n.startswith("plain")}
        earlier = tmp / "earlier"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q",
                        str(earlier), args.rev], check=True)
        best = {"earlier": {}, "now": {}}
        try:
            for k in range(args.pairs):
                print(f"turn {k + 1} of {args.pairs} ...", file=sys.stderr, flush=True)
                for version, path, names in (("earlier", earlier, plain), ("now", ROOT, photos)):
                    got = timed(path, list(names.values()), args.runs, tmp)
                    if not got.pop("imaging").startswith(str(path)):
                        raise SystemExit(f"the {version} version's imaging was not imported "
                                         f"from {path}")
                    for name, p in names.items():
                        best[version][name] = min(best[version].get(name, np.inf), got[str(p)])
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(earlier)], check=False)
    print(f"{args.px:g} px per bead, seed {args.seed}; least CPU s/MPix over {args.pairs} x "
          f"{args.runs} runs, one thread")
    print(f"{'photo':22} {args.rev:>9} {'now':>9}")
    for name in photos:
        before = best["earlier"].get(name)
        print(f"{name:22} {'' if before is None else f'{before:9.4f}':>9} "
              f"{best['now'][name]:9.4f}")
    def median(version, path):
        return np.median([v for n, v in best[version].items() if n.startswith(path)])

    old, now_plain, rig = median("earlier", "plain"), median("now", "plain"), median("now", "rig")
    print(f"plain path median: {args.rev} {old:.4f}, now {now_plain:.4f} "
          f"({now_plain / old:.2f}x); rig path median now {rig:.4f}: {rig / old:.2f}x "
          f"{args.rev}'s plain path, {rig / now_plain:.2f}x today's")
    if args.rig:
        old_rig = median("earlier", "rig")
        print(f"rig path median: {args.rev} {old_rig:.4f}, now {rig:.4f} ({rig / old_rig:.2f}x)")


if __name__ == "__main__":
    main()
