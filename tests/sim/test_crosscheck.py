"""The cross-check scenes pass, the table's verdicts can fail, the command writes its files."""

import math

import pytest

from sim import crosscheck
from sim.crosscheck._theory import restitution, restitution_band
from tapbed.cli import parse_args


def test_check_fails_outside_tolerance():
    assert crosscheck.check("s", "q", 1.0, 1.0, 1.0, 0.01, "abs", "").passed
    assert not crosscheck.check("s", "q", 1.1, 1.0, 1.0, 0.01, "abs", "").passed
    assert not crosscheck.check("s", "q", 1.0, 1.5, math.nan, 0.1, "rel", "").passed
    assert not crosscheck.check("s", "q", math.nan, math.nan, 1.0, 0.1, "abs", "").passed
    assert not crosscheck.check("s", "q", 0.995, math.nan, 1.0, 0.01, "below", "").passed


def test_step_map_restitution_is_first_order():
    # e' / e - 1 = beta dt ln(e) omega_0^2 / (2 omega_d^2) + O(dt^2) (the step map's
    # eigenvalues); the band's half-width is the two contact ends' beta dt each.
    k_n, gamma_n, m_eff, dt = 1e5, 300.0, 0.5, 1e-6
    e = restitution(k_n, gamma_n, m_eff)
    beta = gamma_n / (2 * m_eff)
    omega_sq = k_n / m_eff - beta ** 2
    first = beta * dt * math.log(e) * (k_n / m_eff) / (2 * omega_sq)
    assert restitution(k_n, gamma_n, m_eff, dt) / e - 1 == pytest.approx(first, rel=1e-3)
    lo, hi = restitution_band(k_n, gamma_n, m_eff, dt)
    assert (hi - lo) / 2 == pytest.approx(2 * beta * dt, rel=1e-3)


@pytest.mark.parametrize("scene", ["drop", "incline", "column", "oblique"])
def test_scene_passes(scene):
    result = crosscheck.SCENES[scene]()
    failed = [c for c in result.checks if not c.passed]
    assert not failed, crosscheck.format_table(failed)


def test_silo_passes_and_walls_carry_weight_with_friction():
    result = crosscheck.silo()
    failed = [c for c in result.checks if not c.passed]
    assert not failed, crosscheck.format_table(failed)
    # Janssen: with mu = 0.5 the walls carry a clear share, beyond twice the Janssen
    # row's tolerance.
    rows = {c.quantity.split(" vs")[0].split(" (")[0]: c for c in result.checks}
    for engine in ("tapbed", "pymunk"):
        frictional = rows[f"floor share of weight, mu=0.5, {engine}"]
        share = frictional.tapbed if engine == "tapbed" else frictional.pymunk
        assert share < 1.0 - 2.0 * frictional.tolerance


def test_small_pile_passes():
    result = crosscheck.pile(n=12, width=3.39, duration=10.0)
    failed = [c for c in result.checks if not c.passed]
    assert not failed, crosscheck.format_table(failed)


def test_command_writes_table_and_figures(tmp_path, monkeypatch):
    # The command imports sim.crosscheck when it runs: two scenes stand in for all.
    run_all = crosscheck.run_all
    monkeypatch.setattr(crosscheck, "run_all", lambda out, pile_kwargs=None: run_all(
        out, scenes=["column", "oblique"]))
    args = parse_args("crosscheck", "-o", str(tmp_path))
    assert args.func(args) == 0
    assert (tmp_path / "crosscheck.csv").read_text().startswith("scene,quantity,tapbed")
    assert len(list(tmp_path.glob("*.png"))) == 2
