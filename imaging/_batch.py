"""The photo batch: run folders of tap photos -> phi.csv, centroids/, overlays/.

``process_run(run_dir, out_dir=None, *, workers=1, overlays=3, progress=False)``
returns the phi table of one run folder as a DataFrame (what a notebook
wants); ``process_runs(run_dirs, out_dir, ...)`` does several into one folder
and returns a summary (``tapbed process`` and ``tapbed demo`` call it).

Output (DESIGN section 7, extended for several runs in one folder; the
columns are `acquisition.PHI_COLUMNS` and `acquisition.CENTROID_COLUMNS`):

``OUT/phi.csv``
    One row per photo of every run, in the order the runs were given and in
    tap order: ``tap, image, gamma, nu, phi, n_beads, px_per_mm, status,
    error`` and then ``run`` (the run folder's name), ``gamma_source``
    (``"measured"`` from the tap's accelerometer trace, else
    ``"commanded"`` from run.toml), ``centroids`` (the centroid file,
    relative to OUT) and ``phi_err`` (phi's one-sigma uncertainty); status
    is ok, warning (measured, the doubt in ``error``) or error.
``OUT/centroids/<run>/<image stem>.csv``
    ``x_px, y_px, x_mm, y_mm, quality`` per bead (px: x = column, y = row,
    pixel (0, 0) centred at 0; mm: from the left inner wall, y up from the
    floor). Keyed by run folder name, so runs whose photos share names do
    not collide.
``OUT/overlays/<run>/<image stem>.png``
    For a sample of photos per run (``overlays``) and every failed photo
    that could be read.
``OUT/photos/<run>/<image stem>.json``
    Per-photo record (result, window, diagnostics, the photo's size and
    modification time, the settings it was made with, the digest of its
    centroid file). A record is valid only for what made it: a photo whose
    record matches the file, the run's current settings (run.toml's cell
    width, bead diameter, window margin, camera scale and model (the model
    file's digest: a new calibration redoes the photos) and [roi], the
    run's frame, the tapbed version and a digest of the imaging code) and
    its centroid file is done, and a second call skips it, so an
    interrupted run loses nothing. Any other photo is done again, and the
    console says why (a changed setting is named). Gamma and nu are not part
    of the record: they are read from run.toml and the traces on every call.
    A photo whose processing failed inside tapbed (a bug, or an interruption,
    not a property of the photo) gets no record: its row says so, and the
    next call tries it again.
``OUT/frames/<run>.json``
    The cell's frame the run's photos share (`imaging.fit_run_frame`), where
    run.toml's ``camera.fixed`` holds (the default) and no corners are given:
    fitted over the run's first 8 photos, with the settings and those
    photos' sizes and modification times; fitted again only when they
    change (or, while a run is written, until it has 8). Its digest is part
    of every photo record's key. Where no frame could be made (photos of
    different sizes or whose walls lie on no one line even moved back by
    their own translations, fewer than 3 with the cell's faces found) the
    file says why and each photo takes its own; a photo left out of the
    frame (its own far off the others') is among its problems.
``OUT/process.json``
    Settings, versions, timings, and the problems each run folder has (also
    printed on the console), with the problems its frame met (printed too).

A run folder without photos (``images/`` missing or empty) is an error before
any work, and so is a camera model (``[camera] model``) that cannot be read or
is for photos of another size, or a region of interest or corners
(``[roi]``) outside the run's first photo. JSON files hold no NaN (JSON has
none): a missing number is null.
"""

import contextlib
import functools
import hashlib
import json
import math
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits
from tqdm import tqdm

import acquisition
import imaging
from acquisition import (CENTROID_COLUMNS, PHI_COLUMNS, InputError,
                         ignore_sigint_and_watch_parent)

from ._run import RUN_FRAME_MIN_PHOTOS, RUN_FRAME_PHOTOS, RunFrame

__all__ = ["PHOTO_SETTINGS", "process_run", "process_runs"]

# run.toml key -> the `imaging.ProcessConfig` field it sets: every setting a
# photo's result depends on, and so part of the key its record is valid for.
PHOTO_SETTINGS = {"cell.width_mm": "cell_width_mm", "beads.diameter_mm": "bead_d_mm",
                  "window.margin_mm": "margin_mm", "camera.px_per_mm": "px_per_mm",
                  "beads.count": "bead_count", "window.phi_err_max": "phi_err_max"}
# run.toml keys that make a run's `imaging._setup.PhotoSetup`: part of the
# key too (the camera model as its file's digest, beside its path).
SETUP_SETTINGS = ("camera.model", "camera.focal_length_mm", "camera.pixel_pitch_um",
                  "camera.fixed", "roi.rect", "roi.polygon", "roi.corners",
                  "roi.corners_height_mm", "roi.corners_err_px")


def _stamp(path):
    # A frame (acquisition.Frame) stands or falls with its stack or video file.
    st = (path if isinstance(path, acquisition.Frame) else Path(path)).stat()
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def _atomic_write(path, data):
    # Output sub-folders (centroids/<run>/, photos/<run>/) appear as photos are done.
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    acquisition.atomic_write(path, data)


def _digest(data):
    return hashlib.sha256(data.encode() if isinstance(data, str) else data).hexdigest()


@functools.cache
def _code_digest():
    """Digest of the code a photo's result comes from: imaging (this batch too), the phi geometry.

    The version number alone does not change while tapbed is worked on (an
    editable install); the source does. Any edit there redoes the photos.
    """
    files = list(Path(imaging.__file__).parent.glob("*.py"))
    return acquisition.source_digest(files + [Path(acquisition.geometry.__file__)])


def _photo_settings(config, camera_sha256=None):
    """What a photo's result depends on besides the photo: the key its record is valid for."""
    values = {}
    for key in (*PHOTO_SETTINGS, *SETUP_SETTINGS):
        table, name = key.split(".")
        values[key] = getattr(getattr(config, table), name)
    return {"run.toml": values, "camera_model_sha256": camera_sha256,
            "tapbed": acquisition.package_version(), "code": _code_digest()}


def _process_config(settings, setup=None):
    """The `imaging.ProcessConfig` of a photo's settings (`_photo_settings`)."""
    return imaging.ProcessConfig(**{name: settings["run.toml"][key]
                                    for key, name in PHOTO_SETTINGS.items()}, setup=setup)


def _run_setup(run):
    """A run's `PhotoSetup` (None when run.toml asks for none) and its camera file's digest.

    The camera model is read and, with the region of interest and the
    corners, checked against the run's first photo, so a model for another
    camera or a region off the photo stops the run before any work.

    Raises
    ------
    InputError
        A camera model file that is missing or bad, or for photos of
        another size; a region or corners outside the first photo.
    """
    from ._lens import Lens
    from ._setup import PhotoSetup, check_inside

    cam, roi = run.config.camera, run.config.roi
    camera, sha, lens = None, None, None
    if cam.model is not None:
        path = run.path / cam.model
        camera = acquisition.read_camera_model(path)
        sha = _digest(path.read_bytes())
    if cam.focal_length_mm is not None:
        lens = Lens(focal_length_mm=cam.focal_length_mm, pixel_pitch_mm=1e-3 * cam.pixel_pitch_um,
                    source=f"{run.path / 'run.toml'} camera.focal_length_mm, pixel_pitch_um")
    polygon = roi.polygon
    if roi.rect is not None:
        x0, y0, x1, y1 = roi.rect
        polygon = [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
    if camera is None and lens is None and polygon is None and roi.corners is None:
        return None, None
    setup = PhotoSetup(camera=camera, roi_px=polygon, corners_px=roi.corners,
                       corners_height_mm=roi.corners_height_mm,
                       corners_err_px=roi.corners_err_px or 1.0, lens=lens)
    first = next(iter(run.images.values()), None)
    try:
        shape = None if first is None else imaging.load_photo(str(first))[0].shape
    except imaging.PhotoError:
        shape = None  # its own row will say why; the next photos are checked one by one
    if shape is not None:
        h, w = shape
        if camera is not None:
            camera.check_size(w, h, f"the run's photo {first}")
        for name, points in (("rect" if roi.rect else "polygon", polygon),
                             ("corners", roi.corners)):
            problem = None if points is None else check_inside(points, w, h)
            if problem:
                raise InputError(run.path / "run.toml", f"roi.{name}",
                                 f"{problem} ({first})")
    return setup, sha


def _run_frame(run, setup, settings, out, taps):
    """The cell's frame a run's photos share, or None where each photo takes its own.

    Fitted (`imaging.fit_run_frame`) over the first
    `imaging._run.RUN_FRAME_PHOTOS` of ``taps`` (the first, so that a run
    followed as it is written, ``tapbed watch``, ends with the frame the
    finished run gives: until it has them the frame is fitted again as
    photos come, and the photos done in the last one are done again), where
    run.toml's ``camera.fixed`` holds and no corners are given; kept in
    ``OUT/frames/<run>.json`` with the settings and those photos' stamps.
    Returns ``(frame, problems)``.
    """
    camera = None if setup is None else setup.camera
    if (not run.config.camera.fixed or (setup is not None and setup.corners_px is not None)
            or len(taps) < RUN_FRAME_MIN_PHOTOS):
        return None, []
    images = [run.images[tap] for tap in sorted(taps)[:RUN_FRAME_PHOTOS]]
    path = out / "frames" / f"{run.name}.json"
    stamps = [[str(image), _stamp(image)] for image in images]
    record = _read_record(path)
    if (record is not None and record.get("settings") == settings
            and record.get("stamps") == stamps):
        frame = record.get("frame")
        return (None if frame is None else RunFrame.from_dict(frame, camera),
                record.get("problems", []))
    config = _process_config(settings, setup)
    with _single_threaded():
        imaging.warm_up()  # the fit runs the kernels; a Ctrl-C while they load is held
        frame, problems = imaging.fit_run_frame([str(image) for image in images], config)
    _atomic_write(path, _json({"settings": settings, "stamps": stamps, "problems": problems,
                               "frame": None if frame is None else frame.to_dict()}, indent=1))
    return frame, problems


def _changed(old, new):
    """The settings that differ between two `_photo_settings`, as ``key old -> new``."""
    if not isinstance(old, dict):
        return ["settings not recorded (an older tapbed)"]
    diff = [f"tapbed {old.get('tapbed')} -> {new['tapbed']}"] \
        if old.get("tapbed") != new["tapbed"] else []
    if old.get("code") != new["code"]:
        diff.append("tapbed's imaging code changed")
    if old.get("camera_model_sha256") != new["camera_model_sha256"]:
        diff.append("the camera model file changed")
    if old.get("run_frame_sha256") != new.get("run_frame_sha256"):
        diff.append("the run's frame changed")
    before = old.get("run.toml") if isinstance(old.get("run.toml"), dict) else {}
    diff += [f"{key} {before.get(key)} -> {value}" for key, value in new["run.toml"].items()
             if before.get(key) != value]
    return diff or ["settings differ"]


def _check(paths, image, settings):
    """``(record, None)`` for a photo that is done, else ``(None, why it is to be done)``.

    ``why`` is None for a photo never processed (or whose record is unreadable).
    """
    record = _read_record(paths["record"])
    if record is None:
        return None, None
    if record.get("source") != _stamp(image):
        return None, "the photo changed"
    if record.get("settings") != settings:
        changed = _changed(record.get("settings"), settings)
        return None, f"made with other settings: {', '.join(changed)}"
    try:
        data = paths["centroids"].read_bytes()
    except OSError:
        data = None
    if data is None or _digest(data) != record.get("centroids_sha256"):
        return None, "its centroid file is missing or changed"
    return record, None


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


def _interrupted(err):
    # A Ctrl-C that lands inside compiled code can surface as another error
    # (numba: SystemError "returned a result with an exception set") with the
    # KeyboardInterrupt in its chain.
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


def _internal_record(image_path, err):
    return {"status": "error", "phi": None, "n_beads": 0, "px_per_mm": None, "internal": True,
            "error": f"{image_path}: internal error (not a property of the photo; not kept, "
                     f"retried on the next call): {err!r}"}


def _process_one(task):
    """Worker: one photo -> centroid CSV, overlay, record. Returns the record.

    A failure inside tapbed is returned as a record marked ``internal`` and
    written nowhere (an old record of the photo is removed), so the photo is
    tried again on the next call; an interruption is raised as such.
    """
    import imaging

    image_path, settings, paths, want_overlay, source, setup = task
    config = _process_config(settings, setup)
    start = time.perf_counter()
    try:
        result = imaging.process_photo(image_path, config)
        table = pd.DataFrame({"x_px": result.x_px, "y_px": result.y_px, "x_mm": result.x_mm,
                              "y_mm": result.y_mm, "quality": result.quality},
                             columns=list(CENTROID_COLUMNS))
        centroids = table.to_csv(index=False, float_format="%.5f")
    except Exception as err:  # noqa: BLE001 - one photo must never end the run
        if _interrupted(err):
            raise KeyboardInterrupt from err
        with contextlib.suppress(FileNotFoundError):
            os.unlink(paths["record"])
        return _internal_record(image_path, err)
    seconds = time.perf_counter() - start
    _atomic_write(paths["centroids"], centroids)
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
        "settings": settings, "centroids_sha256": _digest(centroids),
    }
    _atomic_write(paths["record"], _json(record))
    return record


def _plain(value):
    """``value`` with NaN and infinities as None and numpy scalars and arrays as Python ones."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)


def _json(value, indent=None):
    """Strict JSON text (no NaN, which is not JSON) of records and metadata."""
    return json.dumps(_plain(value), indent=indent, allow_nan=False)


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


def process_run(run_dir, out_dir=None, *, workers=1, overlays=3, progress=False):
    """Process the photos of one run folder and return its phi table.

    Parameters
    ----------
    run_dir : path-like
        A run folder (DESIGN section 4).
    out_dir : path-like, optional
        Where the results go (see the module docstring); a second call with
        the same folder skips the photos already done. None: a temporary
        folder, removed on return, so nothing is kept (and the table's
        ``centroids`` paths point nowhere).
    workers, overlays, progress
        As for `process_runs`.

    Returns
    -------
    pandas.DataFrame
        One row per photo, in tap order, with the `acquisition.PHI_COLUMNS`:
        what ``phi.csv`` holds (``phi`` NaN where ``status`` is not ``"ok"``).
    """
    if out_dir is None:
        with tempfile.TemporaryDirectory(prefix="tapbed-") as tmp:
            return process_run(run_dir, tmp, workers=workers, overlays=overlays,
                               progress=progress)
    return process_runs([run_dir], out_dir, workers=workers, overlays=overlays,
                        progress=progress)["table"]


def process_runs(run_paths, output, *, workers=1, overlays=3, progress=True, only=None,
                 command="tapbed process", report_problems=True, overlay_taps=None):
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
    only : dict, optional
        Run folder name -> the taps to take; other photos are left out of
        this call and of its ``phi.csv`` (``tapbed watch`` passes the photos
        that are complete). None: every photo.
    command : str
        The name the console messages and ``process.json`` give.
    overlay_taps : dict, optional
        Run folder name -> the taps to draw an overlay of (when they are
        processed in this call), instead of ``overlays`` spread over the run.
    report_problems : bool
        Print each run folder's problems (they are in ``process.json`` either
        way); a run followed while it is written has new ones every second.

    Returns
    -------
    summary : dict
        ``photos``, ``processed``, ``skipped``, ``errors`` and ``warnings``
        (photos measured with a stated doubt) counts, ``internal`` (photos that
        failed inside tapbed, kept nowhere), the path of ``phi.csv`` and
        ``table``, its DataFrame.

    Raises
    ------
    InputError
        For a bad run folder or ``run.toml``, two runs with one name, a
        run without photos, a bad camera model or ``[roi]`` (see
        `_run_setup`); before anything is written.
    """
    start = time.perf_counter()
    out = Path(output)
    runs = [acquisition.resolve_frames(acquisition.load_run(p)) for p in run_paths]
    names = [r.name for r in runs]
    for name in set(names):
        if names.count(name) > 1:
            raise InputError(name, None, "two run folders with the same name; centroids/ and "
                                         "phi.csv key runs by folder name, expected unique names")
    for r in runs:
        if not r.images:
            # load_run has said why (images/ missing or empty, unusable files).
            raise InputError(r.path, None, "a run folder with photos to process; "
                                           + "; ".join(r.problems))
    setups = {r.name: _run_setup(r) for r in runs}
    out.mkdir(parents=True, exist_ok=True)

    rows, tasks, frame_problems = [], [], {}
    for r in runs:
        for problem in r.problems if report_problems else ():
            print(f"{command}: {r.path}: {problem}", file=sys.stderr)
        setup, camera_sha256 = setups[r.name]
        settings = _photo_settings(r.config, camera_sha256)
        taps = [tap for tap in r.images if only is None or tap in only.get(r.name, ())]
        run_frame, frame_problems[r.name] = _run_frame(r, setup, settings, out, taps)
        for problem in frame_problems[r.name] if report_problems else ():
            print(f"{command}: {r.path}: the cell's frame: {problem}", file=sys.stderr)
        if run_frame is not None:
            setup = replace(setup or imaging.PhotoSetup(), run_frame=run_frame)
            settings = dict(settings, run_frame_sha256=_digest(_json(run_frame.to_dict())))
            if report_problems:
                faces = run_frame.frame.diagnostics["faces"]
                tilt = (f", tilt {faces['tilt_deg']:.2f} degrees" if "tilt_deg" in faces else "")
                print(f"{command}: {r.path}: the cell's frame fitted over "
                      f"{len(run_frame.photos)} photos (walls converge "
                      f"{faces['walls_converge_deg']:.3f} degrees{tilt}, k1 "
                      f"{run_frame.frame.k1:+.4f})", file=sys.stderr)
        pulses = _pulses(r)
        sample = (_overlay_taps(list(r.images), overlays) if overlay_taps is None
                  else set(overlay_taps.get(r.name, ())))
        redo = {}
        for tap, image in r.images.items():
            if only is not None and tap not in only.get(r.name, ()):
                continue
            stem = image.stem
            paths = {"centroids": out / "centroids" / r.name / f"{stem}.csv",
                     "overlay": out / "overlays" / r.name / f"{stem}.png",
                     "record": out / "photos" / r.name / f"{stem}.json"}
            rows.append((r.name, tap, image, pulses[tap], paths, settings))
            record, why = _check(paths, image, settings)
            if record is None:
                tasks.append((str(image), settings, paths, tap in sample, _stamp(image), setup))
                if why is not None:
                    redo.setdefault(why, []).append(image.name)
        for why, images in redo.items():
            print(f"{command}: {r.path}: {len(images)} photo(s) done again, {why} "
                  f"({', '.join(images[:3])}{', ...' if len(images) > 3 else ''})",
                  file=sys.stderr)

    fresh = {}  # record path -> record, for the photos done in this call
    bar = tqdm(total=len(tasks), desc=command, unit="photo", disable=not progress,
               file=sys.stderr)
    try:
        # Set in this process before the workers fork, so they start with it:
        # a fork that resizes thread pools which have run can hang.
        with _single_threaded():
            if tasks:
                imaging.warm_up()
            if workers == 1 or len(tasks) <= 1:
                for task in tasks:
                    fresh[task[2]["record"]] = _process_one(task)
                    bar.update()
            else:
                _pool_map(tasks, min(workers, len(tasks)), fresh, bar)
    finally:
        bar.close()
        table = _phi_table(rows, out, fresh)
        _atomic_write(out / "phi.csv", table.to_csv(index=False))
    errors = int((table["status"] == "error").sum())
    warnings = int((table["status"] == "warning").sum())
    internal = sum(bool(rec.get("internal")) for rec in fresh.values())
    meta = {
        "command": command,
        "runs": [{"path": str(r.path), "name": r.name, "config": r.config.to_dict(),
                  "photos": len(r.images), "problems": list(r.problems),
                  "frame_problems": frame_problems.get(r.name, [])} for r in runs],
        "settings": {"workers": workers, "overlays": overlays},
        "versions": acquisition.versions("numpy", "scipy", "cv2", "numba", "pandas"),
        "photos": len(rows), "processed": len(tasks), "skipped": len(rows) - len(tasks),
        "errors": errors, "warnings": warnings, "internal_errors": internal,
        "seconds": {"wall": time.perf_counter() - start,
                    "per_photo_mean": _mean_seconds(rows)},
    }
    _atomic_write(out / "process.json", _json(meta, indent=2))
    return {"photos": len(rows), "processed": len(tasks), "skipped": len(rows) - len(tasks),
            "errors": errors, "warnings": warnings, "internal": internal,
            "phi_csv": out / "phi.csv", "table": table}


def _pool_map(tasks, workers, fresh, bar):
    """Run `_process_one` over ``tasks`` in a pool of ``workers`` processes."""
    # The workers leave Ctrl-C (sent to the whole process group) to this
    # process, so no photo is interrupted half-way and taken for a bad one,
    # and they exit by themselves if this process is killed.
    pool = ProcessPoolExecutor(max_workers=workers, initializer=ignore_sigint_and_watch_parent,
                               initargs=(os.getpid(),))
    try:
        futures = {pool.submit(_process_one, t): t for t in tasks}
        for future in as_completed(futures):
            task = futures[future]
            try:
                fresh[task[2]["record"]] = future.result()
            except BrokenProcessPool as err:
                # A worker died (killed, out of memory): its photo, and those
                # not started, are no photo's fault; they are tried again.
                fresh[task[2]["record"]] = _internal_record(task[0], err)
            bar.update()
    except BaseException:
        # Photos under way finish (seconds) and are kept; none starts after.
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _read_record(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _number(value):
    return math.nan if value is None else float(value)


def _phi_table(rows, out, fresh):
    records = []
    for name, tap, image, (gamma, nu, source), paths, settings in rows:
        rec = fresh.get(paths["record"])
        if rec is None:
            # Only a record valid for the current settings stands for the photo.
            rec, _ = _check(paths, image, settings)
        if rec is None:
            rec = {"status": "error", "error": f"{image}: not processed (interrupted)",
                   "phi": None, "n_beads": 0, "px_per_mm": None}
        records.append({
            "tap": tap, "image": image.name, "gamma": gamma, "nu": nu,
            "phi": _number(rec["phi"]), "n_beads": rec["n_beads"],
            "px_per_mm": _number(rec["px_per_mm"]),
            "status": rec["status"], "error": rec["error"], "run": name,
            "gamma_source": source,
            "centroids": paths["centroids"].relative_to(out).as_posix(),
            "phi_err": rec.get("phi_err", float("nan")),
        })
    return pd.DataFrame(records, columns=list(PHI_COLUMNS))


def _mean_seconds(rows):
    seconds = [rec["seconds"] for *_, paths, _ in rows
               if (rec := _read_record(paths["record"])) is not None and "seconds" in rec]
    return float(np.mean(seconds)) if seconds else None
