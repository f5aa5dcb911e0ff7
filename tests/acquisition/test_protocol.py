"""Protocols shared with the simulation; lab <-> simulation unit round trips."""

import math

import numpy as np
import pytest
import tomli_w
from hypothesis import given
from hypothesis import strategies as st

from acquisition import (
    G_MM_PER_S2,
    BeadsConfig,
    CellConfig,
    InputError,
    Protocol,
    PulseConfig,
    RunConfig,
    Segment,
    amplitude,
    gamma_from_amplitude,
    to_lab_amplitude,
    to_lab_nu,
    to_sim_amplitude,
    to_sim_nu,
)

positive = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False)


@given(nu=positive, d=st.floats(min_value=0.01, max_value=10.0))
def test_nu_round_trip(nu, d):
    assert float(to_lab_nu(to_sim_nu(nu, d), d)) == pytest.approx(nu, rel=1e-12)


def test_nu_known_value():
    # 30 Hz with 1 mm beads: 30 s^-1 * sqrt(1 mm / 9806.65 mm s^-2) = 0.30294 sqrt(g/d).
    assert float(to_sim_nu(30.0, 1.0)) == pytest.approx(30.0 / math.sqrt(9806.65), rel=1e-12)
    assert float(to_sim_nu(30.0, 1.0)) == pytest.approx(0.30294, abs=1e-5)


@given(gamma=positive, nu=positive, d=st.floats(min_value=0.01, max_value=10.0))
def test_amplitude_is_the_same_tap_in_both_units(gamma, nu, d):
    a_mm = amplitude(gamma, nu, g=G_MM_PER_S2)
    a_d = to_sim_amplitude(a_mm, d)
    # Gamma is a ratio of accelerations: the same in mm, s and in d, sqrt(d/g).
    assert float(gamma_from_amplitude(a_d, to_sim_nu(nu, d))) == pytest.approx(gamma, rel=1e-9)
    assert float(to_lab_amplitude(a_d, d)) == pytest.approx(float(a_mm), rel=1e-12)
    assert float(gamma_from_amplitude(a_mm, nu, g=G_MM_PER_S2)) == pytest.approx(gamma, rel=1e-9)


def test_amplitude_matches_segment_amplitude():
    seg = Segment(4.9, 0.5, 10)
    assert float(amplitude(4.9, 0.5)) == pytest.approx(seg.amplitude, rel=1e-15)
    # The paper's Fig. 4 weak tap: A = 4.9 / pi^2 d.
    assert seg.amplitude == pytest.approx(4.9 / math.pi ** 2, rel=1e-12)


def test_protocol_list_round_trip():
    for proto in (Protocol.paper_history(), Protocol.ramp(20.0, 2.0, 5, 30, 0.5),
                  Protocol.constant(10.0, 1.0, 3)):
        assert Protocol.from_list(proto.to_list()) == proto


def test_protocol_lab_sim_round_trip():
    lab = Protocol((Segment(4.8, 30.0, 100), Segment(17.0, 60.0, 50)))
    sim = lab.to_sim(1.0)
    assert sim.segments[0].nu == pytest.approx(float(to_sim_nu(30.0, 1.0)))
    assert [s.gamma for s in sim.segments] == [4.8, 17.0]
    back = sim.to_lab(1.0)
    assert [s.nu for s in back.segments] == pytest.approx([30.0, 60.0], rel=1e-12)
    assert [s.taps for s in back.segments] == [100, 50]


def test_protocol_from_toml(tmp_path):
    path = tmp_path / "sim.toml"
    path.write_text(tomli_w.dumps({"protocol": {"segments": Protocol.paper_history().to_list()}}))
    assert Protocol.from_toml(path) == Protocol.paper_history()


@pytest.mark.parametrize(("segments", "field", "words"), [
    ([], "protocol.segments", "non-empty list"),
    ([{"gamma": 4.9, "nu": 0.5}], "protocol.segments[0].taps", "missing"),
    ([{"gamma": 4.9, "nu": 0.5, "tap": 3}], "protocol.segments[0].tap",
     "unknown key (did you mean 'taps'?)"),
    ([{"gamma": 4.9, "nu": 0.5, "taps": 2}, {"gamma": 1, "nu": -0.5, "taps": 2}],
     "protocol.segments[1].nu", "expected a frequency > 0, got -0.5"),
    ([{"gamma": "4.9", "nu": 0.5, "taps": 2}], "protocol.segments[0].gamma",
     "expected a peak acceleration >= 0 [g], got the string '4.9'"),
    ([{"gamma": 4.9, "nu": 0.5, "taps": 2.5}], "protocol.segments[0].taps",
     "expected a whole number of taps >= 1, got 2.5"),
    ([{"gamma": 4.9, "nu": 0.5, "taps": 0}], "protocol.segments[0].taps",
     "expected a number of taps >= 1, got 0"),
    ([3], "protocol.segments[0]", "expected a table"),
])
def test_bad_protocol_names_the_segment(tmp_path, segments, field, words):
    path = tmp_path / "sim.toml"
    path.write_text(tomli_w.dumps({"protocol": {"segments": segments}}))
    with pytest.raises(InputError) as info:
        Protocol.from_toml(path)
    assert info.value.source == str(path) and info.value.field == field
    assert words in info.value.expected


def test_protocol_from_toml_missing_table(tmp_path):
    path = tmp_path / "sim.toml"
    path.write_text("seed = 1\n")
    with pytest.raises(InputError, match="protocol.segments: missing"):
        Protocol.from_toml(path)


def test_protocol_from_run_config():
    cfg = RunConfig(CellConfig(28.0, 150.0, 1.15), BeadsConfig(1.0, 900), PulseConfig(30.0, 10.0))
    sim = Protocol.from_run_config(cfg, taps=200)
    assert sim.n_taps == 200
    assert sim.segments[0].gamma == 10.0
    assert sim.segments[0].nu == pytest.approx(float(to_sim_nu(30.0, 1.0)))
    lab = Protocol.from_run_config(cfg, taps=200, units="lab")
    assert lab.segments[0].nu == 30.0
    _, gamma, nu = sim.schedule()
    assert np.all(gamma == 10.0) and gamma.size == 200
    with pytest.raises(ValueError, match="units must be"):
        Protocol.from_run_config(cfg, 3, units="Hz")


def test_segment_names_its_bad_field():
    # Built directly (as synth and the simulate flags do), a bad segment still names the key.
    with pytest.raises(InputError) as info:
        Segment(4.9, 0.0, 3)
    assert info.value.field == "nu" and "expected a frequency > 0, got 0" in str(info.value)
    assert Segment(4.9, 0.5, 3.0).taps == 3 and isinstance(Segment(4.9, 0.5, 3.0).taps, int)
