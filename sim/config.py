"""Simulation configuration: frozen dataclasses, validated once, read from TOML.

Units are the paper's: lengths in the disk diameter ``d``, masses in the disk
mass ``m``, accelerations in ``g``; time in ``sqrt(d/g)``, velocity in
``sqrt(g d)``, force in ``m g``, stiffness in ``m g / d``, damping in
``m sqrt(g/d)``. Every default is the paper's unless its docstring says why not.
"""

import dataclasses
import math
from dataclasses import dataclass, field

from acquisition import (
    InputError,
    Protocol,
    check_choice,
    check_integer,
    check_number,
    describe,
    read_toml,
    require,
    unknown_keys,
)

from .contact import TANGENTIAL_MODELS
from ._neighbours import max_neighbours

__all__ = ["Deposition", "Equilibrium", "Integration", "Material", "Output", "SimConfig",
           "System", "as_recorded", "config_diff", "footprint", "from_dict", "load_config",
           "stable_dt"]


def _need(field_, checked):
    """Validate on construction: raise the checker's problem for ``field_`` (no file yet)."""
    require(checked, None, field_)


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
        _need("system.n_particles", check_integer(self.n_particles, lo=1))
        _need("system.diameter", check_number(self.diameter, "[d]", lo=0, lo_open=True,
                                              what="a diameter"))
        _need("system.polydispersity", check_number(self.polydispersity, lo=0, hi=0.5,
                                                    hi_open=True, what="a relative spread"))
        d_max = self.diameter * (1 + self.polydispersity)
        _need("system.width", check_number(
            self.width, "d (two of the largest disks side by side)", lo=2 * d_max,
            lo_open=True, what="a box width"))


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
        _need("material.mu", check_number(self.mu, lo=0, what="a friction coefficient"))
        _need("material.k_n", check_number(self.k_n, "[m g/d]", lo=0, lo_open=True,
                                           what="a stiffness"))
        _need("material.gamma_n", check_number(self.gamma_n, "[m sqrt(g/d)]", lo=0,
                                               what="a damping"))
        _need("material.k_s_ratio", check_number(self.k_s_ratio, lo=0, lo_open=True,
                                                 what="a ratio k_s / k_n"))
        _need("material.gamma_s", check_number(self.gamma_s, "[m sqrt(g/d)]", lo=0,
                                               what="a damping"))
        _need("material.tangential", check_choice(self.tangential, tuple(TANGENTIAL_MODELS)))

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
        _need("integration.dt", check_number(self.dt, "[sqrt(d/g)]", lo=0, lo_open=True,
                                             what="a time step"))
        _need("integration.skin", check_number(self.skin, "[d]", lo=0, lo_open=True,
                                               what="a skin length"))
        _need("integration.max_overlap", check_number(
            self.max_overlap, "of d", lo=0, lo_open=True, hi=1, hi_open=True, what="a fraction"))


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
    rattler_contacts : int
        Disks with fewer contacts than this (walls included) are rattlers:
        they are held to ``rattler_speed`` instead of ``speed_tol``; the
        contact network must hold all the same. 0 holds every disk to
        ``speed_tol``.
    rattler_speed : float
        The speed every rattler must be below, [sqrt(g d)] (at least
        ``speed_tol``).

    Notes
    -----
    Why the rattler rule is the default (2 contacts, 1e-2 sqrt(g d)). With
    the truncated law at Gamma 4.9 the taps that reached the cap under the
    plain rule (every disk below 1e-3) had a bed at rest for 30 sqrt(d/g)
    but one disk on the floor, under an arch, its one contact the floor,
    rolling without slipping at 1.7e-3 sqrt(g d): the contact law has no
    rolling resistance, so nothing stops it. Traced tap by tap (seed 21, 20
    taps, ``benchmarks/equilibrium_criterion.py bias``) and compared with the
    state at the tap's end:

    ==============  =====  =============  =================  ========
    criterion       held   max abs(dphi)  dTr Sigma [m g d]  median t
    ==============  =====  =============  =================  ========
    plain (1e-3)    14/20  0.00000        +0.4               19.2
    hold 1, 1e-4    9/20   0.00000        0.0                18.4
    KE/disk < 1e-8  17/20  0.00000        -0.3               18.3
    rattler rule    20/20  0.00001        -0.4               15.9
    hold 5, 1e-4    9/20   0.00000        0.0                24.9
    ==============  =====  =============  =================  ========

    (Tr Sigma is 12500-21800 m g d: the differences are below 0.1%. The
    last row is a second trace of the same seed with the tightest step; on
    its 9 taps that held, the plain rule's phi equals its phi to 5e-6, and
    there the plain rule held 17/20, the rattler rule 20/20, at medians of
    18.0 and 15.4 sqrt(d/g).)
    Wherever a criterion holds, phi has stopped moving to 1e-5; tightening
    changes only when the next tap starts. The rattler rule is the cheapest
    that holds on every tap. A threshold on the kinetic energy per disk is
    not used: one rolling disk blocks it at 128 disks and passes at 512.
    ``rattler_contacts = 0`` is the plain rule of runs made before the
    rattler rule existed (their ``run.json`` has no such field).
    """

    hold_time: float = 0.1
    speed_tol: float = 1.0e-3
    max_settle_time: float = 200.0
    rattler_contacts: int = 2
    rattler_speed: float = 1.0e-2

    def __post_init__(self):
        _need("equilibrium.hold_time", check_number(self.hold_time, "[sqrt(d/g)]", lo=0,
                                                    what="a time"))
        _need("equilibrium.speed_tol", check_number(self.speed_tol, "[sqrt(g d)]", lo=0,
                                                    lo_open=True, what="a speed"))
        _need("equilibrium.max_settle_time", check_number(
            self.max_settle_time, "[sqrt(d/g)] (longer than hold_time)", lo=self.hold_time,
            lo_open=True, what="a time"))
        _need("equilibrium.rattler_contacts", check_integer(
            self.rattler_contacts, lo=0, what="a number of contacts"))
        _need("equilibrium.rattler_speed", check_number(
            self.rattler_speed, "[sqrt(g d)] (at least speed_tol)", lo=self.speed_tol,
            what="a speed"))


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
        _need("deposition.spacing", check_number(self.spacing, "d (no initial overlap)", lo=1,
                                                 lo_open=True, what="a grid pitch"))
        _need("deposition.max_speed", check_number(self.max_speed, "[sqrt(g d)]", lo=0,
                                                   what="a speed"))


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
        if not (s in ("last", "all", "none") or check_integer(s, lo=1)[1] is None):
            raise InputError(None, "output.snapshots", f'expected "last", "all", "none" or an '
                                                       f'integer k >= 1, got {describe(s)}')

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


# Bytes a run holds per disk besides its neighbour-list rows: 12 float64 vectors
# of the state (positions, velocities, spin, forces, torque, size, mass, the
# rebuild reference), 2 derived (inverse mass and inertia), 3 int64 of scratch
# per rebuild, 3 wall contacts of history and flag, the force loop's wall forces
# (3 x 3 float64 and a flag), and the deposit's 12 float64 temporaries (slots,
# draws, velocities) alive while the state is built.
_BYTES_PER_DISK = 8 * (12 + 2 + 3 + 12) + 3 * (8 + 1) + 2 * 4 + (9 * 8 + 1)
# Per neighbour-list slot: index (int32), shear history (float64), contact
# flag (uint8), each twice (the copy a rebuild carries the history through).
_BYTES_PER_SLOT = 2 * (4 + 8 + 1)


def footprint(cfg):
    """What a run of ``cfg`` needs at the least, known before it starts.

    Parameters
    ----------
    cfg : SimConfig

    Returns
    -------
    memory : float
        Bytes the state of the run holds: the neighbour list's rows (one slot
        per disk that can be within reach, `sim._neighbours.max_neighbours`) and
        the per-disk arrays; the tables and snapshots add little to it.
    deposit_steps : float
        A lower bound on the deposit's time steps: the free fall of the top row
        of the dilute starting grid to the floor, ``sqrt(2 h) / dt``
        (the deposit then still settles, up to ``max_settle_time``).
    """
    s, dep = cfg.system, cfg.deposition
    d_min = s.diameter * (1.0 - s.polydispersity)
    d_max = s.diameter * (1.0 + s.polydispersity)
    slots = max_neighbours(d_min, d_max, cfg.integration.skin, cfg.integration.max_overlap)
    memory = float(s.n_particles) * (_BYTES_PER_DISK + _BYTES_PER_SLOT * slots)
    # The grid of the deposit (sim.tap.deposit): columns of pitch `spacing` across the box.
    cols = int((s.width - d_max) / dep.spacing) + 1
    height = (-(-s.n_particles // cols) + 1) * dep.spacing
    return memory, math.sqrt(2.0 * height) / cfg.integration.dt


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
        _need("seed", check_integer(self.seed, lo=0))
        limit = stable_dt(self.material, self.system)
        _need("integration.dt", check_number(
            self.integration.dt, f"sqrt(d/g) (a collision must span 20 steps at "
                                 f"k_n = {self.material.k_n:g} m g/d)",
            hi=limit, what="a time step"))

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


def _coerce(cls, section, values, source):
    # TOML has no int/float distinction a user thinks about: 1 means 1.0 for a float field.
    types = {f.name: f.type for f in dataclasses.fields(cls)}
    unknown = unknown_keys(values, list(types), f"{section}.")
    if unknown:
        raise InputError(source, *unknown[0])
    return {key: float(value) if types[key] in (float, "float") and isinstance(value, int)
            and not isinstance(value, bool) else value for key, value in values.items()}


def from_dict(data, source=None):
    """Build a `SimConfig` from the nested-dict (TOML) form; unknown keys are errors.

    Parameters
    ----------
    data : dict
        ``{"seed": ..., "system": {...}, ..., "protocol": {"segments": [...]}}``;
        missing tables and keys take the defaults.
    source : str or path-like, optional
        The file it came from, named in errors.

    Raises
    ------
    acquisition.InputError
        Naming the first unknown, missing or bad field (``material.mu``,
        ``protocol.segments[0].taps``).
    """
    known = ["seed", *_SECTIONS, "protocol"]
    unknown = unknown_keys(data, known)
    if unknown:
        raise InputError(source, *unknown[0])
    kwargs = {}
    if "seed" in data:
        kwargs["seed"] = data["seed"]
    try:
        for name, cls in _SECTIONS.items():
            section = data.get(name, {})
            if not isinstance(section, dict):
                raise InputError(source, name, f"expected a table [{name}], got "
                                               f"{describe(section)}")
            kwargs[name] = cls(**_coerce(cls, name, section, source))
        if "protocol" in data:
            proto = data["protocol"]
            if not isinstance(proto, dict):
                raise InputError(source, "protocol", "expected a table [protocol] with "
                                                     "segments = [{gamma, nu, taps}, ...]")
            unknown = unknown_keys(proto, ["segments"], "protocol.")
            if unknown:
                raise InputError(source, *unknown[0])
            kwargs["protocol"] = Protocol.from_list(proto.get("segments"), source,
                                                    "protocol.segments")
        return SimConfig(**kwargs)
    except InputError as err:
        if err.source is not None or source is None:
            raise
        raise InputError(source, err.field, err.expected) from None


def load_config(path, overrides=None):
    """Read a TOML config, apply ``overrides`` (same nested form), validate.

    Errors name the file: ``sim.toml: material.mu: expected ..., got ...``.
    """
    data = read_toml(path, "a simulation config (TOML, DESIGN section 8)")
    return from_dict(_merge(data, overrides or {}), source=path)


LEGACY_FIELDS = {"equilibrium": {"rattler_contacts": 0, "rattler_speed": 1.0e-2}}
"""Fields added to the config after runs were recorded without them, with the value
that gives the behaviour those runs had (the plain equilibrium rule)."""


def as_recorded(config):
    """A config dict from a run's or a sweep's record, completed with `LEGACY_FIELDS`.

    A run recorded before a field existed was made with the behaviour the
    field's legacy value gives, not with today's default: so it resumes, and
    is compared, as what it was.

    Parameters
    ----------
    config : dict or object
        ``SimConfig.to_dict()`` as a ``run.json`` holds it; anything else is
        returned as it is (the caller reports it).

    Returns
    -------
    dict or object
    """
    if not isinstance(config, dict):
        return config
    out = dict(config)
    for section, fields in LEGACY_FIELDS.items():
        if isinstance(out.get(section), dict):
            out[section] = {**fields, **out[section]}
    return out


def config_diff(old, new, prefix=""):
    """The dotted path of the first key where two nested dicts differ, or None.

    Parameters
    ----------
    old, new : dict
        E.g. two `SimConfig.to_dict` results.

    Returns
    -------
    tuple (str, object, object) or None
        The key (``"system.n_particles"``) and its old and new values
        (`None` where one side lacks the key).
    """
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        where = f"{prefix}{key}"
        if isinstance(a, dict) and isinstance(b, dict):
            inner = config_diff(a, b, f"{where}.")
            if inner:
                return inner
        elif a != b:
            return where, a, b
    return None
