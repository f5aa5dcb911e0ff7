"""Run folders of the batched engine, and the sweep backend that feeds it tasks.

Each replica is one task of a sweep and leaves the folder `sim.simulate`
leaves: ``taps.csv`` (`sim.TAPS_COLUMNS`, then the same extras), ``run.json``
and ``checkpoint.npz`` (a `sim.State` with the rows and the metadata), written
atomically whenever the host reads the replica's ended taps back. A run
interrupted at any point resumes from its last checkpoint, on the device or
with the numba core, and `tapbed report` reads the folders as any other.
``run.json`` also names the engine (``"engine"``); its ``wall_seconds`` is the
replica's share of the device's time (the batch's wall time divided among the
replicas it held), so that a sweep's ``compute_seconds`` is the device's time.

Snapshots other than ``"none"`` (a sweep's default) are not written by this
engine, and are refused.
"""

import collections
import concurrent.futures
import contextlib
import math
import json
import platform
import threading
import time
from pathlib import Path

import numpy as np

from acquisition import InputError, atomic_write, package_version

from .. import TAPS_COLUMNS, State, measure
from .._sweep_task import task_lock
from ..config import from_dict
from ..tap import initial_state
from ..run import EXTRA_COLUMNS, check_continuation, taps_csv
from . import WARP_VERSION, resolve_device

__all__ = ["replica_backend"]

STEPS_PER_READ = {"cuda": 2000, "cpu": 500}
"""Steps between two reads of the ended taps, [steps]: a CUDA graph of 2000 steps runs
0.1-1 s on a GPU; 500 keeps the CPU device's batches near a tenth of a second."""

SLOTS = {"cuda": 4096, "cpu": 16}
"""Replicas held at once by default: thousands fill a GPU; the CPU device runs one core."""


def row_length(cfg):
    """A neighbour-row length that holds every seed's bed: `sim.State`'s bound for the
    smallest and largest diameters the system allows."""
    s = cfg.system
    d = np.array([s.diameter * (1.0 - s.polydispersity), s.diameter * (1.0 + s.polydispersity)])
    probe = State.new(np.array([1.0, 3.0]), np.array([5.0, 5.0]), d, d ** 2, s.width,
                      cfg.integration.skin, cfg.integration.max_overlap)
    return probe.nb_j.shape[1]


def _engine_part(config):
    # What every replica of one engine shares: all but the seed, the protocol and the output.
    return {k: v for k, v in config.items() if k not in ("seed", "protocol", "output")}


class _Run:
    """One task's run folder while its replica is on the device (the `sim.simulate` files)."""

    def __init__(self, spec, engine):
        from .engine import deposition_leg, tap_leg
        self.name, self.folder = spec["name"], Path(spec["folder"])
        cfg = self.cfg = from_dict(spec["config"])
        config = cfg.to_dict()
        if cfg.output.snapshots != "none":
            raise InputError(self.folder, "output.snapshots",
                             f'"none" with --device gpu, got {cfg.output.snapshots!r}')
        self._locks = contextlib.ExitStack()
        self._locks.enter_context(task_lock(self.folder))
        out = self.folder
        out.mkdir(parents=True, exist_ok=True)
        self.ckpt, self.run_json, self.taps_path = (out / "checkpoint.npz", out / "run.json",
                                                    out / "taps.csv")
        self.segments, self.gammas, self.nus = cfg.protocol.schedule()
        self.n_taps = cfg.protocol.n_taps
        self.meta = {"config": config, "seed": cfg.seed, "version": package_version(), "steps_total": 0,
                     "wall_seconds": 0.0, "taps_done": 0, "n_taps": self.n_taps,
                     "status": "running", "deposition": None, "platform": platform.platform(),
                     "python": platform.python_version(), "engine": engine}
        self.rows = []
        state = None
        if self.ckpt.exists() or self.run_json.exists():
            state, extra = State.load(self.ckpt) if self.ckpt.exists() else (None, {})
            if "meta" in extra:
                saved = json.loads(str(extra["meta"]))
            else:
                saved = json.loads(self.run_json.read_text()) if self.run_json.exists() else {}
            check_continuation(self.run_json, saved.get("config"), config)
            if state is not None:
                self.rows = json.loads(str(extra["rows"]))
                self.meta.update({k: saved[k] for k in ("steps_total", "wall_seconds",
                                                        "deposition")})
                self.meta["taps_done"] = len(self.rows)
        self.deposits = state is None
        if self.deposits:
            state = initial_state(cfg)
        self.state = state
        self.first_tap = len(self.rows) + (0 if self.deposits else 1)
        self.legs = ([deposition_leg(cfg, state.y)] if self.deposits else []) + [
            tap_leg(cfg, float(self.gammas[k]), float(self.nus[k]))
            for k in range(len(self.rows), self.n_taps)]

    def _label(self, leg):
        return "deposition" if self.deposits and leg == 0 else f"tap {self.first_tap + leg}"

    def record(self, ended, seconds):
        """Take the legs that ended, ``(leg, steps, settled, state)``, and ``seconds`` of device
        time; write the folder's files if any ended."""
        dt = self.cfg.integration.dt
        self.meta["wall_seconds"] += seconds
        for leg, steps, settled, state in ended:
            self.meta["steps_total"] += steps
            if self.deposits and leg == 0:
                self.meta["deposition"] = {"steps": steps, "settled": settled,
                                           "time": steps * dt}
                continue
            k = self.first_tap + leg - 1
            gamma, nu = float(self.gammas[k]), float(self.nus[k])
            t_pulse = 0.5 / nu if self.legs[leg].amp > 0 else 0.0
            row = {"tap": k + 1, "segment": int(self.segments[k]), "gamma": gamma, "nu": nu,
                   "settle_time": max(steps * dt - t_pulse, 0.0), "settled": settled,
                   "steps": steps, **measure(state, self.cfg)}
            self.rows.append([row[c] for c in TAPS_COLUMNS + EXTRA_COLUMNS])
        if ended:
            self.meta["taps_done"] = len(self.rows)
            ended[-1][3].save(self.ckpt, rows=np.array(json.dumps(self.rows)),
                              meta=np.array(json.dumps(self.meta)))
            atomic_write(self.taps_path, taps_csv(self.rows))
            atomic_write(self.run_json, json.dumps(self.meta, indent=2) + "\n")

    def _result(self, status, error):
        self._locks.close()
        return {"name": self.name, "status": status, "error": error,
                "wall_seconds": self.meta["wall_seconds"], "taps_done": len(self.rows)}

    def finish(self):
        """Mark the run finished, as `sim.simulate` does; the task's result."""
        meta = self.meta
        meta["status"] = "finished"
        steps, wall = meta["steps_total"], meta["wall_seconds"]
        meta["particle_steps_per_second"] = (self.cfg.system.n_particles * steps / wall
                                             if wall > 0 else math.nan)
        atomic_write(self.run_json, json.dumps(meta, indent=2) + "\n")
        return self._result("finished", None)

    def fail(self, what, leg, step, who):
        """The task's result for a replica that broke down; its last checkpoint is kept."""
        at = f", particle {who}" if who >= 0 else ""
        return self._result("failed", f"BlowUpError: {self._label(leg)}, step {step}{at}: "
                                      f"{what}; reduce dt or check the parameters")

    def release(self):
        """Let go of the folder's lock without finishing (the sweep was stopped)."""
        self._locks.close()


class _Backend:
    """Tasks submitted one by one, run as replicas on one device by a driver thread.

    A task fills a free slot at the next read of the results; a finished or
    failed replica frees its slot for the next task, so more tasks than slots
    run too.
    """

    def __init__(self, base, tasks, device, slots=None, steps=None):
        kind = "cuda" if device.startswith("cuda") else "cpu"
        self.base, self.device = base, device
        self.slots = max(1, min(len(tasks), slots or SLOTS[kind]))
        self.steps = steps or STEPS_PER_READ[kind]
        self.max_legs = max(t.protocol.n_taps for t in tasks) + 1
        self.shared = json.loads(json.dumps(_engine_part(base.to_dict())))
        self.engine = {"backend": "warp", "warp": WARP_VERSION, "device": device}
        self.queue = collections.deque()
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.thread = None

    def submit(self, spec):
        fut = concurrent.futures.Future()
        with self.lock:
            self.queue.append((spec, fut))
            if self.thread is None:
                self.thread = threading.Thread(target=self._drive, name="tapbed-replicas",
                                               daemon=True)
                self.thread.start()
        return fut

    def close(self):
        self.stop.set()
        if self.thread is not None:
            self.thread.join()

    def _take(self):
        with self.lock:
            return self.queue.popleft() if self.queue else None

    def _start(self, spec):
        """The task's `_Run`, or its result if it cannot or need not go on the device."""
        if _engine_part(spec["config"]) != self.shared:
            return {"name": spec["name"], "status": "failed", "taps_done": 0, "wall_seconds": 0.0,
                    "error": "InputError: the replicas of one device run share all but seed, "
                             "protocol and output"}
        try:
            run = _Run(spec, self.engine)
        except Exception as err:  # as for a pool's task: the task's result, not the sweep's
            return {"name": spec["name"], "status": "failed", "error": f"{type(err).__name__}: "
                    f"{err}", "taps_done": 0, "wall_seconds": 0.0}
        return run.finish() if not run.legs else run

    def _drive(self):
        from .engine import DONE, FAILED, Replicas
        resident = {}
        try:
            eng = Replicas(self.base, self.slots, self.max_legs, row_length(self.base),
                           self.device)
            while not self.stop.is_set():
                free = [s for s in range(self.slots) if s not in resident]
                while free:
                    item = self._take()
                    if item is None:
                        break
                    spec, fut = item
                    run = self._start(spec)
                    if isinstance(run, dict):
                        fut.set_result(run)
                        continue
                    slot = free.pop(0)
                    eng.load(slot, run.state, run.legs)
                    resident[slot] = (run, fut)
                if not resident:
                    time.sleep(0.05)
                    continue
                started = time.perf_counter()
                eng.advance(self.steps)
                ended = eng.collect()
                phases = eng.phases()
                share = (time.perf_counter() - started) / len(resident)
                for slot, (run, fut) in list(resident.items()):
                    run.record(ended.get(slot, []), share)
                    if phases[slot] == DONE:
                        fut.set_result(run.finish())
                    elif phases[slot] == FAILED:
                        fut.set_result(run.fail(*eng.error(slot)))
                        eng.free(slot)
                    else:
                        continue
                    del resident[slot]
        except BaseException as err:
            pending = [fut for _, fut in resident.values()]
            while (item := self._take()) is not None:
                pending.append(item[1])
            for fut in pending:
                if not fut.done():
                    fut.set_exception(err)
        finally:
            for run, _ in resident.values():
                run.release()


@contextlib.contextmanager
def replica_backend(base, tasks, slots=None, steps=None):
    """A sweep backend, ``(submit, slots)``, that runs its tasks as replicas on one device.

    Parameters
    ----------
    base : SimConfig
        The sweep's base config (what all replicas share).
    tasks : sequence of sim.sweep.Task
        The sweep's tasks (for the longest protocol and the number of slots).
    slots : int, optional
        Replicas held at once (default `SLOTS`, at most the number of tasks).
    steps : int, optional
        Steps between reads of the results (default `STEPS_PER_READ`).

    Raises
    ------
    acquisition.InputError
        Warp is not installed, or the base config asks for snapshots.
    """
    if base.output.snapshots != "none":
        raise InputError("--device gpu", "base.output.snapshots",
                         f'"none" (this engine writes no snapshots), got {base.output.snapshots!r}')
    backend = _Backend(base, tasks, resolve_device(), slots=slots, steps=steps)
    try:
        yield backend.submit, backend.slots
    finally:
        backend.close()
