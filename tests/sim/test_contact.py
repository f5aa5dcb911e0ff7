"""The contact law itself, term by term (paper Eqs. 1-5)."""

import pytest

from sim._bundles import Law
from sim.contact import TANGENTIAL_MODELS, contact_force

K_N, GAMMA_N, K_S, GAMMA_S, MU = 1.0e5, 300.0, 1.0e5 * 2 / 7, 200.0, 0.5
PAPER, TRUNC = TANGENTIAL_MODELS["paper"], TANGENTIAL_MODELS["truncated"]


def law(xi, v_n, v_t, zeta, dt=1e-4, model=PAPER):
    return contact_force(xi, v_n, v_t, zeta, dt, Law(K_N, GAMMA_N, K_S, GAMMA_S, MU, model))


def test_normal_force_is_spring_plus_dashpot_and_not_clipped():
    f_n, _, _ = law(1e-3, -0.5, 0.0, 0.0)
    assert f_n == pytest.approx(K_N * 1e-3 + GAMMA_N * 0.5)
    # Separating fast at small overlap: Eq. 1 gives an attractive force, kept as is.
    f_n, _, _ = law(1e-5, 1.0, 0.0, 0.0)
    assert f_n == pytest.approx(K_N * 1e-5 - GAMMA_N) and f_n < 0


def test_shear_history_integrates_tangential_velocity():
    _, _, zeta = law(1e-3, 0.0, 0.2, 1e-6, dt=1e-4)
    assert zeta == pytest.approx(1e-6 + 0.2 * 1e-4)
    _, _, zeta = law(1e-3, 0.0, 0.2, 1e-6, dt=0.0)
    assert zeta == 1e-6


def test_sticking_contact_is_a_damped_spring():
    zeta, v_t = 1e-6, 1e-4
    _, f_t, new = law(1e-3, 0.0, v_t, zeta)
    assert f_t == pytest.approx(-K_S * new - GAMMA_S * v_t)


def test_paper_law_caps_at_coulomb_and_keeps_zeta():
    xi = 1e-3
    zeta = 1.0  # far beyond mu F_n / k_s: sliding
    f_n, f_t, new = law(xi, 0.0, 0.0, zeta)
    assert f_t == pytest.approx(-MU * f_n)
    assert new == zeta  # Eq. 2 literally: zeta is not truncated


def test_paper_law_direction_follows_sign_of_zeta():
    # Damping dominates and opposes the spring: Eq. 2 still points against zeta.
    _, f_t, new = law(1e-3, 0.0, -1e-2, 1e-8, dt=0.0)
    assert new > 0 and f_t < 0
    assert f_t == pytest.approx(-abs(-K_S * new - GAMMA_S * -1e-2))


def test_truncated_law_caps_and_rescales_zeta():
    xi, v_t = 1e-3, 0.01
    f_n, f_t, new = law(xi, 0.0, v_t, 1.0, model=TRUNC)
    assert f_t == pytest.approx(-MU * f_n)
    # zeta rescaled so that the capped force is what the spring-dashpot would give.
    assert -K_S * new - GAMMA_S * v_t == pytest.approx(f_t)


def test_no_tangential_force_at_contact_start():
    _, f_t, _ = law(1e-3, -1.0, 0.0, 0.0)
    assert f_t == 0.0
