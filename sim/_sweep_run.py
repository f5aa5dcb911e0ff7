"""Running a sweep: tasks on a process pool or a Dask cluster, and the files they join into.

``DIR/`` receives one run folder per task (`sim.simulate`'s files),
``sweep.csv`` (every finished task's taps, joined) and ``sweep.json`` (the
config, the tasks and how each went). Both are replaced atomically whenever a
task ends, so a sweep killed at any point leaves whole files behind.
"""

import contextlib
import json
import multiprocessing
import os
import signal
import time
import uuid
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from tqdm.auto import tqdm

from acquisition import InputError, atomic_write, package_version, watch_parent

from ._sweep_config import SweepConfig, growth_diff, load_sweep, sweep_from_dict
from ._sweep_task import read_run_json, run_task
from .config import as_recorded
from .tap import warm_up

try:
    import fcntl
except ImportError:  # not on Windows: there two sweeps in one folder go unnoticed
    fcntl = None

__all__ = ["SweepSummary", "run_sweep"]

POLL_SECONDS = 0.2
"""How often the driver looks for ended tasks, [s]: a small delay against a task's minutes."""

PROGRESS_SECONDS = 1.0
"""How often the driver reads the running tasks' ``run.json`` for the taps bar, [s]."""

DASK_CONNECT_SECONDS = 10
"""How long to try to reach a Dask scheduler before giving up, [s]."""


@dataclass(frozen=True)
class SweepSummary:
    """How a sweep ended.

    Attributes
    ----------
    out_dir : pathlib.Path
        The sweep folder.
    finished : tuple of str
        Names of the finished tasks (this session's and earlier ones).
    failed : tuple of (str, str)
        ``(task, error)`` of every task that failed.
    compute_seconds : float
        Compute time of all tasks over all sessions, [s].
    elapsed_seconds : float
        Wall-clock time of all sessions of the sweep, [s].
    """

    out_dir: Path
    finished: tuple
    failed: tuple
    compute_seconds: float
    elapsed_seconds: float


def _as_config(config):
    if isinstance(config, SweepConfig):
        return config
    if isinstance(config, dict):
        return sweep_from_dict(config)
    return load_sweep(config)


@contextlib.contextmanager
def _sweep_lock(out):
    if fcntl is None:
        yield
        return
    path = out / ".locks" / "sweep.lock"
    path.parent.mkdir(exist_ok=True)
    with open(path, "a") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(out, None, "another tapbed sweep is running in this folder; "
                                        "wait for it or stop it first") from None
        yield


def _previous(out, config):
    """The earlier ``sweep.json`` of ``out`` ({} for a new sweep); refuses another sweep."""
    path = out / "sweep.json"
    if not path.exists():
        strays = sorted(p.name for p in out.iterdir() if p.name != ".locks")
        if strays:
            raise InputError(out, None, f"holds files but no sweep.json ({', '.join(strays[:3])}"
                                        f"{', ...' if len(strays) > 3 else ''}); choose a new "
                                        "or empty output folder")
        return {}
    try:
        old = json.loads(path.read_text())
        old_config = {**old["config"], "base": as_recorded(old["config"]["base"])}
    except (json.JSONDecodeError, KeyError, TypeError):
        raise InputError(path, None, "not a sweep.json written by tapbed sweep; choose "
                                     "another output folder") from None
    diff = growth_diff(old_config, config)
    if diff:
        key, was, now, needs = diff
        raise InputError(path, key, f"this folder holds a sweep with {key} = {was!r}, the "
                                    f"config gives {now!r}; a sweep can only grow, which needs "
                                    f"{needs} here: use another output folder, or the config "
                                    "the sweep was started with")
    return old


def _table_lines(folder, task):
    """The task's ``taps.csv`` as (header, rows) with the sweep's leading columns.

    The rows are joined as text, not parsed and rewritten, so every number in
    ``sweep.csv`` is the exact text of the run's ``taps.csv``.
    """
    header, *rows = (folder / "taps.csv").read_text().splitlines()
    proto = "" if task.protocol_name is None else task.protocol_name
    out = []
    for line in rows:
        tap = int(line.split(",", 1)[0])
        out.append(f"{task.name},{task.replica},{proto},{tap > task.equilibration_taps},{line}")
    return header, out


class _Ledger:
    """The sweep's state in the driver: per-task status, the joined table, the two files."""

    def __init__(self, out, cfg, tasks, configs, old, backend):
        self.out, self.cfg, self.tasks, self.configs = out, cfg, tasks, configs
        self.by_name = {t.name: t for t in tasks}
        self.backend = backend
        self.started = time.perf_counter()
        self.elapsed_before = float(old.get("elapsed_seconds", 0.0))
        self.header = None
        self.lines = {}
        self.state = {}
        errors = {t["name"]: t.get("error") for t in old.get("tasks", [])}
        for task in tasks:
            meta = read_run_json(out / task.name)
            done = (meta.get("status") == "finished"
                    and as_recorded(meta.get("config")) == configs[task.name])
            self.state[task.name] = {
                "status": "finished" if done else "pending",
                "error": None if done else errors.get(task.name),
                "wall_seconds": float(meta.get("wall_seconds", 0.0)),
                "taps_done": int(meta.get("taps_done", 0))}
            if done:
                self._join(task)

    def _join(self, task):
        header, lines = _table_lines(self.out / task.name, task)
        if self.header is None:
            self.header = header
        elif header != self.header:
            self.state[task.name].update(status="failed", error="taps.csv has other columns "
                                                                "than the other tasks'")
            return
        self.lines[task.name] = lines

    def count(self, status):
        return sum(s["status"] == status for s in self.state.values())

    def record(self, result):
        task = self.by_name[result["name"]]
        self.state[task.name].update(status=result["status"], error=result["error"],
                                     wall_seconds=float(result["wall_seconds"]),
                                     taps_done=int(result["taps_done"]))
        if result["status"] == "finished":
            self._join(task)
            self.write_csv()
        self.write_json()

    def write_csv(self):
        if self.header is None:
            return
        proto = "protocol," if self.cfg.protocols else ""
        text = [f"run,replica,{proto}measured,{self.header}"]
        for task in self.tasks:
            for line in self.lines.get(task.name, ()):
                if not self.cfg.protocols:
                    # The empty protocol field of a grid row goes with the column.
                    run, replica, _, rest = line.split(",", 3)
                    line = f"{run},{replica},{rest}"
                text.append(line)
        atomic_write(self.out / "sweep.csv", "\n".join(text) + "\n")

    def compute_seconds(self):
        return sum(s["wall_seconds"] for s in self.state.values())

    def elapsed_seconds(self):
        return self.elapsed_before + time.perf_counter() - self.started

    def write_json(self):
        tasks = [{**t.to_dict(), **self.state[t.name]} for t in self.tasks]
        meta = {"config": self.cfg.to_dict(), "version": package_version(),
                "backend": self.backend,
                "n_tasks": len(tasks), "n_finished": self.count("finished"),
                "n_failed": self.count("failed"), "compute_seconds": self.compute_seconds(),
                "elapsed_seconds": self.elapsed_seconds(), "tasks": tasks}
        atomic_write(self.out / "sweep.json", json.dumps(meta, indent=2) + "\n")

    def summary(self):
        return SweepSummary(
            out_dir=self.out,
            finished=tuple(t.name for t in self.tasks
                           if self.state[t.name]["status"] == "finished"),
            failed=tuple((t.name, self.state[t.name]["error"]) for t in self.tasks
                         if self.state[t.name]["status"] == "failed"),
            compute_seconds=self.compute_seconds(), elapsed_seconds=self.elapsed_seconds())


def _ignore_sigint(driver_pid):
    # Ctrl-C is the driver's to handle: it stops the workers itself. A
    # driver killed outright cannot: then each worker ends by itself.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_parent(driver_pid)


@contextlib.contextmanager
def _pool(workers):
    # spawn, not fork: the driver has threads (tqdm's monitor), and forking a
    # threaded process can deadlock the child.
    ex = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                             initializer=_ignore_sigint, initargs=(os.getpid(),))
    try:
        yield (lambda spec: ex.submit(run_task, spec)), workers
    except BaseException:
        # Stop the running tasks now (each keeps its last checkpoint) instead of
        # waiting for them; kill_workers() does this publicly only from Python
        # 3.14, and shutdown() forgets the processes, so they are taken first.
        procs = list((getattr(ex, "_processes", None) or {}).values())
        for proc in procs:
            proc.kill()
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)


@contextlib.contextmanager
def _dask(address):
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler", None, "a Dask scheduler needs the dask extra: "
                                              "pip install 'tapbed[dask]'") from None
    try:
        client = Client(address, timeout=DASK_CONNECT_SECONDS, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise InputError("--scheduler", None, f"cannot reach a Dask scheduler at {address!r} "
                                              f"({type(err).__name__}: {err})") from None
    futures = []

    def submit(spec):
        # A readable key shows the task on the dashboard; the suffix keeps a
        # resubmission from reusing an earlier result.
        fut = client.submit(run_task, spec, pure=False,
                            key=f"tapbed-sweep-{spec['name']}-{uuid.uuid4().hex[:8]}")
        futures.append(fut)
        return fut

    try:
        yield submit, max(1, sum(client.nthreads().values()))
    except BaseException:
        client.cancel(futures)
        raise
    finally:
        client.close()


def _refresh(bar, ledger, outstanding, shown):
    """Move the taps bar to what the run folders say now."""
    for name in outstanding.values():
        done = int(read_run_json(ledger.out / name).get("taps_done", 0))
        if done > shown.get(name, 0):
            bar.update(done - shown[name])
            shown[name] = done


def run_sweep(config, out_dir, workers=None, scheduler=None, progress=True, device="cpu"):
    """Run a sweep into ``out_dir``, resuming whatever an earlier run of it left.

    Parameters
    ----------
    config : path-like, dict or SweepConfig
        The sweep TOML file, its dict form, or the config itself.
    out_dir : path-like
        The sweep folder; created if missing. If it exists it must hold this
        same sweep (finished tasks are skipped, unfinished ones resume from
        their checkpoints), a sweep that ``config`` grows (`growth_diff`: new
        tasks run, tasks given more measured taps continue from their
        checkpoints), or be empty.
    workers : int, optional
        Processes of the local pool (default: `os.cpu_count`).
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``) to run the
        tasks on instead of a local pool. Its workers must see ``out_dir`` at
        the same path (a shared file system).
    progress : bool
        Show a bar: taps done, taps per second, ETA; tasks done / running / left.
    device : {"cpu", "gpu"}
        ``"gpu"`` runs the tasks as replicas of the batched engine on one GPU
        (`sim.replicas`; Warp's CPU device, with a notice, where there is none)
        instead of a pool or a cluster.

    Returns
    -------
    SweepSummary

    Raises
    ------
    acquisition.InputError
        A bad config; ``out_dir`` holding another sweep (naming the first key
        that differs) or other files; both or bad ``workers``/``scheduler``;
        an unreachable scheduler or a missing dask extra. Failed tasks do not
        raise: they are in the summary and ``sweep.json``.
    """
    cfg = _as_config(config)
    if workers is not None and scheduler is not None:
        raise InputError("--workers/--scheduler", None, "give one of them: a local pool of "
                                                        "workers or a Dask scheduler")
    if device not in ("cpu", "gpu"):
        raise InputError("--device", None, f'expected "cpu" or "gpu", got {device!r}')
    if device == "gpu" and (workers is not None or scheduler is not None):
        raise InputError("--device gpu", None, "runs the tasks on one GPU: give no --workers "
                                               "or --scheduler with it")
    if scheduler is None and device == "cpu":
        if workers is None:
            workers = os.cpu_count() or 1
        if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
            raise InputError("--workers", None, f"expected an integer >= 1, got {workers!r}")
    tasks = cfg.tasks()
    # Through JSON, as run.json holds them, so the comparison is like for like.
    configs = {t.name: json.loads(json.dumps(t.config(cfg.base).to_dict())) for t in tasks}
    out = Path(out_dir)
    if device == "gpu":
        from .replicas.runs import replica_backend
        backend, label = replica_backend(cfg.base, tasks), "replicas of the batched engine"
    elif scheduler is not None:
        backend, label = _dask(scheduler), f"dask {scheduler}"
    else:
        warm_up()
        backend, label = _pool(workers), f"process pool of {workers} workers"
    # The backend first: an unreachable scheduler is refused before anything is written.
    with backend as (submit, slots):
        out.mkdir(parents=True, exist_ok=True)
        with _sweep_lock(out):
            ledger = _Ledger(out, cfg, tasks, configs, _previous(out, cfg.to_dict()), label)
            try:
                ledger.write_csv()
                todo = [t for t in tasks if ledger.state[t.name]["status"] != "finished"]
                if todo:
                    _drive(ledger, todo, submit, slots, progress)
                lost = [t for t in todo if _lost_worker(ledger.state[t.name])]
                if lost and scheduler is None and device == "cpu":
                    # A worker process died (a crash, an OOM kill) and took its pool down
                    # with every task in flight. Those resume from their checkpoints, once,
                    # in a fresh pool; a task that kills its worker again stays failed.
                    with _pool(workers) as (resubmit, slots):
                        _drive(ledger, lost, resubmit, slots, progress)
            finally:
                ledger.write_json()
    return ledger.summary()


def _lost_worker(state):
    # Only a broken pool, not the task's own error, earns the task another try.
    return state["status"] == "failed" and (state.get("error") or "").startswith(
        "BrokenProcessPool")


def _drive(ledger, todo, submit, slots, progress):
    total = sum(t.protocol.n_taps for t in ledger.tasks)
    shown = {name: s["taps_done"] for name, s in ledger.state.items()}
    bar = tqdm(total=total, initial=sum(shown.values()), unit="tap", desc="sweep",
               disable=not progress, dynamic_ncols=True)
    try:
        outstanding = {}
        for task in todo:
            ledger.state[task.name].update(status="running", error=None)
            outstanding[submit({"name": task.name, "folder": str(ledger.out / task.name),
                                "config": ledger.configs[task.name]})] = task.name
        ledger.write_json()
        last = 0.0
        while outstanding:
            ended = [f for f in outstanding if f.done()]
            for fut in ended:
                name = outstanding.pop(fut)
                try:
                    result = fut.result()
                except Exception as err:  # a lost worker or pool: the task failed
                    meta = read_run_json(ledger.out / name)
                    result = {"name": name, "status": "failed",
                              "error": f"{type(err).__name__}: {err}",
                              "wall_seconds": meta.get("wall_seconds", 0.0),
                              "taps_done": meta.get("taps_done", 0)}
                ledger.record(result)
                taps = ledger.by_name[name].protocol.n_taps
                if result["status"] == "finished":
                    bar.update(taps - shown[name])
                    shown[name] = taps
                else:
                    # Its remaining taps will not come: keep the ETA honest.
                    bar.total -= taps - shown[name]
            if time.perf_counter() - last > PROGRESS_SECONDS:
                _refresh(bar, ledger, outstanding, shown)
                last = time.perf_counter()
            bar.set_postfix_str(
                f"tasks {ledger.count('finished')} done, "
                f"{min(len(outstanding), slots)} running, "
                f"{len(outstanding) - min(len(outstanding), slots)} left"
                + (f", {ledger.count('failed')} failed" if ledger.count("failed") else ""),
                refresh=False)
            if not ended:
                time.sleep(POLL_SECONDS)
    finally:
        for name, s in ledger.state.items():
            if s["status"] == "running":
                s.update(status="pending",
                         taps_done=int(read_run_json(ledger.out / name).get("taps_done", 0)))
        bar.close()
