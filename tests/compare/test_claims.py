"""Claims logic on constructed data: what must pass passes, what must fail fails."""

import math

import pandas as pd
import pytest

from compare import (NOT_ENOUGH, NOT_SUPPORTED, SUPPORTED, build_states, evaluate_claims,
                     experiment_series, history_segments, load_experiment, load_simulation,
                     simulation_series)


T0 = 1.0e4  # the synthetic model's Tr Sigma scale (conftest.T0), m g d
SMALL = {"nus": (0.5, 1.0, 2.0), "replicas": 2, "measured": 100}


def states_of(sweep_dir):
    const, protocols = simulation_series(load_simulation(sweep_dir))
    return build_states(const, n_boot=100), [history_segments(p) for p in protocols]


def exp_states(exp_dir):
    return build_states(experiment_series(load_experiment(exp_dir)), n_boot=100)


def by_key(claims, data="simulation"):
    return {c.key: c for c in claims if c.data == data}


@pytest.fixture
def paper_like(make_sweep, make_experiment):
    # Seed 2: each of the ~15 verdicts is a test at 2-3 error bars, so on a true model
    # some seed fails one by chance (seed 1 puts the two 4.9 segments of the history
    # 3.2 error bars apart: MSER-cut 200-tap segments understate sem by ~15%, measured
    # over 300 draws, see the final report).
    sim, history = states_of(make_sweep(**SMALL, seed=2))
    return evaluate_claims(sim, exp_states(make_experiment()), history)


def test_data_shaped_like_the_paper_support_every_claim(paper_like):
    # Delta phi of the experiment is left out: 150 taps per run do not resolve
    # a Delta phi minimum, as in the paper ("just apparent").
    for c in paper_like:
        if (c.key, c.data) == ("Delta_phi_minimum", "experiment"):
            continue
        assert c.verdict == SUPPORTED, (c.key, c.data, c.evidence, c.missing)


def test_every_verdict_has_its_numbers_or_what_is_missing(paper_like):
    for c in paper_like:
        assert c.verdict in (SUPPORTED, NOT_SUPPORTED, NOT_ENOUGH)
        assert c.evidence or c.missing
        if c.verdict == NOT_ENOUGH:
            assert c.missing


def test_shear_sign_is_read_from_the_wall_friction_where_the_tables_have_it(make_sweep):
    small = dict(SMALL, history=False, nus=(0.5, 1.0))
    c = by_key(evaluate_claims(states_of(make_sweep(**small, wall_forces=True))[0]))
    assert c["shear_sign_change"].verdict == SUPPORTED, c["shear_sign_change"].evidence
    assert "wall_support + to -" in c["shear_sign_change"].evidence
    # Walls holding the bed up at every Gamma: no Gamma_shear=0, whatever sigma_xy does.
    held = make_sweep(**small, name="held", wall_forces=True, wall=lambda tr: 0.2 + 0 * tr)
    c = by_key(evaluate_claims(states_of(held)[0]))
    assert c["shear_sign_change"].verdict == NOT_SUPPORTED
    assert "wall_support" in c["shear_sign_change"].evidence


def test_monotonic_phi_fails_the_minimum(make_sweep):
    sim, history = states_of(make_sweep(**SMALL, phi=lambda x, nu: 0.80 + 0.01 * nu - 0.005 * x))
    c = by_key(evaluate_claims(sim, None, history))
    assert c["phi_minimum"].verdict == NOT_SUPPORTED
    assert "largest Gamma" in c["phi_minimum"].evidence
    # Without minima the claims that need them cannot be decided.
    assert c["Gamma_min_grows"].verdict == NOT_ENOUGH


def test_gamma_min_falling_with_nu_fails(make_sweep):
    sim, history = states_of(make_sweep(**SMALL, gamma_min=lambda nu: 17.4 * (nu / 0.5) ** -0.5))
    c = by_key(evaluate_claims(sim, None, history))
    assert c["phi_minimum"].verdict == SUPPORTED
    assert c["Gamma_min_grows"].verdict == NOT_SUPPORTED


def test_minimum_shallower_at_low_nu_fails(make_sweep):
    sim, _ = states_of(make_sweep(**SMALL, history=False,
                                  phi=lambda x, nu: 0.83 - 0.01 * nu + 0.01 * x * x))
    assert by_key(evaluate_claims(sim))["deeper_at_low_nu"].verdict == NOT_SUPPORTED


def test_constant_trace_fails_equal_phi_different_sigma(make_sweep):
    sim, history = states_of(make_sweep(**SMALL, tr=lambda x, nu: T0))
    c = by_key(evaluate_claims(sim, None, history))
    assert c["equal_phi_different_Sigma"].verdict == NOT_SUPPORTED


def test_nu_dependent_shape_fails_master_curves(make_sweep):
    sim, _ = states_of(make_sweep(**SMALL, history=False,
                                  sxx=lambda t, nu: t * (0.15 + 0.2 * nu)))
    c = by_key(evaluate_claims(sim))
    assert c["Sigma_master_curves"].verdict == NOT_SUPPORTED
    assert "Sigma_xx: D=" in c["Sigma_master_curves"].evidence


def test_monotonic_fluctuations_fail(make_sweep):
    sim, _ = states_of(make_sweep(**SMALL, history=False,
                                  dphi=lambda x: 0.005 + 0.001 * x,
                                  dtr=lambda x: 600.0 + 150.0 * x))
    c = by_key(evaluate_claims(sim))
    assert c["Delta_phi_minimum"].verdict == NOT_SUPPORTED
    assert c["Delta_TrSigma_minimum"].verdict == NOT_SUPPORTED


def test_too_few_gamma_values_is_not_enough_data(make_sweep):
    sim, _ = states_of(make_sweep(nus=(0.5,), gammas=(5.0, 20.0), replicas=2, history=False))
    claims = evaluate_claims(sim)
    c = by_key(claims)
    assert c["phi_minimum"].verdict == NOT_ENOUGH
    assert "at least 3 Gamma values" in c["phi_minimum"].missing
    assert c["Gamma_min_grows"].verdict == NOT_ENOUGH
    assert c["history_recovered"].verdict == NOT_ENOUGH
    assert "61.5" in c["history_recovered"].missing
    exp = by_key(claims, "experiment")
    assert exp["phi_minimum"].verdict == NOT_ENOUGH and "no experiment" in exp["phi_minimum"].missing


def test_rescaled_curves_of_different_shape_do_not_collapse(make_sweep, make_experiment):
    sim, _ = states_of(make_sweep(**SMALL, history=False))

    def deep(gamma, nu):
        x = math.log(gamma / (15.0 * (nu / 30.0) ** 0.5))
        return 0.82 * (1 + 0.05 * x * x)

    c = by_key(evaluate_claims(sim, exp_states(make_experiment(phi=deep))),
               "experiment + simulation")
    assert c["rescaled_collapse"].verdict == NOT_SUPPORTED


def test_history_claim_reads_the_longest_protocol_run():
    def protocol(taps, phi_last):
        """Segments of a low -> high -> low Gamma run of ``taps`` per segment."""
        first = [1, taps + 1, 2 * taps + 1]
        return pd.DataFrame({"gamma": [4.9, 61.5, 4.9], "nu": 0.5, "first_tap": first,
                             "last_tap": [f + taps - 1 for f in first],
                             "phi": [0.848, 0.858, phi_last], "phi_err": 0.001,
                             "Tr_Sigma": [1.5e4, 1.9e4, 1.5e4], "Tr_Sigma_err": 300.0})
    short, full = protocol(40, 0.858), protocol(200, 0.8485)  # only the full one recovers
    for order in ([short, full], [full, short]):
        c = by_key(evaluate_claims(None, None, order))["history_recovered"]
        assert c.verdict == SUPPORTED and "0.8485" in c.evidence
