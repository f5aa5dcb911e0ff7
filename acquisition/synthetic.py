"""Synthetic accelerometer traces with a known pulse, for tests, benchmarks and
virtual experiments.

A trace looks like what an accelerometer on a shaker-driven cell records: a
pre-trigger baseline with an offset, the half-sine pulse, the shaker's recoil
(a longer, weaker lobe of the opposite sign, starting as the pulse ends),
ringing of the table at its resonance decaying after the pulse, mains hum,
white noise, and optionally saturation of the sensor or recorder.
"""

import math

import numpy as np

from ._trace import from_g

__all__ = ["synthetic_trace"]


def synthetic_trace(gamma, nu_hz, seed, noise=0.02, *, rate_hz=10_000.0, pre_s=0.05,
                    duration_s=0.25, t0_s=None, offset_g=0.05, recoil=0.3,
                    recoil_stretch=2.0, ringing=0.1, ringing_hz=350.0, ringing_decay_s=0.01,
                    hum=0.02, hum_hz=50.0, saturation_g=None, units="g",
                    sensitivity_mv_per_g=None):
    """A seeded accelerometer trace of one half-sine tap.

    Parameters
    ----------
    gamma : float
        Peak acceleration of the pulse above the baseline [g], > 0.
    nu_hz : float
        Pulse frequency [Hz]; the pulse lasts ``1 / (2 nu_hz)``.
    seed : int or numpy.random.SeedSequence
        Seed of the noise and of the hum's phase.
    noise : float, optional
        Standard deviation of the white noise, as a fraction of ``gamma``.
    rate_hz : float, optional
        Sampling rate [Hz].
    pre_s : float, optional
        Pre-trigger time before the pulse [s] (used when ``t0_s`` is None).
    duration_s : float, optional
        Length of the trace [s].
    t0_s : float, optional
        Start of the pulse [s]; default ``pre_s``.
    offset_g : float, optional
        Baseline offset of the sensor [g].
    recoil : float, optional
        Peak of the recoil lobe as a fraction of ``gamma`` (drawn negative).
    recoil_stretch : float, optional
        Duration of the recoil lobe in pulse durations.
    ringing : float, optional
        Initial amplitude of the ringing as a fraction of ``gamma``.
    ringing_hz : float, optional
        Ringing frequency [Hz].
    ringing_decay_s : float, optional
        Decay time of the ringing [s].
    hum : float, optional
        Amplitude of the mains hum as a fraction of ``gamma``.
    hum_hz : float, optional
        Mains frequency [Hz] (50 or 60).
    saturation_g : float, optional
        Clip the trace at ``+-saturation_g`` [g], as a saturated sensor does.
    units : {"g", "m/s2", "V"}, optional
        Units of the returned samples.
    sensitivity_mv_per_g : float, optional
        Sensitivity [mV/g] for ``units="V"``.

    Returns
    -------
    t_s : (M,) ndarray of float
        Sample times [s], from 0.
    a : (M,) ndarray of float
        The samples in ``units``.
    """
    if not (gamma > 0 and nu_hz > 0 and rate_hz > 0 and duration_s > 0):
        raise ValueError(f"gamma, nu_hz, rate_hz and duration_s must be > 0, got "
                         f"{gamma!r}, {nu_hz!r}, {rate_hz!r}, {duration_s!r}")
    if noise < 0:
        raise ValueError(f"noise must be >= 0 (a fraction of gamma), got {noise!r}")
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(duration_s * rate_hz))) / rate_hz
    t0 = pre_s if t0_s is None else t0_s
    pulse_s = 0.5 / nu_hz
    t1 = t0 + pulse_s
    phase = (t - t0) / pulse_s
    a = np.where((phase >= 0) & (phase <= 1), np.sin(math.pi * np.clip(phase, 0, 1)), 0.0)
    after = t - t1
    rec_s = recoil_stretch * pulse_s
    a -= recoil * np.where((after >= 0) & (after <= rec_s),
                           np.sin(math.pi * np.clip(after / rec_s, 0, 1)), 0.0)
    a += ringing * np.where(after >= 0, np.exp(-np.maximum(after, 0) / ringing_decay_s)
                            * np.sin(2 * math.pi * ringing_hz * np.maximum(after, 0)), 0.0)
    a = gamma * a + offset_g
    a += gamma * hum * np.sin(2 * math.pi * hum_hz * t + rng.uniform(0, 2 * math.pi))
    a += gamma * noise * rng.standard_normal(t.size)
    if saturation_g is not None:
        a = np.clip(a, -saturation_g, saturation_g)
    return t, from_g(a, units, sensitivity_mv_per_g)
