"""Closed forms the scenes are held against (units d, m, g; time sqrt(d/g))."""

import math

import numpy as np
from scipy.optimize import brentq

__all__ = ["bounce_with_gravity", "normal_force_variation", "restitution"]


def _oscillator(k_n, gamma_n, m_eff):
    beta = gamma_n / (2.0 * m_eff)
    omega_sq = k_n / m_eff - beta ** 2
    if omega_sq <= 0.0:
        raise ValueError(f"the contact is overdamped (gamma_n = {gamma_n:g} m sqrt(g/d) at "
                         f"k_n = {k_n:g} m g/d); no bounce to compare")
    return beta, math.sqrt(omega_sq)


def restitution(k_n, gamma_n, m_eff):
    """``e = exp(-beta pi / omega_d)`` of the linear spring-dashpot, no gravity.

    ``beta = gamma_n / (2 m_eff)``, ``omega_d = sqrt(k_n / m_eff - beta^2)``;
    the contact ends when the overlap returns to 0 (the force is not clipped).
    ``m_eff`` is ``m`` against a wall, ``m / 2`` for a pair of equal disks.
    """
    beta, omega = _oscillator(k_n, gamma_n, m_eff)
    return math.exp(-beta * math.pi / omega)


def bounce_with_gravity(k_n, gamma_n, m, v_in, g=1.0):
    """Outgoing speed of a disk hitting the floor at ``v_in`` [sqrt(g d)] under gravity.

    The overlap obeys ``m x'' = -k_n x - gamma_n x' + m g`` from ``x = 0``,
    ``x' = v_in`` until ``x`` returns to 0: the gravity-free closed form
    around the static overlap ``m g / k_n``. Returns ``(v_out, t_contact)``.
    """
    beta, omega = _oscillator(k_n, gamma_n, m)
    x_s = m * g / k_n
    a = -x_s
    b = (v_in + beta * a) / omega

    def x(t):
        return x_s + math.exp(-beta * t) * (a * math.cos(omega * t) + b * math.sin(omega * t))

    def v(t):
        c, s = math.cos(omega * t), math.sin(omega * t)
        return math.exp(-beta * t) * ((b * omega - beta * a) * c - (a * omega + beta * b) * s)

    # The overlap peaks near a quarter period and returns to 0 shortly after half a
    # period; scan for the first sign change after the peak, then refine.
    ts = np.linspace(0.5 * math.pi / omega, 2.0 * math.pi / omega, 4001)
    xs = np.array([x(t) for t in ts])
    k = int(np.argmax(xs < 0.0))
    if xs[k] >= 0.0:
        raise ValueError(f"a disk at {v_in:g} sqrt(g d) does not leave the floor")
    t_end = brentq(x, ts[k - 1], ts[k], xtol=1e-15)
    return -v(t_end), t_end


def normal_force_variation(k_n, gamma_n, m_eff, v_in):
    """``integral of |F_n| dt`` over a gravity-free collision, [m sqrt(g d)].

    The unclipped dashpot makes the normal force attractive near the end of
    the contact; the net impulse is ``m_eff (1 + e) v_in`` but the integral
    of its magnitude, which bounds a sliding contact's friction under the
    paper's Eq. 2 (``mu |F_n|``), is ``m_eff`` times the total variation of
    the relative normal velocity: ``v_in (1 - e) + 2 |v_min|``.
    """
    beta, omega = _oscillator(k_n, gamma_n, m_eff)
    e = restitution(k_n, gamma_n, m_eff)
    # v(t) = v_in e^{-beta t} (cos wt - beta/w sin wt) is most negative where the force is 0:
    # tan(w t) = 2 beta w / (beta^2 - w^2), in the second half of the contact.
    t_min = math.atan2(2.0 * beta * omega, beta ** 2 - omega ** 2) / omega
    v_min = v_in * math.exp(-beta * t_min) * (math.cos(omega * t_min)
                                              - beta / omega * math.sin(omega * t_min))
    return m_eff * (v_in * (1.0 - e) - 2.0 * v_min)

