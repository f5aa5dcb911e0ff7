"""The sweep config: a base simulation and the tasks made from it.

A sweep TOML has two tables, ``[sweep]`` (the grid, the protocols, the seed)
and ``[base]`` (any key of a ``tapbed simulate`` config but ``seed`` and
``protocol``, which every task sets itself); see `sim.sweep`.
"""

import hashlib
import json
import re
from dataclasses import dataclass, field

import numpy as np

from acquisition import (
    InputError,
    Protocol,
    check_integer,
    check_number,
    describe,
    read_toml,
    require,
    unknown_keys,
)

from .config import SimConfig, config_diff, from_dict

__all__ = ["SweepConfig", "SweepProtocol", "Task", "config_diff", "growth_diff", "load_sweep",
           "sweep_from_dict", "task_seed"]

_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]*\Z")


def _need(ok, where, expected, value):
    if not ok:
        raise InputError(None, where, f"expected {expected}, got {describe(value)}")


def _taps_before(value, n_taps, where):
    # Equilibration must leave at least one measured tap.
    require(check_integer(value, lo=0, hi=n_taps - 1,
                          what=f"a number of taps (the protocol has {n_taps})"), None, where)


def _known(table, known, where):
    unknown = unknown_keys(table, known, where)
    if unknown:
        raise InputError(None, *unknown[0])


def _folder_digits(runs):
    # Digits of the replica in task folder names (r00, r01, ...; r000 from 101 runs).
    return max(2, len(str(runs - 1)))


def task_seed(sweep_seed, name):
    """The seed of one task: a function of the sweep seed and the task's name only.

    Parameters
    ----------
    sweep_seed : int
        The sweep's ``seed``.
    name : str
        The task's folder name, e.g. ``"g4.900_nu0.500_r00"``.

    Returns
    -------
    int
        A seed in ``[0, 2**32)``; no two tasks share a stream (`numpy.random.SeedSequence`
        of the sweep seed and a SHA-256 of the name), and the order in which
        tasks are scheduled never enters.
    """
    # SHA-256, not hash(): Python salts str hashes per process.
    digest = int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "little")
    return int(np.random.SeedSequence([sweep_seed, digest]).generate_state(1)[0])


@dataclass(frozen=True)
class SweepProtocol:
    """An explicit protocol run ``runs`` times, e.g. the paper's history protocol.

    Parameters
    ----------
    name : str
        Letters, digits, ``_`` and ``-``, starting with a letter; it names the
        task folders (``history_r00``) and fills the ``protocol`` column.
    protocol : acquisition.Protocol
        The taps (nu in sqrt(g/d)).
    runs : int
        Independent runs, >= 1.
    equilibration_taps : int
        The first taps, marked ``measured = False`` in ``sweep.csv`` (0: all measured).
    """

    name: str
    protocol: Protocol
    runs: int = 1
    equilibration_taps: int = 0

    def __post_init__(self):
        _need(isinstance(self.name, str) and bool(_NAME.match(self.name)), "name",
              "a name of letters, digits, '_' and '-' that starts with a letter", self.name)
        _need(isinstance(self.protocol, Protocol), "segments", "an acquisition.Protocol",
              self.protocol)
        require(check_integer(self.runs, lo=1), None, "runs")
        _taps_before(self.equilibration_taps, self.protocol.n_taps, "equilibration_taps")

    def to_dict(self):
        """The TOML/JSON form of one ``[[sweep.protocols]]`` entry."""
        return {"name": self.name, "segments": self.protocol.to_list(), "runs": self.runs,
                "equilibration_taps": self.equilibration_taps}


@dataclass(frozen=True)
class Task:
    """One simulation of a sweep: a grid point's replica or a protocol's replica.

    Parameters
    ----------
    name : str
        The task's folder name: ``g4.900_nu0.500_r00`` or ``history_r00``.
    replica : int
        Index of the independent run, from 0.
    seed : int
        The run's seed (`task_seed`).
    protocol : acquisition.Protocol
        The taps of the run.
    equilibration_taps : int
        Taps before the measured ones.
    gamma, nu : float or None
        The grid point [g], [sqrt(g/d)]; None for a protocol task.
    protocol_name : str or None
        The protocol's name; None for a grid task.
    """

    name: str
    replica: int
    seed: int
    protocol: Protocol
    equilibration_taps: int
    gamma: float = None
    nu: float = None
    protocol_name: str = None

    def __post_init__(self):
        _need(isinstance(self.name, str) and bool(_NAME.match(self.name.replace(".", "_"))),
              "task.name", "a folder name of letters, digits, '.', '_' and '-'", self.name)
        require(check_integer(self.replica, lo=0), None, "task.replica")
        require(check_integer(self.seed, lo=0), None, "task.seed")
        _need(isinstance(self.protocol, Protocol), "task.protocol", "an acquisition.Protocol",
              self.protocol)
        _taps_before(self.equilibration_taps, self.protocol.n_taps, "task.equilibration_taps")
        grid = self.gamma is not None and self.nu is not None
        _need(grid != (self.protocol_name is not None), "task",
              "either a grid point (gamma and nu) or a protocol_name",
              (self.gamma, self.nu, self.protocol_name))

    @property
    def key(self):
        """Sort key: grid tasks by (gamma, nu, replica), then protocols by (name, replica)."""
        if self.protocol_name is None:
            return (0, self.gamma, self.nu, "", self.replica)
        return (1, 0.0, 0.0, self.protocol_name, self.replica)

    def config(self, base):
        """The task's `SimConfig`: ``base`` with this task's seed and protocol."""
        return base.replace(seed=self.seed, protocol={"segments": self.protocol.to_list()})

    def to_dict(self):
        """The task's entry in ``sweep.json`` (without its status)."""
        return {"name": self.name, "replica": self.replica, "seed": self.seed,
                "gamma": self.gamma, "nu": self.nu, "protocol": self.protocol_name,
                "n_taps": self.protocol.n_taps, "equilibration_taps": self.equilibration_taps}


@dataclass(frozen=True)
class SweepConfig:
    """A sweep: the grid Gamma x nu x runs and/or explicit protocols, on one base config.

    Parameters
    ----------
    base : SimConfig
        Every task's config but its seed and protocol.
    gamma : tuple of float
        Grid values of Gamma, [g], each >= 0 (empty: no grid).
    nu : tuple of float
        Grid values of nu, [sqrt(g/d)], each > 0 (empty: no grid).
    runs : int
        Independent runs per grid point (and per protocol unless it says).
    equilibration_taps, measured_taps : int
        Taps per grid task: ``equilibration_taps`` (``measured = False``), then
        ``measured_taps``, all at the grid point's (Gamma, nu).
    seed : int
        The sweep seed every task's seed derives from (`task_seed`).
    protocols : tuple of SweepProtocol
        Explicit protocols.
    """

    base: SimConfig = field(default_factory=SimConfig)
    gamma: tuple = ()
    nu: tuple = ()
    runs: int = 1
    equilibration_taps: int = 0
    measured_taps: int = 1
    seed: int = 1
    protocols: tuple = ()

    def __post_init__(self):
        _need(isinstance(self.base, SimConfig), "base", "a SimConfig", self.base)
        for name, unit, lo_open in (("gamma", "[g]", False), ("nu", "[sqrt(g/d)]", True)):
            values = getattr(self, name)
            _need(isinstance(values, (list, tuple)), f"sweep.{name}", "a list of numbers", values)
            object.__setattr__(self, name, tuple(
                require(check_number(v, unit, lo=0, lo_open=lo_open), None, f"sweep.{name}[{k}]")
                for k, v in enumerate(values)))
            twice = sorted({v for v in getattr(self, name) if getattr(self, name).count(v) > 1})
            _need(not twice, f"sweep.{name}", "distinct values", twice)
        _need(bool(self.gamma) == bool(self.nu), "sweep.gamma" if not self.gamma else "sweep.nu",
              "both sweep.gamma and sweep.nu, or neither (a protocols-only sweep)",
              list(self.gamma or self.nu))
        require(check_integer(self.runs, lo=1), None, "sweep.runs")
        require(check_integer(self.equilibration_taps, lo=0), None, "sweep.equilibration_taps")
        require(check_integer(self.measured_taps, lo=1), None, "sweep.measured_taps")
        require(check_integer(self.seed, lo=0), None, "sweep.seed")
        object.__setattr__(self, "protocols", tuple(self.protocols))
        for k, p in enumerate(self.protocols):
            _need(isinstance(p, SweepProtocol), f"sweep.protocols[{k}]", "a SweepProtocol", p)
        names = [p.name for p in self.protocols]
        twice = sorted({n for n in names if names.count(n) > 1})
        _need(not twice, "sweep.protocols", "distinct protocol names", twice)
        _need(bool(self.gamma) or bool(self.protocols), "sweep",
              "a grid (gamma and nu) or at least one [[sweep.protocols]] entry", "no tasks")
        folders = [t.name for t in self.tasks()]
        twice = sorted({n for n in folders if folders.count(n) > 1})
        _need(not twice, "sweep", "task folder names that differ (gamma and nu name them "
                                  "with 3 decimals)", twice)

    def tasks(self):
        """Every task, sorted by `Task.key` (the order of ``sweep.csv``).

        Returns
        -------
        tuple of Task
        """
        out = []
        width = _folder_digits(self.runs)
        for g in self.gamma:
            for nu in self.nu:
                proto = Protocol.constant(g, nu, self.equilibration_taps + self.measured_taps)
                for r in range(self.runs):
                    name = f"g{g:.3f}_nu{nu:.3f}_r{r:0{width}d}"
                    out.append(Task(name, r, task_seed(self.seed, name), proto,
                                    self.equilibration_taps, gamma=g, nu=nu))
        for p in self.protocols:
            pw = _folder_digits(p.runs)
            for r in range(p.runs):
                name = f"{p.name}_r{r:0{pw}d}"
                out.append(Task(name, r, task_seed(self.seed, name), p.protocol,
                                p.equilibration_taps, protocol_name=p.name))
        return tuple(sorted(out, key=lambda t: t.key))

    def to_dict(self):
        """The resolved config as plain JSON data: ``{"sweep": {...}, "base": {...}}``.

        ``base`` is the full resolved simulation config (defaults filled in),
        without ``seed`` and ``protocol``; two sweeps are the same sweep when
        these dicts are equal.
        """
        base = self.base.to_dict()
        del base["seed"], base["protocol"]
        sweep = {"gamma": list(self.gamma), "nu": list(self.nu), "runs": self.runs,
                 "equilibration_taps": self.equilibration_taps,
                 "measured_taps": self.measured_taps, "seed": self.seed,
                 "protocols": [p.to_dict() for p in self.protocols]}
        return json.loads(json.dumps({"sweep": sweep, "base": base}))


_SWEEP_KEYS = ("gamma", "nu", "runs", "equilibration_taps", "measured_taps", "seed", "protocols")
_PROTOCOL_KEYS = ("name", "segments", "runs", "equilibration_taps")


def _protocol(k, entry, runs):
    where = f"sweep.protocols[{k}]"
    if not isinstance(entry, dict):
        raise InputError(None, where, f"expected a table {{name, segments, runs, "
                                      f"equilibration_taps}}, got {describe(entry)}")
    _known(entry, _PROTOCOL_KEYS, f"{where}.")
    for key in ("name", "segments"):
        if key not in entry:
            raise InputError(None, f"{where}.{key}", "missing; every protocol needs a name "
                                                     "and segments = [{gamma, nu, taps}, ...]")
    proto = Protocol.from_list(entry["segments"], field=f"{where}.segments")
    try:
        return SweepProtocol(entry["name"], proto, entry.get("runs", runs),
                             entry.get("equilibration_taps", 0))
    except InputError as err:
        raise InputError(None, f"{where}.{err.field}", err.expected) from None


def sweep_from_dict(data):
    """Build a `SweepConfig` from its nested-dict (TOML) form.

    Parameters
    ----------
    data : dict
        ``{"sweep": {...}, "base": {...}}`` (see `sim.sweep`).

    Raises
    ------
    acquisition.InputError
        Naming the first bad field, e.g. ``sweep.nu[1]`` or ``base.system.width``.
    """
    if not isinstance(data, dict):
        raise InputError(None, None, f"expected a table with [sweep] and [base], got "
                                     f"{describe(data)}")
    _known(data, ("sweep", "base"), "")
    sweep, base = data.get("sweep"), data.get("base", {})
    if not isinstance(sweep, dict):
        raise InputError(None, "sweep", "missing; expected a [sweep] table with gamma, nu, "
                                        "runs, equilibration_taps, measured_taps, seed")
    if not isinstance(base, dict):
        raise InputError(None, "base", f"expected a table [base], got {describe(base)}")
    _known(sweep, _SWEEP_KEYS, "sweep.")
    for key, why in (("seed", "every task's seed derives from sweep.seed"),
                     ("protocol", "the tasks' taps come from sweep.gamma/nu or "
                                  "[[sweep.protocols]]")):
        if key in base:
            raise InputError(None, f"base.{key}", f"not allowed in a sweep: {why}")
    base = dict(base)
    if "snapshots" not in base.get("output", {}):
        # A sweep keeps tables, not packings, unless the base asks for snapshots.
        base["output"] = {**base.get("output", {}), "snapshots": "none"}
    try:
        base_cfg = from_dict(base)
    except InputError as err:
        field_ = f"base.{err.field}" if err.field else "base"
        raise InputError(None, field_, err.expected) from None
    runs = sweep.get("runs", 1)
    protocols = sweep.get("protocols", [])
    if not isinstance(protocols, list):
        raise InputError(None, "sweep.protocols", "expected a list of [[sweep.protocols]] "
                                                  f"tables, got {describe(protocols)}")
    if "gamma" in sweep or "nu" in sweep:
        for key in ("equilibration_taps", "measured_taps"):
            if key not in sweep:
                raise InputError(None, f"sweep.{key}", "missing; a gamma x nu grid needs "
                                                       "equilibration_taps and measured_taps")
    # Checked before the protocols, which take it as their default.
    require(check_integer(runs, lo=1), None, "sweep.runs")
    specs = tuple(_protocol(k, p, runs) for k, p in enumerate(protocols))
    return SweepConfig(base=base_cfg, gamma=sweep.get("gamma", ()), nu=sweep.get("nu", ()),
                       runs=runs, equilibration_taps=sweep.get("equilibration_taps", 0),
                       measured_taps=sweep.get("measured_taps", 1), seed=sweep.get("seed", 1),
                       protocols=specs)


def load_sweep(path):
    """Read a sweep TOML file (see `sim.sweep`).

    Raises
    ------
    acquisition.InputError
        Naming the file and the field: ``sweep.toml: sweep.runs: expected ...``.
    """
    data = read_toml(path, "a sweep config (TOML with [sweep] and [base], DESIGN section 8)")
    try:
        return sweep_from_dict(data)
    except InputError as err:
        raise InputError(path, err.field, err.expected) from None


def growth_diff(old, new):
    """Why the sweep ``new`` is not ``old`` grown, or None when it is (or equals it).

    A sweep grows by more values in ``sweep.gamma`` or ``sweep.nu``, more
    ``runs``, more ``measured_taps``, more runs of a protocol, or new
    protocols: every finished task then is, or is the first taps of, a task of
    the grown sweep, so nothing is thrown away and nothing is mixed in. Any
    other change (the base config, the seed, the equilibration, a protocol's
    segments) makes another sweep.

    Parameters
    ----------
    old, new : dict
        `SweepConfig.to_dict` of the sweep in the folder and of the one given.

    Returns
    -------
    tuple (str, object, object, str) or None
        The key, its old and new values, and what a grown sweep needs there.
    """
    a, b = old["sweep"], new["sweep"]
    for key in ("gamma", "nu"):
        if not set(a[key]) <= set(b[key]):
            return (f"sweep.{key}", a[key], b[key],
                    f"every value of the old list ({sorted(set(a[key]) - set(b[key]))} missing)")
    for key in ("runs", "measured_taps"):
        if b[key] < a[key]:
            return f"sweep.{key}", a[key], b[key], f"at least {a[key]}"
    if _folder_digits(b["runs"]) != _folder_digits(a["runs"]):
        return ("sweep.runs", a["runs"], b["runs"],
                f"at most {10 ** _folder_digits(a['runs'])} runs: more would rename the "
                "task folders")
    protocols = {p["name"]: p for p in b["protocols"]}
    for p in a["protocols"]:
        q = protocols.get(p["name"])
        where = f"sweep.protocols.{p['name']}"
        if q is None:
            return where, p["name"], None, "the protocol kept"
        for key in ("segments", "equilibration_taps"):
            if q.get(key) != p[key]:
                return f"{where}.{key}", p[key], q.get(key), "the same value"
        if q["runs"] < p["runs"] or _folder_digits(q["runs"]) != _folder_digits(p["runs"]):
            return (f"{where}.runs", p["runs"], q["runs"],
                    f"from {p['runs']} to {10 ** _folder_digits(p['runs'])} runs")
    grown = {"sweep": {k: a[k] for k in ("equilibration_taps", "seed")}, "base": old["base"]}
    given = {"sweep": {k: b[k] for k in ("equilibration_taps", "seed")}, "base": new["base"]}
    diff = config_diff(grown, given)
    if diff:
        return (*diff, "the same value")
    return None
