"""A simulation run on disk: deposition, the protocol's taps, and the files they leave.

``OUT/`` receives (DESIGN section 7):

- ``taps.csv``: one row per tap (the contract columns first, then extras);
- ``run.json``: the full resolved config, seed, package version, steps and
  wall-clock seconds, status;
- ``snapshots/tap_NNNNNN.npz``: ``x, y, d, box_y`` and the contact list with
  forces, after the taps `Output.snapshots` selects (tap 0 is the deposit);
- ``checkpoint.npz``: the full state after the last finished tap.

Every file is replaced atomically after each tap, so a run killed at any
point continues with ``resume=True`` from its last finished tap and ends with
the same ``taps.csv``, byte for byte, as a run never interrupted.
"""

import json
import math
import platform
import time
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from acquisition import (TAPS_COLUMNS, InputError, Protocol, atomic_path, atomic_write,
                         package_version)

from .config import SimConfig, as_recorded, config_diff
from .measure import contact_forces, measure
from .state import State
from .tap import deposit, run_tap, warm_up

__all__ = ["TAPS_COLUMNS", "check_continuation", "saved_meta", "simulate", "taps_csv"]

EXTRA_COLUMNS = ("steps", "volume", "height", "n_wall_contacts", "floor_fy", "left_fx",
                 "left_fy", "right_fx", "right_fy", "max_speed")


def taps_csv(rows):
    """The text of a run's ``taps.csv``, the bytes the bitwise tests compare.

    One row per tap: DESIGN's columns, then `EXTRA_COLUMNS`; ``\\n`` line ends.

    Parameters
    ----------
    rows : list of dict
        One per tap, keyed by column name.

    Returns
    -------
    str
    """
    frame = pd.DataFrame(rows, columns=list(TAPS_COLUMNS + EXTRA_COLUMNS))
    return frame.to_csv(index=False, lineterminator="\n")


def _snapshot(path, state, cfg):
    # Disks in the order deposit drew them, so that disk k is the same disk in every
    # snapshot of a run although the state renumbers them (`State.tag`).
    c = contact_forces(state, cfg)
    o = state.in_creation_order
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(
            fh, x=o(state.x), y=o(state.y), d=o(state.d), box_y=np.float64(0.0),
            width=cfg.system.width, vx=o(state.vx), vy=o(state.vy), w=o(state.w),
            contact_i=state.tag[c["i"]], contact_j=state.tag[c["j"]], contact_fx=c["fx"],
            contact_fy=c["fy"], wall_fx=o(c["wall_fx"]), wall_fy=o(c["wall_fy"]))


def check_continuation(run_json, saved, config):
    """Refuse to resume a run whose ``saved`` config the given ``config`` does not continue.

    Equal configs resume; so does a longer protocol that starts with every tap
    of the saved one (the run's taps so far are its first taps), which is how a
    finished run is given more taps. A saved config is read `as_recorded`.

    Parameters
    ----------
    run_json : path-like
        The record the saved config comes from, named in the error.
    saved : dict
        The saved ``SimConfig.to_dict()``.
    config : dict
        The config of the run to continue it with, as ``SimConfig.to_dict()``.

    Raises
    ------
    acquisition.InputError
        Naming the first key that differs, or the protocol that does not
        start with the saved one.
    """
    config = json.loads(json.dumps(config))
    saved = as_recorded(saved)
    if saved == config:
        return
    if isinstance(saved, dict) and "protocol" in saved:
        rest = {k: v for k, v in saved.items() if k != "protocol"}
        if rest == {k: v for k, v in config.items() if k != "protocol"}:
            old = Protocol.from_list(saved["protocol"]["segments"], run_json, "config.protocol")
            new = Protocol.from_list(config["protocol"]["segments"])
            if new.extends(old):
                return
            raise InputError(run_json, "config.protocol",
                             f"a protocol that starts with this run's {old.n_taps} taps "
                             f"({old.to_list()}) to continue it, got {new.to_list()}")
    if not isinstance(saved, dict):
        raise InputError(run_json, "config", "the run in this folder has no config that can be "
                                             "read; use another folder")
    key, old, new = config_diff(saved, config)
    raise InputError(run_json, f"config.{key}",
                     f"the run in this folder has a different config: {old!r} there, {new!r} "
                     "now; resume it with its own config (leave out --config and the flag "
                     "that sets this) or use another folder")


def saved_meta(out_dir):
    """The ``run.json`` record of the run in ``out_dir``, or None when it holds no run.

    The checkpoint carries its own copy of ``run.json``: a kill between writing
    the two must not make them disagree, so that copy is the one read. Without
    a checkpoint (killed before the first one, or one written before
    checkpoints held it) ``run.json`` tells what the run is.

    Raises
    ------
    acquisition.InputError
        Either file is there but cannot be read.
    """
    out = Path(out_dir)
    ckpt, run_json = out / "checkpoint.npz", out / "run.json"
    try:
        if ckpt.exists():
            with np.load(ckpt, allow_pickle=False) as data:
                if "meta" in data.files:
                    return json.loads(str(data["meta"]))
        if run_json.exists():
            return json.loads(run_json.read_text())
    except (OSError, ValueError, zipfile.BadZipFile) as err:
        raise InputError(out, None, f"holds a run whose checkpoint.npz or run.json cannot be "
                                    f"read ({err}); use another output folder") from None
    return {} if ckpt.exists() else None


def simulate(cfg, out_dir, resume=False, progress=True):
    """Run a simulation: deposit, then every tap of ``cfg.protocol``, writing ``out_dir``.

    Parameters
    ----------
    cfg : SimConfig
        The run.
    out_dir : path-like
        Output folder; created if missing. It must not hold another run
        unless ``resume``.
    resume : bool
        Continue the run in ``out_dir`` from its checkpoint. Its config must
        equal ``cfg``, or differ only by a protocol that ``cfg.protocol``
        extends (`acquisition.Protocol.extends`): a finished run then goes on
        with the new taps and ends as if it had been started with ``cfg``.
        A finished run of ``cfg`` itself is left as it is.
    progress : bool
        Show a progress bar (taps done, simulated time of the current tap).

    Returns
    -------
    pandas.DataFrame
        The ``taps.csv`` table.

    Raises
    ------
    acquisition.InputError
        ``out_dir`` holds another run, or a run with a different config.
    sim.BlowUpError
        The integration broke down; the last checkpoint is kept.
    """
    if not isinstance(cfg, SimConfig):
        raise TypeError(f"cfg must be a SimConfig, got {type(cfg).__name__}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt, run_json, taps_path = out / "checkpoint.npz", out / "run.json", out / "taps.csv"
    config = cfg.to_dict()
    segments, gammas, nus = cfg.protocol.schedule()
    n_taps = cfg.protocol.n_taps
    meta = {"config": config, "seed": cfg.seed, "version": package_version(), "steps_total": 0,
            "wall_seconds": 0.0, "taps_done": 0, "n_taps": n_taps, "status": "running",
            "deposition": None, "platform": platform.platform(), "python": platform.python_version()}
    rows = []
    state = None
    if ckpt.exists() or run_json.exists():
        if not resume:
            raise InputError(out, None, "already holds a run: pass --resume to continue it, "
                                        "or choose another output folder")
        state, extra = State.load(ckpt) if ckpt.exists() else (None, {})
        saved = saved_meta(out)
        check_continuation(run_json, saved.get("config"), config)
        if state is not None:
            rows = json.loads(str(extra["rows"]))
            meta.update({k: saved[k] for k in ("steps_total", "wall_seconds", "deposition")})
            meta["taps_done"] = len(rows)
    snap_dir = out / "snapshots"
    if cfg.output.snapshots != "none":
        snap_dir.mkdir(exist_ok=True)

    def checkpoint():
        meta["taps_done"] = len(rows)
        state.save(ckpt, rows=np.array(json.dumps(rows)), meta=np.array(json.dumps(meta)))
        atomic_write(taps_path, taps_csv(rows))
        atomic_write(run_json, json.dumps(meta, indent=2) + "\n")

    bar = tqdm(total=n_taps, initial=len(rows), unit="tap", disable=not progress,
               desc=out.name or "simulate", dynamic_ncols=True)
    dt = cfg.integration.dt
    warm_up()  # outside the run's wall time; a Ctrl-C while kernels load is held
    started = time.perf_counter()
    wall_before = meta["wall_seconds"]

    def tick(label):
        last = [0.0]

        def on_chunk(steps):
            # Redraw at most once a second: a log file should not get a line per chunk.
            now = time.monotonic()
            if now - last[0] >= 1.0:
                last[0] = now
                bar.set_postfix_str(f"{label} t={steps * dt:.1f}", refresh=True)
        return on_chunk

    try:
        if state is None:
            state, result = deposit(cfg, on_chunk=tick("deposit"))
            meta["deposition"] = {"steps": result.steps, "settled": result.settled,
                                  "time": result.settle_time}
            meta["steps_total"] += result.steps
            meta["wall_seconds"] = wall_before + time.perf_counter() - started
            if cfg.output.snapshots != "none":
                _snapshot(snap_dir / "tap_000000.npz", state, cfg)
            checkpoint()
        for k in range(len(rows), n_taps):
            tap = k + 1
            gamma, nu = float(gammas[k]), float(nus[k])
            result = run_tap(state, cfg, gamma, nu, on_chunk=tick(f"tap {tap}"), label=f"tap {tap}")
            m = measure(state, cfg)
            row = {"tap": tap, "segment": int(segments[k]), "gamma": gamma, "nu": nu,
                   "settle_time": result.settle_time, "settled": bool(result.settled),
                   "steps": result.steps, **m}
            rows.append([row[c] for c in TAPS_COLUMNS + EXTRA_COLUMNS])
            meta["steps_total"] += result.steps
            meta["wall_seconds"] = wall_before + time.perf_counter() - started
            if cfg.output.wants(tap, n_taps):
                _snapshot(snap_dir / f"tap_{tap:06d}.npz", state, cfg)
            checkpoint()
            bar.update(1)
            bar.set_postfix_str(f"phi={m['phi']:.4f}", refresh=False)
    finally:
        bar.close()
    meta["status"] = "finished"
    meta["wall_seconds"] = wall_before + time.perf_counter() - started
    steps = meta["steps_total"]
    meta["particle_steps_per_second"] = (cfg.system.n_particles * steps / meta["wall_seconds"]
                                         if meta["wall_seconds"] > 0 else math.nan)
    atomic_write(run_json, json.dumps(meta, indent=2) + "\n")
    return pd.read_csv(taps_path)
