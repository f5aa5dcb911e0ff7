"""Latency of ``tapbed watch``: from a photo landing in the run folder to its row in phi.csv.

A played rig: synthetic photos of a 180-bead bed in a 12 mm cell at 50 px/mm
(about 1 MPix, 851 x 1156 px, 8 bit) and their accelerometer traces are
written into a run folder one tap at a time, while ``tapbed watch`` follows
it (filesystem events; ``--poll`` to compare). Each photo lands by a rename
(complete at once) and its trace right after; the latency is the time from
the rename to the moment phi.csv holds the photo's row. Printed per tap,
with the processing time of the photo itself (from its record) and the
median over the taps after the first (the first pays for start-up and
numba's cache load). Goal: <= 1 s for a 1 MPix photo on one core.

Run: ``python benchmarks/watch_latency.py [--taps N] [--poll] [--cores 0]``
(``--cores`` pins watch to the given CPU list with taskset, for one core).
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import tomli_w

from acquisition import synthetic_trace
from imaging import synthetic

RUN_TOML = {"cell": {"width_mm": 12.0, "height_mm": 50.0, "gap_mm": 1.15},
            "beads": {"diameter_mm": 1.0, "count": 180},
            "pulse": {"nu_hz": 25.0, "gamma": 4.0, "shape": "half-sine"},
            "camera": {"px_per_mm": 50.0}, "window": {"margin_mm": 2.0},
            "accelerometer": {"units": "g"}}


def _rows(phi_csv):
    try:
        return len(pd.read_csv(phi_csv))
    except (OSError, ValueError, pd.errors.EmptyDataError):
        return 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--taps", type=int, default=8, help="photos to land (default 8)")
    parser.add_argument("--poll", action="store_true", help="watch polls instead of events")
    parser.add_argument("--cores", help="CPU list for taskset (e.g. 0: one core)")
    args = parser.parse_args()

    work = Path(tempfile.mkdtemp(prefix="tapbed-watch-bench-"))
    run, out, staged = work / "run", work / "out", work / "staged"
    for folder in (run / "images", run / "accel", staged):
        folder.mkdir(parents=True)
    (run / "run.toml").write_text(tomli_w.dumps(RUN_TOML))
    for tap in range(1, args.taps + 1):
        x, y, z = synthetic.dense_packing(180, 12.0, seed=tap)
        image, _ = synthetic.render(x, y, 1.0, 12.0, z_mm=z, px_per_mm=50.0, seed=tap)
        cv2.imwrite(str(staged / f"tap_{tap:06d}.png"), image)
        t, a = synthetic_trace(4.0, 25.0, seed=tap)
        pd.DataFrame({"t_s": t, "a": a}).to_csv(staged / f"tap_{tap:06d}.csv", index=False)
    print(f"photo: {image.shape[1]} x {image.shape[0]} px ({image.size / 1e6:.2f} MPix); "
          f"watch {'polling' if args.poll else 'on filesystem events'}"
          f"{f', on cores {args.cores}' if args.cores else ''}; "
          f"cores here: {os.cpu_count()}, load average {os.getloadavg()[0]:.1f}")

    cmd = [sys.executable, "-m", "tapbed", "watch", str(run), "-o", str(out), "--quiet",
           "--interval", "0.05"] + (["--poll"] if args.poll else [])
    if args.cores:
        cmd = ["taskset", "-c", args.cores] + cmd
    env = dict(os.environ, OMP_NUM_THREADS="1", NUMBA_NUM_THREADS="1")
    watch = subprocess.Popen(cmd, env=env)
    try:
        time.sleep(3.0)  # watch is up and has looked at the empty folder
        latencies = []
        print(f"{'tap':>4} {'latency_s':>10} {'photo_s':>8} {'status':>7} {'phi':>7}")
        for tap in range(1, args.taps + 1):
            name = f"tap_{tap:06d}"
            shutil.copy(staged / f"{name}.png", run / "images" / f".{name}.png")
            landed = time.perf_counter()
            os.replace(run / "images" / f".{name}.png", run / "images" / f"{name}.png")
            shutil.copy(staged / f"{name}.csv", run / "accel" / f"{name}.csv")
            while _rows(out / "phi.csv") < tap:
                if watch.poll() is not None:
                    raise SystemExit(f"tapbed watch ended with status {watch.returncode}")
                time.sleep(0.005)
            latency = time.perf_counter() - landed
            record = json.loads((out / "photos" / "run" / f"{name}.json").read_text())
            latencies.append(latency)
            phi = record["phi"] if record["phi"] is not None else float("nan")
            print(f"{tap:>4} {latency:>10.3f} {record['seconds']:>8.3f} {record['status']:>7} "
                  f"{phi:>7.4f}", flush=True)
            time.sleep(0.3)
    finally:
        watch.terminate()
        watch.wait()
        shutil.rmtree(work, ignore_errors=True)
    rest = latencies[1:] or latencies
    print(f"median latency over taps 2-{args.taps}: {np.median(rest):.3f} s "
          f"(max {np.max(rest):.3f} s; goal <= 1 s)")


if __name__ == "__main__":
    main()
