"""The virtual experiment: a run folder made from a DEM simulation.

`synth_run` does what a lab does with a real cell, with the DEM as the cell:
it taps a simulated bed at the experiment's geometry and pulse, photographs
it after every measured tap with `imaging.synthetic` (or, with ``renderer =
"rig"``, `imaging.synthetic_rig`: the whole rig in view), records an
accelerometer trace per tap with `acquisition.synthetic_trace`, and writes
the ``run.toml``. The result is a run folder (DESIGN section 4) that
``tapbed inspect`` and ``tapbed process`` read like any other, with the
ground truth kept apart in ``truth/``::

    RUN/
      run.toml                   write_run_config
      images/tap_NNNNNN.png      one photo per measured tap (.jpg with a JPEG quality)
      accel/tap_NNNNNN.csv       one trace per measured tap (t_s [s], a [g])
      truth/
        synth.json               settings, versions, timings
        pulses.csv               tap, gamma, nu_hz, nu: the pulse the DEM applied
        phi.csv                  tap, image, phi (renderer's truth), phi_sim, ...
        photos/tap_NNNNNN.json   the renderer's ground truth of each photo
        sim/                     the DEM run: taps.csv, run.json, checkpoint.npz,
                                 snapshots/ of the photographed taps

Units: the DEM works in bead diameters ``d`` and ``sqrt(d/g)``; the run
folder in mm, Hz and g. Positions go from the DEM to the photo as
``mm = d units * diameter_mm`` (x from the left wall, y up from the floor,
as `imaging.synthetic.render` takes them) and the pulse frequency as
``nu_sim = nu_hz * sqrt(diameter_mm / g)`` (`acquisition.to_sim_nu`).

What the accelerometer shows: the DEM moves its box along a position
half-sine of amplitude ``A = Gamma g / (2 pi nu)^2``; the trace is instead the
lab-style upward acceleration pulse of the same peak ``Gamma`` and frequency
``nu`` (with the shaker's recoil, ringing, hum and noise of
`acquisition.synthetic_trace`), which is what an accelerometer on a real
shaker records and what ``tapbed inspect`` fits. The two share Gamma and nu,
not the waveform.

Tap-to-tap variation: with ``jitter > 0`` every tap gets its own Gamma,
``gamma * (1 + jitter * z)`` with ``z`` standard normal, applied in the DEM
(one protocol segment per tap) and shown in its trace, as a real shaker's
pulses vary a little from tap to tap.

Reproducibility and resumption: everything follows from ``seed`` (the DEM's
initial state; per tap, the photo's and the trace's noise from
``SeedSequence([seed, tap, k])``), so a rerun gives the same files. Every
file is written atomically; with ``resume=True`` the DEM continues from its
checkpoint and the taps whose photo and trace are whole and made by today's
renderer with today's photo settings are kept; the rest are made again.
The photo settings (`PHOTO_KEYS`: renderer, style, scale, JPEG quality,
window) may change on a resume, the DEM's may not: a finished run is
photographed again from its snapshots without running the DEM.
"""

import dataclasses
import functools
import hashlib
import json
import math
import os
import platform
import time
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

import acquisition
import imaging
import sim
from acquisition import (
    AccelerometerConfig,
    BeadsConfig,
    CameraConfig,
    CellConfig,
    InputError,
    Protocol,
    PulseConfig,
    RunConfig,
    Segment,
    WindowConfig,
    atomic_write,
    check_choice,
    check_integer,
    check_number,
    read_run_config,
    require,
    source_digest,
    synthetic_trace,
    to_sim_nu,
    versions,
    write_run_config,
)

__all__ = ["PHOTO_KEYS", "TRUTH_PHI_COLUMNS", "synth_run"]

TRUTH_PHI_COLUMNS = ("tap", "image", "gamma", "nu_hz", "phi", "phi_sim", "n_beads",
                     "settled", "settle_time")
"""Columns of ``truth/phi.csv``: ``phi`` is the renderer's truth (the beads'
exact positions, the imaging window rule), ``phi_sim`` the DEM's own."""

# Streams of SeedSequence([seed, tap, stream]); tap 0 holds the run-wide draws.
_PHOTO, _TRACE, _JITTER = 1, 2, 3
# Monolayer packing fraction used only to size the default cell height and
# the rig renderer's view [-].
_PHI_GUESS = 0.80
# The rig renderer's view above the bed's height at _PHI_GUESS, [mm]: a bed
# tapped loose to phi 0.75 stands 7% higher (1.0 mm in the sample's 12 mm
# cells of 180 beads), its free surface a bead or two rough.
RIG_HEADROOM_MM = 6.0


RENDERERS = ("plain", "rig")
"""Photo renderers of `synth_run`: ``"plain"``, `imaging.synthetic.render` (the photo
cropped to the cell's inner faces, square to the camera); ``"rig"``,
`imaging.synthetic_rig.render_rig` (the whole rig in view: walls with their
outer faces, frame, clamps, table, glare and specks; square to the camera; one
rig for the run: its lamp, looks, specks and view shared by the taps' photos,
their noise each one's own)."""

PHOTO_KEYS = ("renderer", "style", "px_per_mm", "jpeg_quality", "margin_mm", "phi_err_max")
"""`synth_run` settings only the photos and their run.toml depend on, not the DEM:
they may change on a resume, and a photo made with others is made again."""


def _bed_height_mm(count, diameter_mm, width_mm):
    # A bed of `count` discs in a cell `width_mm` wide at _PHI_GUESS, [mm].
    return count * math.pi / 4 * diameter_mm ** 2 / (_PHI_GUESS * width_mm)


def _seed_int(seed, tap, stream):
    return int(np.random.SeedSequence([seed, tap, stream]).generate_state(1)[0])


def _versions():
    return versions("numpy", "scipy", "numba", "cv2", "pandas")


@functools.cache
def _renderer_code():
    """Digest of the code a tap's photo, truth and trace come from.

    The whole imaging package (the renderer shares its window rule), the
    trace synthesis and this file: a photo made by other code is made again.
    """
    files = list(Path(imaging.__file__).parent.glob("*.py"))
    files += [Path(acquisition.synthetic.__file__), Path(acquisition._trace.__file__),
              Path(__file__)]
    return source_digest(files)


def _sha256(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _gammas(gamma, taps, jitter, seed):
    """Per-tap Gamma [g]: the commanded one, varied by ``jitter`` (relative sd)."""
    z = np.random.default_rng(np.random.SeedSequence([seed, 0, _JITTER])).standard_normal(taps)
    return gamma * (1.0 + jitter * z)


def _photo_taps(taps, photos):
    return list(range(1, taps + 1)) if photos is None else list(range(taps - photos + 1, taps + 1))


def _trace_duration_s(nu_hz, pre_s, recoil_stretch):
    # Pre-trigger, pulse, recoil lobe, then 30 ms of ringing and baseline:
    # shorter traces keep a sample experiment small without cutting the pulse.
    pulse_s = 0.5 / nu_hz
    return pre_s + pulse_s * (1.0 + recoil_stretch) + 0.03


def synth_run(out_dir, *, gamma, nu_hz, taps, photos=None, seed=1, width_mm=12.0, count=180,
              diameter_mm=1.0, gap_mm=1.15, height_mm=None, margin_mm=4.0, px_per_mm=26.0,
              style="front", tangential="paper", jitter=0.0, noise=0.02, resume=False,
              renderer="plain", jpeg_quality=None, phi_err_max=5e-4, progress=True):
    """Build a run folder from a DEM simulation of the experiment.

    Parameters
    ----------
    out_dir : path-like
        The run folder to write (see the module docstring).
    gamma : float
        Commanded peak acceleration of every tap [g], > 0.
    nu_hz : float
        Pulse frequency [Hz], > 0.
    taps : int
        Number of taps, >= 1.
    photos : int or None
        Photograph (and record traces of) the last ``photos`` taps only, the
        measured ones after the transient; every tap when None.
    seed : int
        Seed of the whole run (DEM initial state, photo and trace noise).
    width_mm : float
        Inner width of the cell [mm]; the DEM box is ``width_mm / diameter_mm`` d.
    count : int
        Number of beads.
    diameter_mm : float
        Bead diameter [mm]: the DEM's length unit d.
    gap_mm : float
        Front-to-back plate separation [mm], in ``[d, 2 d)``.
    height_mm : float or None
        Inner height of the cell [mm]; three times the bed's height, rounded
        up to 10 mm, when None.
    margin_mm : float
        Margin of the measuring window inside walls, floor and free surface [mm].
    px_per_mm : float
        Camera scale [px/mm].
    jpeg_quality : int or None
        Save the photos as JPEG at this quality (1-100), as a lab camera
        does; PNG (lossless) when None.
    phi_err_max : float
        run.toml's ``window.phi_err_max``: the largest phi_err of a photo
        marked ok (`acquisition.WindowConfig`).
    style : {"front", "back", "ring"}
        Bead appearance (`imaging.synthetic.STYLES`).
    renderer : {"plain", "rig"}
        The photos' renderer (`RENDERERS`): cropped to the cell, or the whole
        rig in view.
    tangential : {"paper", "truncated"}
        The DEM's tangential contact law (`sim.config.Material`).
    jitter : float
        Relative standard deviation of Gamma from tap to tap, in [0, 0.2].
    noise : float
        White noise of the traces, as a fraction of Gamma (>= 0).
    resume : bool
        Continue a run folder made with the same DEM settings: the DEM resumes
        from its checkpoint; photos and traces that are whole and made by
        today's renderer with these photo settings (`PHOTO_KEYS`) are kept,
        the others made again.
    progress : bool
        Show progress bars.

    Returns
    -------
    summary : dict
        ``run_dir``, ``taps``, ``photos`` (number), ``rendered`` (photos made by
        this call), ``remade`` (of those, photos that existed but were damaged
        or made by other code), ``seconds`` (``simulate`` and ``render`` totals, [s]) and
        ``truth_phi`` (the path of ``truth/phi.csv``).

    Raises
    ------
    acquisition.InputError
        For a bad setting, a folder that holds something else, or a resume
        with DEM settings that differ from the folder's.
    """
    require(check_integer(taps, lo=1), "--taps", None)
    if photos is not None:
        require(check_integer(photos, lo=1, hi=taps, what="'all' or an integer"), "--photos",
                None)
    require(check_integer(seed, lo=0), "--seed", None)
    require(check_choice(style, imaging.synthetic.STYLES), "--style", None)
    require(check_choice(renderer, RENDERERS), "--renderer", None)
    require(check_choice(tangential, ("paper", "truncated")), "--tangential", None)
    require(check_number(jitter, lo=0, hi=0.2, what="a relative spread"), "--jitter", None)
    require(check_number(noise, lo=0, what="a fraction of Gamma"), "--noise", None)
    require(check_number(gamma, "[g]", lo=0, lo_open=True, what="a peak acceleration"),
            "--gamma", None)
    require(check_number(nu_hz, "[Hz]", lo=0, lo_open=True, what="a pulse frequency"),
            "--nu-hz", None)
    require(check_number(diameter_mm, "[mm]", lo=0, lo_open=True, what="a diameter"),
            "--diameter-mm", None)
    require(check_number(width_mm, "[mm]", lo=0, lo_open=True, what="a width"), "--width-mm",
            None)
    require(check_integer(count, lo=1), "--count", None)
    if jpeg_quality is not None:
        require(check_integer(jpeg_quality, lo=1, hi=100, what="a JPEG quality"),
                "--jpeg-quality", None)
    if height_mm is None:
        bed_mm = _bed_height_mm(count, diameter_mm, width_mm)
        height_mm = 10.0 * math.ceil(3.0 * bed_mm / 10.0)
    config = RunConfig(
        cell=CellConfig(width_mm=float(width_mm), height_mm=float(height_mm),
                        gap_mm=float(gap_mm)),
        beads=BeadsConfig(diameter_mm=float(diameter_mm), count=count),
        pulse=PulseConfig(nu_hz=float(nu_hz), gamma=float(gamma)),
        camera=CameraConfig(px_per_mm=float(px_per_mm)),
        window=WindowConfig(margin_mm=float(margin_mm), phi_err_max=float(phi_err_max)),
        accelerometer=AccelerometerConfig(units="g"))
    settings = {"gamma": float(gamma), "nu_hz": float(nu_hz), "taps": taps, "photos": photos,
                "seed": seed, "width_mm": float(width_mm), "count": count,
                "diameter_mm": float(diameter_mm), "gap_mm": float(gap_mm),
                "height_mm": float(height_mm), "margin_mm": float(margin_mm),
                "px_per_mm": float(px_per_mm), "style": style, "tangential": tangential,
                "jitter": float(jitter), "noise": float(noise)}
    # Absent at their defaults, as in the folders made before there was a
    # choice, so those still resume.
    for key, value, default in (("renderer", renderer, "plain"),
                                ("jpeg_quality", jpeg_quality, None),
                                ("phi_err_max", float(phi_err_max), 5e-4)):
        if value != default:
            settings[key] = value

    out = Path(out_dir)
    truth = out / "truth"
    meta_path = truth / "synth.json"
    meta = _open_folder(out, meta_path, settings, config, resume)
    for sub in (out / "images", out / "accel", truth / "photos"):
        sub.mkdir(parents=True, exist_ok=True)
    write_run_config(config, out / "run.toml")

    gammas = _gammas(gamma, taps, jitter, seed)
    nu_sim = float(to_sim_nu(nu_hz, diameter_mm))
    if jitter > 0:
        protocol = Protocol(tuple(Segment(float(g), nu_sim, 1) for g in gammas))
    else:
        protocol = Protocol.from_run_config(config, taps)
    pulses = pd.DataFrame({"tap": np.arange(1, taps + 1), "gamma": gammas, "nu_hz": float(nu_hz),
                           "nu": nu_sim})
    atomic_write(truth / "pulses.csv", pulses.to_csv(index=False, lineterminator="\n"))
    try:
        cfg = sim.SimConfig().replace(
            seed=seed, system={"n_particles": count, "width": config.cell_width_d},
            material={"tangential": tangential}, protocol={"segments": protocol.to_list()},
            output={"snapshots": "all"})
    except InputError as err:
        raise InputError(out, err.field, err.expected) from None
    sim_dir = truth / "sim"
    if _dem_finished(sim_dir, taps):
        # The DEM's part is done: its photos can be made again (by another
        # renderer, say) from its snapshots without it, whatever the DEM's
        # defaults have become since.
        table = pd.read_csv(sim_dir / "taps.csv")
    else:
        # Resuming the DEM needs only its checkpoint, so the simulate call is
        # always a resume once a checkpoint exists.
        table = sim.simulate(cfg, sim_dir, resume=(sim_dir / "run.json").exists(),
                             progress=progress)
    wanted = set(_photo_taps(taps, photos))
    for snap in (sim_dir / "snapshots").glob("tap_*.npz"):
        # Only photographed taps need their snapshot; the rest would only weigh.
        if int(snap.stem.split("_")[1]) not in wanted:
            snap.unlink()

    started = time.perf_counter()
    rendered = 0
    todo = [tap for tap in sorted(wanted) if not _tap_done(out, tap, settings)]
    remade = sum(_paths(out, tap, settings)[2].is_file() for tap in todo)
    bar = tqdm(total=len(wanted), initial=len(wanted) - len(todo), unit="photo",
               desc=f"{out.name or 'synth'} photos", disable=not progress, dynamic_ncols=True)
    try:
        for tap in todo:
            _render_tap(out, sim_dir, config, settings, tap, float(gammas[tap - 1]))
            rendered += 1
            bar.update(1)
    finally:
        bar.close()
    meta["seconds"]["render"] += time.perf_counter() - started
    meta["seconds"]["simulate"] = json.loads((sim_dir / "run.json").read_text())["wall_seconds"]
    phi = _truth_phi(out, table, sorted(wanted), pulses, settings)
    atomic_write(truth / "phi.csv", phi.to_csv(index=False, lineterminator="\n"))
    meta["status"] = "finished"
    atomic_write(meta_path, json.dumps(meta, indent=2) + "\n")
    return {"run_dir": out, "taps": taps, "photos": len(wanted), "rendered": rendered,
            "remade": remade,
            "seconds": dict(meta["seconds"]), "truth_phi": truth / "phi.csv"}


def _dem_finished(sim_dir, taps):
    """Whether ``sim_dir`` holds a DEM run of ``taps`` taps that has finished."""
    try:
        run = json.loads((sim_dir / "run.json").read_text())
    except (OSError, ValueError):
        return False
    return (run.get("status") == "finished" and run.get("taps_done") == taps
            and (sim_dir / "taps.csv").is_file())


def _open_folder(out, meta_path, settings, config, resume):
    """Check ``out`` can take this run; return the metadata to carry on with."""
    if meta_path.is_file():
        if not resume:
            raise InputError(out, None, "already holds a synth run: pass --resume to continue "
                                        "it, or choose another output folder")
        old = json.loads(meta_path.read_text())
        diff = sorted(k for k in settings.keys() | old["settings"].keys()
                      if old["settings"].get(k) != settings.get(k))
        dem = [k for k in diff if k not in PHOTO_KEYS]
        if dem:
            raise InputError(meta_path, ", ".join(dem),
                             "differs from the settings of the run in this folder; resume with "
                             "the same settings or choose another output folder")
        found = read_run_config(out / "run.toml")
        if diff:
            # New photo settings: the tables they write may change, no other.
            found = dataclasses.replace(found, camera=config.camera, window=config.window)
        if found != config:
            raise InputError(out / "run.toml", None, "differs from the settings of this run; "
                                                     "it was edited by hand: restore it or start "
                                                     "a new folder")
        old["versions"] = _versions()
        old["settings"] = settings
        return old
    if out.exists() and any(out.iterdir()):
        raise InputError(out, None, "is not empty and holds no synth run; expected a new or "
                                    "empty output folder")
    meta_path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"command": "tapbed synth", "settings": settings, "versions": _versions(),
            "platform": platform.platform(), "seconds": {"simulate": 0.0, "render": 0.0},
            "status": "running"}
    atomic_write(meta_path, json.dumps(meta, indent=2) + "\n")
    return meta


def _photo_suffix(settings):
    return ".png" if settings.get("jpeg_quality") is None else ".jpg"


def _photo_made(settings):
    """The settings a photo is made with, as its truth records them."""
    return {key: settings.get(key) for key in PHOTO_KEYS}


def _paths(out, tap, settings):
    name = f"tap_{tap:06d}"
    return (out / "images" / f"{name}{_photo_suffix(settings)}", out / "accel" / f"{name}.csv",
            out / "truth" / "photos" / f"{name}.json")


def _tap_done(out, tap, settings):
    """Whether tap ``tap``'s photo and trace are whole and made by today's renderer.

    The truth file is written last and names the code, the photo settings
    and the bytes of the photo and trace it belongs to, so a file emptied,
    replaced or left from other code or settings is seen and the tap made
    again.
    """
    photo, trace, truth_json = _paths(out, tap, settings)
    if not (photo.is_file() and trace.is_file() and truth_json.is_file()):
        return False
    try:
        made = json.loads(truth_json.read_text()).get("made", {})
    except (ValueError, UnicodeDecodeError):
        return False
    return made == _made(photo, trace, settings)


def _made(photo, trace, settings):
    return {"code": _renderer_code(), "photo": _photo_made(settings),
            "photo_sha256": _sha256(photo), "trace_sha256": _sha256(trace)}


def render_photo(sim_dir, config, settings, tap):
    """The photo of tap ``tap`` and its truth, drawn from the DEM's snapshot in ``sim_dir``.

    ``config`` is the run's `acquisition.RunConfig`, ``settings`` the run's
    ``truth/synth.json`` settings (seed, style, renderer). Returns
    ``(image, truth)`` as the renderer gives them, nothing written.
    """
    with np.load(sim_dir / "snapshots" / f"tap_{tap:06d}.npz") as snap:
        x, y, d = snap["x"], snap["y"], snap["d"]
    scale = config.beads.diameter_mm
    seed = _seed_int(settings["seed"], tap, _PHOTO)
    if settings.get("renderer", "plain") == "rig":
        # One rig for the run, as a lab's camera stays put: the lamp, the
        # beads' looks, the specks, the pose and the view the run's (tap 0's
        # stream), the noise the tap's; the view up to the bed's height at
        # _PHI_GUESS and a loose bed's room above it.
        width = config.cell.width_mm
        top = _bed_height_mm(config.beads.count, scale, width) + RIG_HEADROOM_MM
        image, truth = imaging.synthetic_rig.render_rig(
            x * scale, y * scale, d * scale, cell_width_mm=width, style=settings["style"],
            px_per_mm=config.camera.px_per_mm, seed=_seed_int(settings["seed"], 0, _PHOTO),
            noise_seed=seed, view_top_mm=min(top, config.cell.height_mm),
            margin_mm=config.window.margin_mm, nominal_d_mm=scale, gap_mm=config.cell.gap_mm)
    else:
        image, truth = imaging.synthetic.render(
            x * scale, y * scale, d * scale, config.cell.width_mm,
            cell_height_mm=config.cell.height_mm, style=settings["style"],
            px_per_mm=config.camera.px_per_mm, seed=seed,
            margin_mm=config.window.margin_mm, nominal_d_mm=scale)
    return image, truth


def _render_tap(out, sim_dir, config, settings, tap, gamma):
    """Photo, its truth and the accelerometer trace of one tap, each written atomically.

    The truth goes last, with the digests `_tap_done` checks: a tap cut short
    anywhere before it is made again on resume.
    """
    photo, trace, truth_json = _paths(out, tap, settings)
    image, truth = render_photo(sim_dir, config, settings, tap)
    if settings.get("jpeg_quality") is not None:
        # Compressed once, on writing, as a camera does.
        truth["jpeg_quality"] = settings["jpeg_quality"]
    truth["tap"] = tap
    nu_hz = config.pulse.nu_hz
    pre_s, recoil_stretch = 0.05, 2.0
    t_s, a = synthetic_trace(
        gamma, nu_hz, np.random.SeedSequence([settings["seed"], tap, _TRACE]),
        noise=settings["noise"], pre_s=pre_s, recoil_stretch=recoil_stretch,
        duration_s=_trace_duration_s(nu_hz, pre_s, recoil_stretch))
    lines = "\n".join(f"{ti:.5f},{ai:.4f}" for ti, ai in zip(t_s, a))
    atomic_write(trace, "t_s,a\n" + lines + "\n")
    # A dot-name keeps half-written files out of load_run's view; the photo's
    # suffix must stay last for the encoder to pick PNG.
    tmp_photo = photo.with_name(f".{photo.stem}.tmp{photo.suffix}")
    tmp_truth = truth_json.with_name(f".{truth_json.name}.tmp")
    imaging.synthetic.write_photo(tmp_photo, image, truth, truth_path=tmp_truth)
    os.replace(tmp_photo, photo)
    for other in photo.parent.glob(f"{photo.stem}.*"):
        # The tap's photo in a format it is no longer made in: two photos of
        # one tap would both be read.
        if other != photo:
            other.unlink()
    truth = json.loads(tmp_truth.read_text())
    truth["made"] = _made(photo, trace, settings)
    tmp_truth.unlink()
    atomic_write(truth_json, json.dumps(truth))


def _truth_phi(out, table, photo_taps, pulses, settings):
    sim_rows = table.set_index("tap")
    rows = []
    for tap in photo_taps:
        photo, _, truth_json = _paths(out, tap, settings)
        truth = json.loads(truth_json.read_text())
        rows.append({"tap": tap, "image": photo.name,
                     "gamma": float(pulses["gamma"].iloc[tap - 1]),
                     "nu_hz": float(pulses["nu_hz"].iloc[tap - 1]), "phi": truth["phi"],
                     "phi_sim": float(sim_rows.loc[tap, "phi"]), "n_beads": truth["n_beads"],
                     "settled": bool(sim_rows.loc[tap, "settled"]),
                     "settle_time": float(sim_rows.loc[tap, "settle_time"])})
    return pd.DataFrame(rows, columns=list(TRUTH_PHI_COLUMNS))
