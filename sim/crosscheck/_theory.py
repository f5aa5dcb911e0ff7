"""Closed forms the scenes are held against (units d, m, g; time sqrt(d/g))."""

import math

import numpy as np
from scipy.optimize import brentq

__all__ = ["bounce_with_gravity", "janssen_floor_share", "janssen_wall_push",
           "normal_force_variation", "restitution", "restitution_band"]


def _oscillator(k_n, gamma_n, m_eff, dt=0.0):
    """Decay rate and frequency of the contact, ``(beta, omega)`` [sqrt(g/d)].

    With ``dt = 0`` those of the ODE ``m_eff x'' = -k_n x - gamma_n x'``;
    with ``dt > 0`` those of our integrator's step map inside a contact
    (`sim._verlet`: the half-step velocity ``w`` obeys ``w' = (1 - 2 beta
    dt) w - dt omega_0^2 x``, ``x' = x + dt w'``), whose eigenvalues
    ``exp((-beta' +- i omega') dt)`` have ``|z|^2 = 1 - 2 beta dt`` and
    ``cos(omega' dt) = (1 - beta dt - omega_0^2 dt^2 / 2) / |z|``. Inside a
    contact the discrete overlaps are exact samples of a damped oscillation
    with these ``beta' = beta (1 + beta dt + ...)`` and ``omega' = omega_d (1 +
    beta dt (omega_0^2 - 2 beta^2) / (2 omega_d^2) + ...)``: the damping seen at
    the lagging half-step velocity, a first-order error.
    """
    beta = gamma_n / (2.0 * m_eff)
    omega_sq = k_n / m_eff - beta ** 2
    if omega_sq <= 0.0:
        raise ValueError(f"the contact is overdamped (gamma_n = {gamma_n:g} m sqrt(g/d) at "
                         f"k_n = {k_n:g} m g/d); no bounce to compare")
    if dt == 0.0:
        return beta, math.sqrt(omega_sq)
    r_sq = 1.0 - 2.0 * beta * dt
    cos = (1.0 - beta * dt - 0.5 * k_n / m_eff * dt ** 2) / math.sqrt(max(r_sq, 1e-300))
    if r_sq <= 0.0 or abs(cos) >= 1.0:
        raise ValueError(f"dt = {dt:g} sqrt(d/g) does not resolve the contact")
    return -0.5 * math.log(r_sq) / dt, math.acos(cos) / dt


def restitution(k_n, gamma_n, m_eff, dt=0.0):
    """``e = exp(-beta pi / omega_d)`` of the linear spring-dashpot, no gravity.

    ``beta = gamma_n / (2 m_eff)``, ``omega_d = sqrt(k_n / m_eff - beta^2)``;
    the contact ends when the overlap returns to 0 (the force is not clipped).
    ``m_eff`` is ``m`` against a wall, ``m / 2`` for a pair of equal disks.
    With ``dt > 0`` [sqrt(d/g)], the same of our integrator's step map
    (``beta', omega'`` of `_oscillator`): ``e' = e (1 + beta dt ln(e)
    omega_0^2 / (2 omega_d^2) + O(dt^2))``, before the contact-end phases of
    `restitution_band`.
    """
    beta, omega = _oscillator(k_n, gamma_n, m_eff, dt)
    return math.exp(-beta * math.pi / omega)


def restitution_band(k_n, gamma_n, m_eff, dt):
    """Relative error band ``(lo, hi)`` of one collision's restitution in our integrator.

    Derivation (velocity Verlet, damping at the half-step velocity): inside
    the contact the overlaps are exact samples of the step map's damped
    oscillation (`_oscillator`), whose own restitution is ``e'``. The contact
    opens and closes between samples. Near a zero crossing that oscillation
    is ``x = s t + c t^2`` with curvature ``c = -beta' s`` (from its ODE at
    ``x = 0``); fitting it through the last free-flight sample and the first
    overlapping one, whose secant is the incoming velocity, gives a crossing
    slope ``s = u_in (1 + beta dt (2 phi - 1))`` for a crossing a fraction
    ``1 - phi`` into the step; the outgoing velocity is again a secant across
    the closing crossing, ``u_out = s_out (1 + beta dt (2 psi - 1))``. So
    ``e_dt = e' (1 + eps_in)(1 + eps_out)`` with each ``|eps| <= beta dt``
    (the dashpot's force jump ``gamma_n v`` at each end falls anywhere in a
    step), up to ``O((omega_0 dt)^2)`` from the cubic term of the crossing.

    Returns ``e' (1 -+ beta dt)^2 / e - 1``. Gravity shifts the crossings by
    the static overlap ``m g / k_n``, a relative ``g / (omega_0 v_in)`` of
    this band (1e-2 of it at the bounces here): left out.
    """
    beta = gamma_n / (2.0 * m_eff)
    ratio = restitution(k_n, gamma_n, m_eff, dt) / restitution(k_n, gamma_n, m_eff)
    return ratio * (1.0 - beta * dt) ** 2 - 1.0, ratio * (1.0 + beta * dt) ** 2 - 1.0


def bounce_with_gravity(k_n, gamma_n, m, v_in, g=1.0, dt=0.0):
    """Outgoing speed of a disk hitting the floor at ``v_in`` [sqrt(g d)] under gravity.

    The overlap obeys ``m x'' = -k_n x - gamma_n x' + m g`` from ``x = 0``,
    ``x' = v_in`` until ``x`` returns to 0: the gravity-free closed form
    around the static overlap ``m g / k_n``. With ``dt > 0`` [sqrt(d/g)], the
    same for the integrator's step map (`_oscillator`; its fixed point is the
    same static overlap). Returns ``(v_out, t_contact)``.
    """
    beta, omega = _oscillator(k_n, gamma_n, m, dt)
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


def normal_force_variation(k_n, gamma_n, m_eff, v_in, dt=0.0):
    """``integral of |F_n| dt`` over a gravity-free collision, [m sqrt(g d)].

    The unclipped dashpot makes the normal force attractive near the end of
    the contact; the net impulse is ``m_eff (1 + e) v_in`` but the integral
    of its magnitude, which bounds a sliding contact's friction under the
    paper's Eq. 2 (``mu |F_n|``), is ``m_eff`` times the total variation of
    the relative normal velocity: ``v_in (1 - e) + 2 |v_min|``. With ``dt >
    0`` [sqrt(d/g)], the same for the step map's oscillation (`_oscillator`).

    Returns ``(integral, m_eff |v_min|)``: the second is the part the
    contact's end phases scale (see `restitution_band`).
    """
    beta, omega = _oscillator(k_n, gamma_n, m_eff, dt)
    e = math.exp(-beta * math.pi / omega)
    # v(t) = v_in e^{-beta t} (cos wt - beta/w sin wt) is most negative where the force is 0:
    # tan(w t) = 2 beta w / (beta^2 - w^2), in the second half of the contact.
    t_min = math.atan2(2.0 * beta * omega, beta ** 2 - omega ** 2) / omega
    v_min = v_in * math.exp(-beta * t_min) * (math.cos(omega * t_min)
                                              - beta / omega * math.sin(omega * t_min))
    return m_eff * (v_in * (1.0 - e) - 2.0 * v_min), -m_eff * v_min


def janssen_floor_share(height, lam):
    """Janssen's floor load over the weight, ``(lambda / H) (1 - exp(-H / lambda))``.

    A 2D silo of width ``W`` filled to ``H`` [d]: a slice's balance
    ``W d sigma_v / dz = rho g W - 2 mu_w K sigma_v`` (wall friction fully
    mobilised at ``mu_w`` on both walls, wall normal stress ``K sigma_v``)
    gives ``sigma_v = rho g lambda (1 - exp(-z / lambda))`` with ``lambda =
    W / (2 mu_w K)`` [d]; the floor carries ``W sigma_v(H)`` of ``rho g W H``.
    """
    return lam / height * (1.0 - math.exp(-height / lam))


def janssen_wall_push(depth, lam, rho_g_w, mu_w):
    """Janssen's normal force of both walls above ``depth`` [d], [m g].

    ``2 integral of K sigma_v dz = (rho g W / mu_w) (z - lambda (1 -
    exp(-z / lambda)))``; ``rho_g_w`` is the weight per height, [m g / d].
    """
    z = np.asarray(depth, dtype=float)
    return rho_g_w / mu_w * (z - lam * (1.0 - np.exp(-z / lam)))

