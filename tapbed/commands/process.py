"""``tapbed process RUN... -o DIR``: tap photos -> phi.csv, centroids/, overlays/.

Output (DESIGN section 7, extended for several runs in one DIR):

``DIR/phi.csv``
    One row per photo of every run, in the order the runs were given and in
    tap order: ``tap, image, gamma, nu, phi, n_beads, px_per_mm, status,
    error`` and then ``run`` (the run folder's name), ``gamma_source``
    (``"measured"`` from the tap's accelerometer trace, else
    ``"commanded"`` from run.toml), ``centroids`` (the centroid file,
    relative to DIR) and ``phi_err`` (phi's one-sigma uncertainty); status
    is ok, warning (measured, the doubt in ``error``) or error.
``DIR/centroids/<run>/<image stem>.csv``
    ``x_px, y_px, x_mm, y_mm, quality`` per bead (px: x = column, y = row,
    pixel (0, 0) centred at 0; mm: from the left inner wall, y up from the
    floor). Keyed by run folder name, so runs whose photos share names do
    not collide.
``DIR/overlays/<run>/<image stem>.png``
    For a sample of photos per run (``--overlays``) and every failed photo
    that could be read.
``DIR/photos/<run>/<image stem>.json``
    Per-photo record (result, window, diagnostics, the photo's size and
    modification time). A photo whose record exists and matches the file is
    done: a second call skips it, so an interrupted run loses nothing.
``DIR/process.json``
    Settings, versions, timings, and the problems each run folder has.
"""

import contextlib
import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits
from tqdm import tqdm

import acquisition
import imaging
from acquisition import InputError

__all__ = ["register", "run", "process_runs"]

PHI_COLUMNS = ("tap", "image", "gamma", "nu", "phi", "n_beads", "px_per_mm", "status", "error",
               "run", "gamma_source", "centroids", "phi_err")
CENTROID_COLUMNS = ("x_px", "y_px", "x_mm", "y_mm", "quality")


def register(sub):
    """Add the ``process`` sub-command to ``sub`` (an argparse subparsers object)."""
    p = sub.add_parser(
        "process", help="photos -> phi.csv, centroids/, overlays/",
        description="Find the beads in every tap photo of one or more run folders and "
                    "measure the packing fraction in the window; resumes where it stopped.")
    p.add_argument("runs", nargs="+", metavar="RUN", help="run folder(s) (see DESIGN 4)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="N",
                   help="worker processes (default: all cores, %(default)s here)")
    p.add_argument("--overlays", type=int, default=3, metavar="K",
                   help="overlay pictures per run, spread over its taps (default 3)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args):
    """Run ``tapbed process`` from parsed arguments; returns the exit status."""
    if args.workers < 1:
        raise InputError("--workers", None, f"expected an integer >= 1, got {args.workers}")
    if args.overlays < 0:
        raise InputError("--overlays", None, f"expected an integer >= 0, got {args.overlays}")
    summary = process_runs(args.runs, args.output, workers=args.workers,
                           overlays=args.overlays, progress=not args.quiet)
    print(f"tapbed process: {summary['photos']} photos ({summary['processed']} processed, "
          f"{summary['skipped']} already done), {summary['errors']} with errors -> "
          f"{Path(args.output) / 'phi.csv'}")
    return 0


def _stamp(path):
    st = Path(path).stat()
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def _atomic_write(path, data):
    # Output sub-folders (centroids/<run>/, photos/<run>/) appear as photos are done.
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    acquisition.atomic_write(path, data)


def _done(record_path, image_path):
    if not record_path.is_file():
        return False
    try:
        record = json.loads(record_path.read_text())
    except (OSError, ValueError):
        return False
    return record.get("source") == _stamp(image_path)


@contextlib.contextmanager
def _single_threaded():
    # One photo is many small array operations: the thread pools of BLAS and
    # OpenCV cost more than they give there (at 26 px per bead a photo took
    # 2-4x longer beside other work), and N workers x N threads oversubscribe
    # the cores. The parallelism is across photos.
    limits = threadpool_limits(1)
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        limits.restore_original_limits()
        cv2.setNumThreads(threads)


def _process_one(task):
    """Worker: one photo -> centroid CSV, overlay, record. Returns the record."""
    import imaging

    image_path, config_kw, paths, want_overlay, source = task
    config = imaging.ProcessConfig(**config_kw)
    start = time.perf_counter()
    try:
        result = imaging.process_photo(image_path, config)
    except Exception as err:  # noqa: BLE001 - one photo must never end the run
        result = imaging.PhotoResult(status="error",
                                     error=f"{image_path}: internal error: {err!r}")
    seconds = time.perf_counter() - start
    table = pd.DataFrame({"x_px": result.x_px, "y_px": result.y_px, "x_mm": result.x_mm,
                          "y_mm": result.y_mm, "quality": result.quality},
                         columns=list(CENTROID_COLUMNS))
    _atomic_write(paths["centroids"], table.to_csv(index=False, float_format="%.5f"))
    if want_overlay:
        try:
            grey, _ = imaging.load_photo(image_path)
            imaging.write_overlay(paths["overlay"], grey, result)
        except imaging.PhotoError:
            pass  # an unreadable photo has nothing to draw on; its row says why
    record = {
        "status": result.status, "error": result.error, "phi": result.phi,
        "phi_err": result.phi_err, "n_beads": result.n_beads, "px_per_mm": result.px_per_mm,
        "window_mm": None if result.window_mm is None else list(result.window_mm),
        "diagnostics": result.diagnostics, "seconds": seconds, "source": source,
    }
    _atomic_write(paths["record"], json.dumps(record, default=_json_default))
    return record


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


def _pulses(run):
    # Tap -> (gamma, nu, source): measured where the trace gave a pulse.
    measured = {}
    if run.traces:
        table = acquisition.measure_pulses(run)
        for row in table.itertuples(index=False):
            if row.status != "error" and np.isfinite(row.gamma) and np.isfinite(row.nu):
                measured[int(row.tap)] = (float(row.gamma), float(row.nu), "measured")
    commanded = (float(run.config.pulse.gamma), float(run.config.pulse.nu_hz), "commanded")
    return {tap: measured.get(tap, commanded) for tap in run.images}


def _overlay_taps(taps, k):
    if k == 0 or not taps:
        return set()
    idx = np.unique(np.linspace(0, len(taps) - 1, min(k, len(taps))).round().astype(int))
    return {taps[i] for i in idx}


def process_runs(run_paths, output, *, workers=1, overlays=3, progress=True):
    """Process every photo of the given run folders into ``output``.

    Parameters
    ----------
    run_paths : list of path-like
        Run folders (DESIGN section 4).
    output : path-like
        The output folder (created if missing); see the module docstring.
    workers : int
        Worker processes; 1 processes in this process.
    overlays : int
        Overlay pictures per run, spread evenly over its taps.
    progress : bool
        Show a progress bar (tqdm, on stderr).

    Returns
    -------
    summary : dict
        ``photos``, ``processed``, ``skipped``, ``errors`` counts and the
        path of ``phi.csv``.

    Raises
    ------
    InputError
        For a bad run folder or ``run.toml``, or two runs with one name.
    """
    start = time.perf_counter()
    out = Path(output)
    runs = [acquisition.load_run(p) for p in run_paths]
    names = [r.name for r in runs]
    for name in set(names):
        if names.count(name) > 1:
            raise InputError(name, None, "two run folders with the same name; centroids/ and "
                                         "phi.csv key runs by folder name, expected unique names")
    out.mkdir(parents=True, exist_ok=True)

    rows, tasks = [], []
    for r in runs:
        cfg = r.config
        config_kw = {"cell_width_mm": cfg.cell.width_mm, "bead_d_mm": cfg.beads.diameter_mm,
                     "margin_mm": cfg.window.margin_mm, "px_per_mm": cfg.camera.px_per_mm}
        pulses = _pulses(r)
        sample = _overlay_taps(list(r.images), overlays)
        for tap, image in r.images.items():
            stem = image.stem
            paths = {"centroids": out / "centroids" / r.name / f"{stem}.csv",
                     "overlay": out / "overlays" / r.name / f"{stem}.png",
                     "record": out / "photos" / r.name / f"{stem}.json"}
            rows.append((r.name, tap, image, pulses[tap], paths))
            if not _done(paths["record"], image):
                tasks.append((str(image), config_kw, paths, tap in sample, _stamp(image)))

    bar = tqdm(total=len(tasks), desc="tapbed process", unit="photo", disable=not progress,
               file=sys.stderr)
    try:
        # Set in this process before the workers fork, so they start with it:
        # a fork that resizes thread pools which have run can hang.
        with _single_threaded():
            if workers == 1 or len(tasks) <= 1:
                for task in tasks:
                    _process_one(task)
                    bar.update()
            else:
                imaging.warm_up()
                with ProcessPoolExecutor(max_workers=min(workers, len(tasks))) as pool:
                    for future in as_completed([pool.submit(_process_one, t) for t in tasks]):
                        future.result()
                        bar.update()
    finally:
        bar.close()
        table = _phi_table(rows, out)
        _atomic_write(out / "phi.csv", table.to_csv(index=False))
    errors = int((table["status"] != "ok").sum())
    meta = {
        "command": "tapbed process",
        "runs": [{"path": str(r.path), "name": r.name, "config": r.config.to_dict(),
                  "photos": len(r.images), "problems": list(r.problems)} for r in runs],
        "settings": {"workers": workers, "overlays": overlays},
        "versions": _versions(),
        "photos": len(rows), "processed": len(tasks), "skipped": len(rows) - len(tasks),
        "errors": errors,
        "seconds": {"wall": time.perf_counter() - start,
                    "per_photo_mean": _mean_seconds(rows)},
    }
    _atomic_write(out / "process.json", json.dumps(meta, indent=2, default=str))
    return {"photos": len(rows), "processed": len(tasks), "skipped": len(rows) - len(tasks),
            "errors": errors, "phi_csv": out / "phi.csv"}


def _read_record(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _phi_table(rows, out):
    records = []
    for name, tap, image, (gamma, nu, source), paths in rows:
        rec = _read_record(paths["record"])
        if rec is None:
            rec = {"status": "error", "error": f"{image}: not processed (interrupted)",
                   "phi": float("nan"), "n_beads": 0, "px_per_mm": float("nan")}
        records.append({
            "tap": tap, "image": image.name, "gamma": gamma, "nu": nu,
            "phi": rec["phi"], "n_beads": rec["n_beads"], "px_per_mm": rec["px_per_mm"],
            "status": rec["status"], "error": rec["error"], "run": name,
            "gamma_source": source,
            "centroids": paths["centroids"].relative_to(out).as_posix(),
            "phi_err": rec.get("phi_err", float("nan")),
        })
    return pd.DataFrame(records, columns=list(PHI_COLUMNS))


def _mean_seconds(rows):
    seconds = [rec["seconds"] for *_, paths in rows
               if (rec := _read_record(paths["record"])) is not None and "seconds" in rec]
    return float(np.mean(seconds)) if seconds else None


def _versions():
    import cv2
    import numba
    import scipy

    import tapbed
    return {"tapbed": tapbed.__version__, "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "opencv": cv2.__version__,
            "numba": numba.__version__, "pandas": pd.__version__}
