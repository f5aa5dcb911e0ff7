"""Accelerometer traces -> Gamma and nu, checked on synthetic traces with a known pulse.

Noise model and tolerances. `synthetic_trace` adds white noise of standard
deviation ``sigma = noise * Gamma``. Fitting only the amplitude of a known
half-sine sampled ``n = rate / (2 nu)`` times gives the Cramer-Rao bound
``sd(Gamma) = sigma / sqrt(sum sin^2) = sigma sqrt(2 / n)``: 0.22% of Gamma at
2% noise, 30 Hz and 10 kHz (n = 167). Freeing t0, nu, the baseline and the hum
can only raise the bound; the fit reports it (``gamma_err``, ``nu_err``, from
the full covariance), and we check that the reported errors are calibrated
(pulls of unit spread) and then hold every single fit to 5 reported standard
errors (a two-sided chance of 6e-7 per fit for an unbiased estimator).
"""

import math

import numpy as np
import pytest

from acquisition import G_MM_PER_S2, InputError, Pulse, analyze_trace, from_g, read_trace, to_g
from acquisition import measure_pulses, load_run, synthetic_trace

RATE_HZ = 10_000.0


def amplitude_only_bound(gamma, nu_hz, noise):
    """``sigma sqrt(2/n)``: the smallest possible sd of Gamma [g] (see module docstring)."""
    return noise * gamma * math.sqrt(2.0 / (RATE_HZ / (2.0 * nu_hz)))


@pytest.mark.parametrize(("gamma", "nu_hz", "hum_hz", "seed"), [
    (10.0, 30.0, 50.0, 1), (4.8, 30.0, 60.0, 2), (17.0, 30.0, 50.0, 3),
    (28.0, 60.0, 60.0, 4), (2.0, 20.0, 50.0, 5), (10.0, 100.0, 50.0, 6),
])
def test_recovers_known_pulse_at_2_percent_noise(gamma, nu_hz, hum_hz, seed):
    t, a = synthetic_trace(gamma, nu_hz, seed, noise=0.02, hum_hz=hum_hz, rate_hz=RATE_HZ)
    p = analyze_trace(t, a)
    assert p.status == "ok" and not p.clipped and p.error == ""
    bound = amplitude_only_bound(gamma, nu_hz, 0.02)
    # The reported error sits above the amplitude-only bound (less 10% for the
    # residual's own scatter) and below twice it (measured inflation 1.2-1.6).
    assert 0.9 * bound < p.gamma_err < 2.0 * bound
    assert abs(p.gamma - gamma) < 5 * p.gamma_err
    assert abs(p.nu - nu_hz) < 5 * p.nu_err
    assert abs(p.t0_s - 0.05) < 0.01 / nu_hz


def test_reported_errors_are_calibrated():
    # 40 seeds: an unbiased fit with correct errors gives pulls of mean 0
    # (sd 1/sqrt(40) = 0.16, allow 4 sd) and spread 1 (sd 1/sqrt(78) = 0.11, 4 sd).
    gamma, nu = 10.0, 30.0
    pulls_g, pulls_n = [], []
    for seed in range(100, 140):
        p = analyze_trace(*synthetic_trace(gamma, nu, seed, noise=0.02))
        pulls_g.append((p.gamma - gamma) / p.gamma_err)
        pulls_n.append((p.nu - nu) / p.nu_err)
    for pulls in (np.array(pulls_g), np.array(pulls_n)):
        assert abs(pulls.mean()) < 4 / math.sqrt(40)
        assert abs(pulls.std(ddof=1) - 1) < 4 / math.sqrt(78)


def test_noise_free_trace_is_exact():
    t, a = synthetic_trace(12.5, 45.0, 0, noise=0.0, hum=0.0)
    p = analyze_trace(t, a)
    assert p.gamma == pytest.approx(12.5, rel=1e-9)
    assert p.nu == pytest.approx(45.0, rel=1e-9)


@pytest.mark.parametrize(("units", "sensitivity"), [("m/s2", None), ("V", 100.0), ("V", 10.2)])
def test_units_give_the_same_pulse(units, sensitivity):
    ref = analyze_trace(*synthetic_trace(10.0, 30.0, 7))
    t, a = synthetic_trace(10.0, 30.0, 7, units=units, sensitivity_mv_per_g=sensitivity)
    p = analyze_trace(t, a, units, sensitivity)
    assert p.gamma == pytest.approx(ref.gamma, rel=1e-9)
    assert p.nu == pytest.approx(ref.nu, rel=1e-9)


def test_clipped_pulse_is_flagged():
    # Saturation at 80% of the peak: the flat top is left out of the fit, so
    # Gamma comes from the flanks; it must be at least the clip level.
    t, a = synthetic_trace(10.0, 30.0, 8, saturation_g=8.0)
    p = analyze_trace(t, a)
    assert p.clipped and p.status == "clipped" and p.error == ""
    assert p.gamma >= 8.0
    assert abs(p.nu - 30.0) < 5 * p.nu_err


def test_saturation_below_the_pulse_is_not_flagged():
    # The recoil (-3 g) saturates at -2 g; the pulse's peak is untouched.
    t, a = synthetic_trace(10.0, 30.0, 9)
    a = np.maximum(a, -2.0)
    p = analyze_trace(t, a)
    assert not p.clipped and p.status == "ok"


@pytest.mark.parametrize("case", ["noise", "hum", "flat", "dead", "flat_glitches"])
def test_trace_without_pulse_is_an_error(case):
    rng = np.random.default_rng(11)
    t = np.arange(2500) / RATE_HZ
    a = {"noise": 0.05 + 0.01 * rng.standard_normal(t.size),
         "hum": 0.05 + 0.2 * np.sin(2 * math.pi * 50 * t) + 0.01 * rng.standard_normal(t.size),
         "flat": np.full(t.size, 0.05), "dead": np.zeros(t.size),
         # A flat channel with a few low glitches: its maximum is still its level.
         "flat_glitches": np.where(np.arange(t.size) % 500 == 7, -0.3, 0.05)}[case]
    p = analyze_trace(t, a)
    assert p.status == "error" and "pulse" in p.error
    assert math.isnan(p.gamma) and math.isnan(p.nu)
    # Nothing saturated: a constant trace has no flat top above its level.
    assert not p.clipped


def test_pulse_without_pre_trigger_or_cut_off_is_an_error():
    p = analyze_trace(*synthetic_trace(10.0, 30.0, 12, pre_s=0.002))
    assert p.status == "error" and "pre-trigger" in p.error
    p = analyze_trace(*synthetic_trace(10.0, 30.0, 12, pre_s=0.24))
    assert p.status == "error" and "ends after the recorded trace" in p.error


def test_too_few_samples_in_the_pulse_is_an_error():
    p = analyze_trace(*synthetic_trace(10.0, 30.0, 13, rate_hz=400.0))
    assert p.status == "error" and "sample faster" in p.error


def test_short_or_broken_trace_is_an_error():
    assert "too short" in analyze_trace([0, 1, 2], [0, 1, 0]).error
    t, a = synthetic_trace(10.0, 30.0, 14)
    a[5] = np.nan
    assert "NaN" in analyze_trace(t, a).error
    with pytest.raises(ValueError, match="same length"):
        analyze_trace(t, a[:-1])


def test_pulse_validates_itself():
    with pytest.raises(ValueError, match="status must be one of"):
        Pulse(1.0, 1.0, False, "fine")
    with pytest.raises(ValueError, match="exactly when status is 'error'"):
        Pulse(math.nan, math.nan, False, "error")
    with pytest.raises(ValueError, match="gamma > 0 and nu > 0"):
        Pulse(-1.0, 30.0, False, "ok")


@pytest.mark.parametrize(("units", "sensitivity", "one_g"), [
    ("g", None, 1.0), ("m/s2", None, G_MM_PER_S2 / 1000), ("V", 100.0, 0.1), ("V", 5.0, 0.005),
])
def test_unit_conversion_round_trip(units, sensitivity, one_g):
    assert from_g(1.0, units, sensitivity) == pytest.approx(one_g, rel=1e-12)
    a = np.random.default_rng(15).normal(size=50)
    assert np.allclose(to_g(from_g(a, units, sensitivity), units, sensitivity), a, rtol=1e-12)


def test_unit_conversion_rejects_bad_units():
    with pytest.raises(ValueError, match="units must be"):
        to_g([1.0], "mg")
    with pytest.raises(ValueError, match="sensitivity_mv_per_g > 0"):
        to_g([1.0], "V")


def test_read_trace(tmp_path):
    path = tmp_path / "tap_1.csv"
    path.write_text("# scope export\nt_s, a, extra\n0.0, 0.1, x\n" +
                    "".join(f"{k * 1e-4}, {k * 0.01}, y\n" for k in range(1, 20)))
    t, a = read_trace(path)
    assert t.size == 20 and a[3] == pytest.approx(0.03)


@pytest.mark.parametrize(("text", "field", "words"), [
    ("time,a\n" + "0,1\n" * 20, "t_s", "missing column; expected columns t_s and a, found time, a"),
    ("t_s,acc\n" + "0,1\n" * 20, "a", "missing column"),
    ("t_s,a\n" + "".join(f"{k},1\n" for k in range(5)) + "5,bad\n" + "".join(
        f"{k},1\n" for k in range(6, 20)), "a", "row 7 holds 'bad'"),
    ("t_s,a\n" + "".join(f"{k % 10},1\n" for k in range(20)), "t_s",
     "expected strictly increasing times in s, row 12"),
    ("t_s,a\n0,1\n1,2\n", "t_s", "expected at least 16 samples, got 2"),
    ("", None, "could not parse it"),
])
def test_bad_trace_file_names_file_and_column(tmp_path, text, field, words):
    path = tmp_path / "tap_3.csv"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        read_trace(path)
    assert info.value.source == str(path) and info.value.field == field
    assert words in str(info.value)


def test_missing_trace_file(tmp_path):
    with pytest.raises(InputError, match="tap_9.csv: missing"):
        read_trace(tmp_path / "tap_9.csv")


def test_measure_pulses_one_row_per_trace(make_run):
    folder = make_run(traces=[1, 2, 3, 4])
    (folder / "accel" / "tap_0003.csv").write_text("t_s,a\n0,zero\n")
    t = np.arange(2500) / RATE_HZ
    np.savetxt(folder / "accel" / "tap_0004.csv", np.column_stack(
        [t, 0.01 * np.random.default_rng(16).standard_normal(t.size)]),
               delimiter=",", header="t_s,a", comments="")
    frame = measure_pulses(load_run(folder))
    assert list(frame.columns) == ["tap", "gamma", "nu", "clipped", "status", "error"]
    assert frame.tap.tolist() == [1, 2, 3, 4]
    assert frame.status.tolist() == ["ok", "ok", "error", "error"]
    assert "tap_0003.csv: a: expected finite numbers" in frame.error[2]
    assert "no pulse" in frame.error[3]
    ok = frame[frame.status == "ok"]
    # 5 amplitude-only bounds times the worst inflation (2) at 2% noise: 2.2%.
    assert np.all(abs(ok.gamma - 10.0) < 10 * amplitude_only_bound(10.0, 30.0, 0.02))
    assert frame.clipped.dtype == bool and frame.tap.dtype == np.int64
