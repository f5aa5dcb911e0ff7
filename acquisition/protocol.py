"""Tap protocols, shared by experiments and simulations.

A protocol is a sequence of segments, each a number of identical half-sine
taps of peak acceleration ``gamma`` (``Gamma = A (2 pi nu)^2 / g``,
dimensionless) at frequency ``nu``. The same type describes what a rig did (nu
in Hz) and what a simulation does (nu in ``sqrt(g/d)``); `to_sim_nu` and
`to_lab_nu` convert between the two given the bead diameter.
"""

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Segment", "Protocol", "to_sim_nu", "to_lab_nu", "G_MM_PER_S2"]

G_MM_PER_S2 = 9806.65
"""Standard gravity in mm/s^2, the lab-unit g used for conversions."""


@dataclass(frozen=True)
class Segment:
    """``taps`` identical half-sine taps.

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
        if not (math.isfinite(self.gamma) and self.gamma >= 0):
            raise ValueError(f"segment gamma must be a finite number >= 0, got {self.gamma!r}")
        if not (math.isfinite(self.nu) and self.nu > 0):
            raise ValueError(f"segment nu must be a finite frequency > 0, got {self.nu!r}")
        if int(self.taps) != self.taps or self.taps < 1:
            raise ValueError(f"segment taps must be an integer >= 1, got {self.taps!r}")
        object.__setattr__(self, "taps", int(self.taps))
        object.__setattr__(self, "gamma", float(self.gamma))
        object.__setattr__(self, "nu", float(self.nu))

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

    def to_list(self):
        """Plain ``[{gamma, nu, taps}, ...]``, the TOML/JSON form."""
        return [{"gamma": s.gamma, "nu": s.nu, "taps": s.taps} for s in self.segments]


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
