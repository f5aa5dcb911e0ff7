"""The helpers of benchmarks/equilibrium_criterion.py on scenes small enough to know by hand."""

import json

import numpy as np
import pandas as pd

from acquisition import TAPS_COLUMNS
from sim import SimConfig, State, System, deposit, run_tap
from sim.tap import integrate


def _state(x, y, width=4.0, cell_order=False):
    cfg = SimConfig(system=System(n_particles=len(x), width=width))
    d = np.ones(len(x))
    state = State.new(np.array(x, float), np.array(y, float), d, d, width, 0.3, 0.25,
                      cell_order=cell_order)
    # One step marks the contacts (the flags are set by the force evaluation).
    integrate(state, cfg, 0.0, 1.0, 1, -1)
    return state, cfg


def test_contact_keys_name_each_contact_once_by_creation_number(criterion):
    # Disk 0 rests on the floor, disk 1 on disk 0 (centres 0.998 d apart), disk 2
    # touches the right wall in the air.
    x, y = [1.0, 1.0, 3.6], [0.499, 1.497, 3.0]
    for cell_order in (False, True):
        state, _ = _state(x, y, cell_order=cell_order)
        keys = criterion.contact_keys(state)
        a, b = criterion.decode(keys, 3)
        assert sorted(zip(a.tolist(), b.tolist())) == [(0, 1), (0, 3), (2, 5)]
        assert criterion.contact_counts(keys, 3).tolist() == [2, 1, 1]


def test_caged_keys_drop_every_contact_of_a_rattler(criterion):
    n = 4
    key = lambda a, b: a * (n + 3) + b  # noqa: E731
    keys = np.array(sorted([key(0, 1), key(0, 2), key(1, 2), key(2, 3), key(0, n)]))
    counts = criterion.contact_counts(keys, n)
    assert counts.tolist() == [3, 2, 3, 1]
    kept = criterion.caged_keys(keys, counts, n, 2)
    assert sorted(kept.tolist()) == sorted([key(0, 1), key(0, 2), key(1, 2), key(0, n)])


def test_kinetic_energy_per_disk_counts_rotation_with_the_disk_inertia(criterion):
    state, _ = _state([1.0, 3.0], [5.0, 5.0])
    state.vx[:] = [3.0, 0.0]
    state.vy[:] = [4.0, 0.0]
    state.w[:] = [2.0, 0.0]
    # 0.5 m v^2 + 0.5 (m d^2 / 8) w^2 = 12.5 + 0.25, shared by two disks.
    assert criterion.kinetic_per_disk(state) == 12.75 / 2


def test_covered_sees_a_disk_above_but_not_beside(criterion):
    x, y, d = np.array([0.0, 0.5, 2.0]), np.array([0.0, 1.0, 0.0]), np.ones(3)
    assert criterion.covered(x, y, d).tolist() == [True, False, False]


def test_traced_tap_follows_the_trajectory_of_run_tap(criterion):
    # The tracer integrates in short calls with the stop check off; the kernel
    # promises the same trajectory, so both must end bit for bit equal at the cap.
    cfg = SimConfig(system=System(n_particles=16, width=5.0)).replace(
        equilibrium={"max_settle_time": 1.5, "speed_tol": 1e-12})
    state, _ = deposit(cfg.replace(equilibrium={"max_settle_time": 2.0}))
    twin = criterion.copy_state(state)
    result = run_tap(state, cfg, 3.0, 1.0)
    tracker, steps = criterion.trace_tap(twin, cfg, 3.0, 1.0, sample_steps=70)
    assert not result.settled and steps == result.steps
    for name in ("x", "y", "vx", "vy", "w"):
        np.testing.assert_array_equal(getattr(twin, name), getattr(state, name))
    assert "plain" not in tracker.fired


def test_table_row_of_a_run_folder(criterion, tmp_path):
    rows = []
    for tap in range(1, 7):
        row = dict.fromkeys(TAPS_COLUMNS, 0.0)
        row.update(tap=tap, phi=0.80 + 0.01 * tap, Sigma_xx=100.0, Sigma_yy=10.0 * tap,
                   settle_time=float(tap), settled=tap != 5)
        rows.append(row)
    frame = pd.DataFrame(rows)
    frame["steps"] = 1000
    frame.to_csv(tmp_path / "taps.csv", index=False)
    (tmp_path / "run.json").write_text(json.dumps({
        "config": {"equilibrium": {"hold_time": 0.1, "speed_tol": 1e-3}},
        "wall_seconds": 12.0}))
    r = criterion.summarise(tmp_path, skip=2)
    # Taps 3, 4, 6 are settled after the transient: phi 0.83, 0.84, 0.86.
    assert r["n"] == 3 and r["capped"] == 1 and r["taps"] == 6
    assert abs(r["phi"] - (0.83 + 0.84 + 0.86) / 3) < 1e-12
    assert abs(r["phi_sem"] - np.std([0.83, 0.84, 0.86], ddof=1) / np.sqrt(3)) < 1e-12
    assert abs(r["TrSigma"] - (100 + 130 / 3)) < 1e-9
    assert r["settle"] == 3.5 and r["s_per_tap"] == 2.0
    # A run.json without rattler_contacts was made before the rattler rule: the plain one.
    assert r["rule"] == "plain"
