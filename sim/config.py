"""Simulation configuration: frozen dataclasses, validated once, read from TOML.

Units are the paper's: lengths in the disk diameter ``d``, masses in the disk
mass ``m``, accelerations in ``g``; time in ``sqrt(d/g)``, velocity in
``sqrt(g d)``, force in ``m g``, stiffness in ``m g / d``, damping in
``m sqrt(g/d)``. Every default is the paper's unless its docstring says why not.
"""

import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from acquisition import InputError, Protocol

from .contact import TANGENTIAL_MODELS

__all__ = ["Deposition", "Equilibrium", "Integration", "Material", "Output", "SimConfig",
           "System", "load_config", "stable_dt"]


def _check(ok, section, name, expected, value):
    if not ok:
        where = f"{section}.{name}" if section else name
        raise InputError(None, where, f"expected {expected}, got {value!r}")


def _number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class System:
    """The disks and the box.

    Parameters
    ----------
    n_particles : int
        Number of disks (paper: 512).
    width : float
        Box width, [d] (paper: 13.39); the box is infinitely high.
    diameter : float
        Mean disk diameter, [d]; 1 by the choice of units.
    polydispersity : float
        Diameters drawn uniformly in ``diameter * (1 +- polydispersity)``
        (0, the paper's monodisperse disks, by default). Mass goes with the
        disk's area.
    """

    n_particles: int = 512
    width: float = 13.39
    diameter: float = 1.0
    polydispersity: float = 0.0

    def __post_init__(self):
        _check(isinstance(self.n_particles, int) and not isinstance(self.n_particles, bool)
               and self.n_particles >= 1, "system", "n_particles", "an integer >= 1",
               self.n_particles)
        _check(_number(self.diameter) and self.diameter > 0, "system", "diameter",
               "a diameter > 0 [d]", self.diameter)
        _check(_number(self.polydispersity) and 0 <= self.polydispersity < 0.5, "system",
               "polydispersity", "a relative spread in [0, 0.5)", self.polydispersity)
        d_max = self.diameter * (1 + self.polydispersity)
        _check(_number(self.width) and self.width > 2 * d_max, "system", "width",
               f"a box width > {2 * d_max:g} d (two of the largest disks side by side)",
               self.width)


@dataclass(frozen=True)
class Material:
    """The contact law of the paper (Eqs. 1-5; see `sim.contact`).

    Parameters
    ----------
    mu : float
        Friction coefficient (paper: 0.5).
    k_n : float
        Normal stiffness, [m g / d] (paper: 1e5).
    gamma_n : float
        Normal damping, [m sqrt(g/d)] (paper: 300).
    k_s_ratio : float
        Tangential stiffness as a fraction of k_n (paper: 2/7).
    gamma_s : float
        Tangential damping, [m sqrt(g/d)] (paper: 200).
    tangential : {"paper", "truncated"}
        The paper's Eq. 2 literally, or the Cundall-Strack cap of LAMMPS.
    """

    mu: float = 0.5
    k_n: float = 1.0e5
    gamma_n: float = 300.0
    k_s_ratio: float = 2.0 / 7.0
    gamma_s: float = 200.0
    tangential: str = "paper"

    def __post_init__(self):
        _check(_number(self.mu) and self.mu >= 0, "material", "mu", "a friction coefficient >= 0",
               self.mu)
        _check(_number(self.k_n) and self.k_n > 0, "material", "k_n", "a stiffness > 0 [m g/d]",
               self.k_n)
        _check(_number(self.gamma_n) and self.gamma_n >= 0, "material", "gamma_n",
               "a damping >= 0 [m sqrt(g/d)]", self.gamma_n)
        _check(_number(self.k_s_ratio) and self.k_s_ratio > 0, "material", "k_s_ratio",
               "a ratio k_s / k_n > 0", self.k_s_ratio)
        _check(_number(self.gamma_s) and self.gamma_s >= 0, "material", "gamma_s",
               "a damping >= 0 [m sqrt(g/d)]", self.gamma_s)
        _check(self.tangential in TANGENTIAL_MODELS, "material", "tangential",
               " or ".join(repr(k) for k in TANGENTIAL_MODELS), self.tangential)

    @property
    def k_s(self):
        """Tangential stiffness, [m g / d]."""
        return self.k_s_ratio * self.k_n

    def kernel_args(self):
        """``(k_n, gamma_n, k_s, gamma_s, mu, truncated)`` as the compiled kernels take them."""
        return (self.k_n, self.gamma_n, self.k_s, self.gamma_s, self.mu,
                TANGENTIAL_MODELS[self.tangential])


@dataclass(frozen=True)
class Integration:
    """Time stepping.

    Parameters
    ----------
    dt : float
        Time step, [sqrt(d/g)] (paper: 1e-4). It must not exceed `stable_dt`.
    skin : float
        Neighbour-list skin, [d]. 0.3 d: a resting bed never rebuilds, and a
        bed in flight rebuilds every few hundred steps.
    max_overlap : float
        An overlap beyond this fraction of ``d_ij`` stops the run as blown up.
        Under the paper's parameters the hardest impact (the floor meeting a
        resting bed at ``A 2 pi nu`` ~ 20 sqrt(g d) at Gamma 61.5) overlaps by
        ``v sqrt(m / k_n)`` ~ 0.06 d, so 0.25 d only trips on a broken state.
    """

    dt: float = 1.0e-4
    skin: float = 0.3
    max_overlap: float = 0.25

    def __post_init__(self):
        _check(_number(self.dt) and self.dt > 0, "integration", "dt", "a time step > 0 [sqrt(d/g)]",
               self.dt)
        _check(_number(self.skin) and self.skin > 0, "integration", "skin",
               "a skin length > 0 [d]", self.skin)
        _check(_number(self.max_overlap) and 0 < self.max_overlap < 1, "integration",
               "max_overlap", "a fraction of d in (0, 1)", self.max_overlap)


@dataclass(frozen=True)
class Equilibrium:
    """When a tap is over: the mechanical-equilibrium criterion.

    Parameters
    ----------
    hold_time : float
        The contact network must not change for this long, [sqrt(d/g)].
        0.1 sqrt(d/g) (1000 steps at the paper's dt) is 14 contact durations
        (``pi sqrt(m / 2 k_n)`` = 0.007): a contact still bouncing or
        rearranging breaks it, and a disk that is not supported falls 0.005 d,
        enough to open or close a contact. Longer holds mostly wait on the slow
        creep of contacts that have slid under the paper's untruncated
        tangential law (see `sim.contact`).
    speed_tol : float
        Every disk's speed must be below this, [sqrt(g d)]. At 1e-3 a disk
        moves less than 1e-3 d over the hold time: far below the 1e-3
        resolution of phi.
    max_settle_time : float
        Cap on the time after the pulse [sqrt(d/g)]; a tap that has not
        settled then is recorded ``settled = False``. 200 sqrt(d/g) is five
        times the flight of the strongest pulse of the paper (Gamma 61.5 at
        nu 0.5 lifts the bed ~ 200 d: ~ 40 sqrt(d/g) up and down).
    """

    hold_time: float = 0.1
    speed_tol: float = 1.0e-3
    max_settle_time: float = 200.0

    def __post_init__(self):
        _check(_number(self.hold_time) and self.hold_time >= 0, "equilibrium", "hold_time",
               "a time >= 0 [sqrt(d/g)]", self.hold_time)
        _check(_number(self.speed_tol) and self.speed_tol > 0, "equilibrium", "speed_tol",
               "a speed > 0 [sqrt(g d)]", self.speed_tol)
        _check(_number(self.max_settle_time) and self.max_settle_time > self.hold_time,
               "equilibrium", "max_settle_time", "a time > hold_time [sqrt(d/g)]",
               self.max_settle_time)


@dataclass(frozen=True)
class Deposition:
    """The initial state: disks dropped from a dilute random configuration.

    Parameters
    ----------
    spacing : float
        Disks start on a jittered grid of this pitch, [d] (all in the air,
        none touching).
    max_speed : float
        Each disk starts with a random velocity of at most this, [sqrt(g d)].
    """

    spacing: float = 1.5
    max_speed: float = 1.0

    def __post_init__(self):
        _check(_number(self.spacing) and self.spacing > 1.0, "deposition", "spacing",
               "a grid pitch > 1 d (no initial overlap)", self.spacing)
        _check(_number(self.max_speed) and self.max_speed >= 0, "deposition", "max_speed",
               "a speed >= 0 [sqrt(g d)]", self.max_speed)


@dataclass(frozen=True)
class Output:
    """What a run writes besides ``taps.csv``.

    Parameters
    ----------
    snapshots : "last", "all", "none" or int
        Snapshots after the last tap, every tap, none, or every k taps.
    """

    snapshots: object = "last"

    def __post_init__(self):
        s = self.snapshots
        ok = s in ("last", "all", "none") or (isinstance(s, int) and not isinstance(s, bool)
                                              and s >= 1)
        _check(ok, "output", "snapshots", '"last", "all", "none" or an integer k >= 1', s)

    def wants(self, tap, last_tap):
        """Whether tap ``tap`` (1-based) gets a snapshot."""
        s = self.snapshots
        if s == "all":
            return True
        if s == "last":
            return tap == last_tap
        if s == "none":
            return False
        return tap % s == 0 or tap == last_tap


def stable_dt(material, system):
    """Largest time step that resolves a collision, [sqrt(d/g)].

    A binary collision of the lightest disks (reduced mass ``m_min / 2``)
    lasts ``t_c = pi sqrt(m_min / (2 k_n))``; velocity Verlet needs well over
    ten steps per contact for the restitution to be right (the paper's 1e-4
    gives 70), so the bound is ``t_c / 20``.
    """
    m_min = (1.0 - system.polydispersity) ** 2  # mass goes with the disk's area
    return math.pi * math.sqrt(m_min / (2.0 * material.k_n)) / 20.0


@dataclass(frozen=True)
class SimConfig:
    """Everything a simulation run needs; ``SimConfig()`` is the paper's setup.

    Parameters
    ----------
    seed : int
        Seed of the initial configuration; the rest is deterministic.
    system, material, integration, equilibrium, deposition, output
        The sections (see each class).
    protocol : acquisition.Protocol
        The taps to apply after deposition (nu in sqrt(g/d)); by default 20
        taps at Gamma 4.9, nu 0.5.
    """

    seed: int = 1
    system: System = field(default_factory=System)
    material: Material = field(default_factory=Material)
    integration: Integration = field(default_factory=Integration)
    equilibrium: Equilibrium = field(default_factory=Equilibrium)
    deposition: Deposition = field(default_factory=Deposition)
    protocol: Protocol = field(default_factory=lambda: Protocol.constant(4.9, 0.5, 20))
    output: Output = field(default_factory=Output)

    def __post_init__(self):
        _check(isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0,
               "", "seed", "an integer >= 0", self.seed)
        limit = stable_dt(self.material, self.system)
        _check(self.integration.dt <= limit, "integration", "dt",
               f"a time step <= {limit:.3g} sqrt(d/g) (a collision must span 20 steps at "
               f"k_n = {self.material.k_n:g} m g/d)", self.integration.dt)

    def to_dict(self):
        """Plain nested dict, the TOML/JSON form (``load_config`` reads it back)."""
        out = {"seed": self.seed}
        for f in dataclasses.fields(self):
            if f.name in ("seed", "protocol"):
                continue
            out[f.name] = dataclasses.asdict(getattr(self, f.name))
        out["protocol"] = {"segments": self.protocol.to_list()}
        return out

    def replace(self, **sections):
        """A copy with some sections or keys replaced: ``replace(material={"mu": 0.2})``."""
        return from_dict(_merge(self.to_dict(), sections))


_SECTIONS = {"system": System, "material": Material, "integration": Integration,
             "equilibrium": Equilibrium, "deposition": Deposition, "output": Output}


def _merge(base, over):
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _unknown(key, known, where):
    hint = difflib.get_close_matches(key, known, n=1)
    tip = f" (did you mean {hint[0]!r}?)" if hint else ""
    raise InputError(None, f"{where}{key}", f"unknown key{tip}; known: {', '.join(sorted(known))}")


def _coerce(cls, section, values):
    # TOML has no int/float distinction a user thinks about: 1 means 1.0 for a float field.
    out = {}
    types = {f.name: f.type for f in dataclasses.fields(cls)}
    for key, value in values.items():
        if key not in types:
            _unknown(key, types, f"{section}.")
        if types[key] in (float, "float") and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        out[key] = value
    return out


def from_dict(data):
    """Build a `SimConfig` from the nested-dict (TOML) form; unknown keys are errors."""
    known = {"seed", "protocol", *_SECTIONS}
    for key in data:
        if key not in known:
            _unknown(key, known, "")
    kwargs = {}
    if "seed" in data:
        kwargs["seed"] = data["seed"]
    for name, cls in _SECTIONS.items():
        section = data.get(name, {})
        if not isinstance(section, dict):
            raise InputError(None, name, f"expected a table [{name}], got {section!r}")
        kwargs[name] = cls(**_coerce(cls, name, section))
    if "protocol" in data:
        proto = data["protocol"]
        if not isinstance(proto, dict) or set(proto) - {"segments"}:
            raise InputError(None, "protocol", "expected a table with only 'segments = [...]'")
        segments = proto.get("segments")
        if not isinstance(segments, list) or not segments:
            raise InputError(None, "protocol.segments",
                             "expected a list of {gamma, nu, taps} tables")
        try:
            kwargs["protocol"] = Protocol(tuple(
                {k: (float(v) if k != "taps" and isinstance(v, int) else v) for k, v in s.items()}
                for s in segments))
        except (TypeError, ValueError) as err:
            raise InputError(None, "protocol.segments", str(err)) from None
    return SimConfig(**kwargs)


def load_config(path, overrides=None):
    """Read a TOML config, apply ``overrides`` (same nested form), validate.

    Errors name the file: ``sim.toml: material.mu: expected ..., got ...``.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(path, None, "config file not found") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(path, None, f"malformed TOML: {err}") from None
    try:
        return from_dict(_merge(data, overrides or {}))
    except InputError as err:
        raise InputError(path, err.field, err.expected) from None
