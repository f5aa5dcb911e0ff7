"""Tap protocols, shared by experiments and simulations.

A protocol is a sequence of segments, each a number of identical half-sine
taps of peak acceleration ``gamma`` (``Gamma = A (2 pi nu)^2 / g``,
dimensionless) at frequency ``nu``. The same type describes what a rig did (nu
in Hz) and what a simulation does (nu in ``sqrt(g/d)``); `to_sim_nu` and
`to_lab_nu` convert between the two given the bead diameter. Gamma is the same
number in both (a ratio of accelerations); the amplitude ``A`` is in mm in the
lab and in ``d`` in a simulation (`to_sim_amplitude`, `to_lab_amplitude`).

In TOML a protocol is a list of tables, e.g. the paper's Fig. 4 history::

    [protocol]
    segments = [{gamma = 4.9, nu = 0.5, taps = 200},
                {gamma = 61.5, nu = 0.5, taps = 800},
                {gamma = 4.9, nu = 0.5, taps = 200}]
"""

import math
from dataclasses import dataclass

import numpy as np

from ._toml import check_number, read_toml, require, unknown_keys
from .errors import InputError

__all__ = ["Segment", "Protocol", "to_sim_nu", "to_lab_nu", "G_MM_PER_S2",
           "amplitude", "gamma_from_amplitude", "to_sim_amplitude", "to_lab_amplitude"]

G_MM_PER_S2 = 9806.65
"""Standard gravity in mm/s^2, the lab-unit g used for conversions."""


@dataclass(frozen=True)
class Segment:
    """``taps`` identical half-sine taps.

    Raises `InputError` naming the bad field (``"nu"``) on construction.

    Parameters
    ----------
    gamma : float
        Peak acceleration of the pulse in units of g, ``>= 0``.
    nu : float
        Pulse frequency, ``> 0`` (``sqrt(g/d)`` in a simulation, Hz in a lab);
        the pulse lasts ``1 / (2 nu)``.
    taps : int
        Number of taps, ``>= 1``.
    """

    gamma: float
    nu: float
    taps: int

    def __post_init__(self):
        gamma = require(check_number(self.gamma, "[g]", lo=0, what="a peak acceleration"),
                        None, "gamma")
        nu = require(check_number(self.nu, lo=0, lo_open=True, what="a frequency"), None, "nu")
        taps = require(check_number(self.taps, lo=1, what="a number of taps"), None, "taps")
        if taps != int(taps):
            raise InputError(None, "taps", f"expected a whole number of taps >= 1, got {taps:g}")
        object.__setattr__(self, "taps", int(taps))
        object.__setattr__(self, "gamma", gamma)
        object.__setattr__(self, "nu", nu)

    @property
    def amplitude(self):
        """Pulse amplitude ``A = Gamma g / (2 pi nu)^2``, in ``d`` when nu is in ``sqrt(g/d)``."""
        return self.gamma / (2.0 * math.pi * self.nu) ** 2


@dataclass(frozen=True)
class Protocol:
    """A sequence of tap segments.

    Parameters
    ----------
    segments : tuple of Segment
        At least one segment, applied in order.
    """

    segments: tuple

    def __post_init__(self):
        segs = tuple(s if isinstance(s, Segment) else Segment(**dict(s)) for s in self.segments)
        if not segs:
            raise ValueError("a protocol needs at least one segment")
        object.__setattr__(self, "segments", segs)

    @classmethod
    def constant(cls, gamma, nu, taps):
        """``taps`` taps at one ``(gamma, nu)``."""
        return cls((Segment(gamma, nu, taps),))

    @classmethod
    def paper_history(cls, nu=0.5):
        """The history protocol of the paper's Fig. 4: 200 taps at 4.9, 800 at 61.5, 200 at 4.9."""
        return cls((Segment(4.9, nu, 200), Segment(61.5, nu, 800), Segment(4.9, nu, 200)))

    @classmethod
    def ramp(cls, gamma_start, gamma_end, steps, taps_per_step, nu):
        """An annealing ramp: ``steps`` segments with gamma evenly spaced from start to end."""
        if int(steps) != steps or steps < 1:
            raise ValueError(f"ramp steps must be an integer >= 1, got {steps!r}")
        gammas = np.linspace(gamma_start, gamma_end, int(steps))
        return cls(tuple(Segment(float(g), nu, taps_per_step) for g in gammas))

    @property
    def n_taps(self):
        """Total number of taps."""
        return sum(s.taps for s in self.segments)

    def schedule(self):
        """Per-tap ``(segment, gamma, nu)`` arrays, tap k at index k - 1."""
        seg = np.repeat(np.arange(len(self.segments)), [s.taps for s in self.segments])
        gamma = np.array([self.segments[i].gamma for i in seg], dtype=float)
        nu = np.array([self.segments[i].nu for i in seg], dtype=float)
        return seg, gamma, nu

    def extends(self, other):
        """Whether this protocol starts with every tap of ``other``, segment for segment.

        A run of ``other`` can then be continued into a run of this protocol:
        its taps so far are exactly the first taps of this one.

        Parameters
        ----------
        other : Protocol

        Returns
        -------
        bool
            True also for equal protocols.
        """
        n = other.n_taps
        if n > self.n_taps:
            return False
        return all(np.array_equal(a[:n], b) for a, b in zip(self.schedule(), other.schedule()))

    def to_list(self):
        """Plain ``[{gamma, nu, taps}, ...]``, the TOML/JSON form."""
        return [{"gamma": s.gamma, "nu": s.nu, "taps": s.taps} for s in self.segments]

    @classmethod
    def from_list(cls, items, source=None, field="protocol.segments"):
        """A protocol from its TOML/JSON form ``[{gamma, nu, taps}, ...]``.

        Parameters
        ----------
        items : list of dict
            Each with keys ``gamma``, ``nu`` and ``taps`` (see `Segment`).
        source : str or path-like, optional
            The file the list came from, named in errors.
        field : str, optional
            The list's place in that file, named in errors.

        Raises
        ------
        InputError
            Naming ``field[k].key`` for the first missing, bad or unknown key.
        """
        if not isinstance(items, (list, tuple)) or not items:
            raise InputError(source, field, "expected a non-empty list of "
                                            "{gamma, nu, taps} tables")
        keys = ("gamma", "nu", "taps")
        segments = []
        for k, item in enumerate(items):
            where = f"{field}[{k}]"
            if not isinstance(item, dict):
                raise InputError(source, where, f"expected a table {{gamma, nu, taps}}, "
                                                f"got {item!r}")
            unknown = unknown_keys(item, keys, f"{where}.")
            if unknown:
                raise InputError(source, *unknown[0])
            for key in keys:
                if key not in item:
                    raise InputError(source, f"{where}.{key}", "missing; every segment "
                                                               "needs gamma, nu and taps")
            try:
                segments.append(Segment(**item))
            except InputError as err:
                raise InputError(source, f"{where}.{err.field}", err.expected) from None
        return cls(tuple(segments))

    @classmethod
    def from_toml(cls, path, table="protocol"):
        """Read ``[table] segments = [...]`` from a TOML file (see the module docstring).

        Raises
        ------
        InputError
            When the file is missing or not TOML, or the table or a segment is bad.
        """
        data = read_toml(path)
        section = data.get(table)
        if not isinstance(section, dict) or "segments" not in section:
            raise InputError(path, f"{table}.segments",
                             "missing; expected [protocol] segments = [{gamma, nu, taps}, ...]")
        return cls.from_list(section["segments"], source=path, field=f"{table}.segments")

    @classmethod
    def from_run_config(cls, config, taps, units="sim"):
        """The protocol of an experiment's run: ``taps`` taps at its commanded pulse.

        Parameters
        ----------
        config : RunConfig
            A run's ``run.toml`` (see `acquisition.read_run_config`).
        taps : int
            Number of taps, >= 1.
        units : {"sim", "lab"}
            ``"sim"``: nu in ``sqrt(g/d)`` with d the run's bead diameter, ready
            for a simulation of the experiment; ``"lab"``: nu in Hz.
        """
        if units not in ("sim", "lab"):
            raise ValueError(f"units must be 'sim' or 'lab', got {units!r}")
        lab = cls.constant(config.pulse.gamma, config.pulse.nu_hz, taps)
        return lab.to_sim(config.beads.diameter_mm) if units == "sim" else lab

    def to_sim(self, diameter_mm, g=G_MM_PER_S2):
        """This lab protocol (nu in Hz) in simulation units (nu in ``sqrt(g/d)``)."""
        return Protocol(tuple(Segment(s.gamma, float(to_sim_nu(s.nu, diameter_mm, g)), s.taps)
                              for s in self.segments))

    def to_lab(self, diameter_mm, g=G_MM_PER_S2):
        """This simulation protocol (nu in ``sqrt(g/d)``) in lab units (nu in Hz)."""
        return Protocol(tuple(Segment(s.gamma, float(to_lab_nu(s.nu, diameter_mm, g)), s.taps)
                              for s in self.segments))


def to_sim_nu(nu_hz, diameter_mm, g=G_MM_PER_S2):
    """Frequency in ``sqrt(g/d)`` from Hz: ``nu_sim = nu_hz * sqrt(d / g)``.

    Parameters
    ----------
    nu_hz : float or array_like
        Frequency in Hz.
    diameter_mm : float
        Bead diameter in mm.
    g : float, optional
        Gravity in mm/s^2.
    """
    return np.asarray(nu_hz) * math.sqrt(diameter_mm / g)


def to_lab_nu(nu_sim, diameter_mm, g=G_MM_PER_S2):
    """Frequency in Hz from ``sqrt(g/d)``: the inverse of `to_sim_nu`."""
    return np.asarray(nu_sim) / math.sqrt(diameter_mm / g)


def amplitude(gamma, nu, g=1.0):
    """Pulse amplitude ``A = Gamma g / (2 pi nu)^2``.

    Parameters
    ----------
    gamma : float or array_like
        Peak acceleration in units of g.
    nu : float or array_like
        Frequency: Hz in the lab (then pass ``g=G_MM_PER_S2`` for A in mm), or
        ``sqrt(g/d)`` in a simulation (``g=1``, A in d).
    g : float, optional
        Gravity in the length unit of A per the time unit of 1/nu, squared.
    """
    return np.asarray(gamma) * g / (2.0 * math.pi * np.asarray(nu)) ** 2


def gamma_from_amplitude(amplitude_, nu, g=1.0):
    """``Gamma = A (2 pi nu)^2 / g``, the inverse of `amplitude` (same units)."""
    return np.asarray(amplitude_) * (2.0 * math.pi * np.asarray(nu)) ** 2 / g


def to_sim_amplitude(amplitude_mm, diameter_mm):
    """Amplitude in ``d`` from mm: ``A / d``."""
    return np.asarray(amplitude_mm) / diameter_mm


def to_lab_amplitude(amplitude_d, diameter_mm):
    """Amplitude in mm from ``d``: the inverse of `to_sim_amplitude`."""
    return np.asarray(amplitude_d) * diameter_mm
