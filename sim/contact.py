"""The contact law of the paper (Eqs. 1-5), for disk-disk and disk-wall contacts.

For a contact with overlap ``xi = d_ij - |r_ij|``, normal relative velocity
``v_n`` and tangential relative velocity ``v_t`` (paper Eq. 5):

- normal force ``F_n = k_n xi - gamma_n v_n`` (Eq. 1; not clipped, so it turns
  slightly attractive as a damped contact opens, as the closed-form
  restitution of the linear spring-dashpot assumes);
- shear displacement ``zeta = integral of v_t`` since the contact formed (Eq. 4);
- trial force ``F_s = -k_s zeta - gamma_s v_t`` (Eq. 3);
- tangential force ``F_t = -min(mu |F_n|, |F_s|) sign(zeta)`` (Eq. 2, literal:
  zeta keeps growing while the contact slides).

``tangential = "truncated"`` replaces Eq. 2 by the Cundall-Strack rule LAMMPS
uses (``pair gran/hooke/history``): ``F_t = F_s`` capped at ``mu |F_n|`` in
magnitude, and zeta rescaled so that the capped force is elastic-consistent,
``zeta = -(F_t + gamma_s v_t) / k_s``. It is there to compare with other codes;
the paper's law is the default.

A wall is a disk of infinite radius: the same function serves walls, with the
wall's velocity in ``v_n`` and ``v_t`` and no wall rotation.
"""

import math

from numba import njit

__all__ = ["TANGENTIAL_MODELS", "contact_force"]

TANGENTIAL_MODELS = {"paper": 0, "truncated": 1}
"""Names of the tangential models and the integer the kernels take."""


@njit(cache=True, inline="always")
def contact_force(xi, v_n, v_t, zeta, dt, law):
    """Normal and tangential force of one contact, and its updated shear history.

    Parameters
    ----------
    xi : float
        Overlap ``d_ij - |r_ij|`` (> 0 in contact), [d].
    v_n : float
        Normal relative velocity ``(v_i - v_j) . n``, n pointing from j to i,
        [sqrt(g d)]; negative when approaching.
    v_t : float
        Tangential relative velocity of the contact points (paper Eq. 5),
        [sqrt(g d)].
    zeta : float
        Shear displacement accumulated so far, [d].
    dt : float
        Time step over which ``v_t`` acts, [sqrt(d/g)]; 0 evaluates the force
        without advancing the history.
    law : sim._bundles.Law
        The constants: normal and tangential stiffness ``k_n, k_s`` [m g / d],
        normal and tangential damping ``gamma_n, gamma_s`` [m sqrt(g/d)],
        friction coefficient ``mu``, and ``truncated``, 0 for the paper's
        Eq. 2, 1 for the Cundall-Strack rule.

    Returns
    -------
    f_n : float
        Normal force on i along n, [m g]; positive is repulsive.
    f_t : float
        Tangential force on i along s, [m g].
    zeta : float
        Updated shear displacement, [d].
    """
    k_n, gamma_n, k_s, gamma_s, mu, truncated = law
    f_n = k_n * xi - gamma_n * v_n
    # Eq. 3 at the updated zeta, written so that f_s need not wait for zeta's update.
    f_s = -k_s * zeta - (gamma_s + k_s * dt) * v_t
    zeta = zeta + v_t * dt
    f_max = mu * abs(f_n)
    if truncated:
        if abs(f_s) > f_max:
            f_t = math.copysign(f_max, f_s)
            zeta = -(f_t + gamma_s * v_t) / k_s
        else:
            f_t = f_s
    else:
        # sign(zeta) without a branch, its sign being a coin toss from contact to contact;
        # selects of 1.0 and 0.0 give the same float as converting -1, 0, 1, and cost less.
        sign = (1.0 if zeta > 0.0 else 0.0) - (1.0 if zeta < 0.0 else 0.0)
        f_t = -min(f_max, abs(f_s)) * sign
    return f_n, f_t, zeta
