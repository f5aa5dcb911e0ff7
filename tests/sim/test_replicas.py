"""The batched engine (`sim.replicas`) on Warp's CPU device: the closed-form scenes, the
numba core's trajectories to rounding, its steady state within error bars, and
``tapbed sweep --device gpu`` end to end with resume.

Warp's CPU device runs the same kernels as a GPU, one thread after another,
at ~50 us a step for a few small beds (the launches, not the disks, cost):
the scenes here are small and short.
"""

import json
import math
import sys

import numpy as np
import pandas as pd
import pytest
import tomli_w

from acquisition import InputError
from sim import TAPS_COLUMNS, SimConfig, State, deposit, measure, run_tap, simulate
from sim.config import Equilibrium, Integration, Material, System, from_dict
from sim.replicas import resolve_device
from sim.replicas.engine import (Leg, deposition_leg, full_rows, half_rows, run_legs,
                                 tap_leg)
from sim.replicas.runs import replica_backend
from sim.tap import initial_state
from sim.sweep import Task, load_sweep, run_sweep
from tapbed import cli

FLOOR = 1
DEVICE = resolve_device(notice=False)


def scene(x, y, vx=None, vy=None, d=None, cfg=None):
    """Disks placed by hand (diameter 1 d, mass 1 m by default) in ``cfg``'s box."""
    x = np.asarray(x, dtype=float)
    d = np.ones_like(x) if d is None else np.asarray(d, dtype=float)
    cfg = cfg or SimConfig()
    return State.new(x, np.asarray(y, dtype=float), d, d ** 2, cfg.system.width,
                     cfg.integration.skin, cfg.integration.max_overlap, vx=vx, vy=vy)


def steps_only(states, cfg, steps, **kw):
    """Each state run ``steps`` steps (one or more legs of fixed length), no equilibrium
    stop; the states at the ends of the legs."""
    legs = [[Leg(0.0, 1.0, s) for s in np.atleast_1d(steps)]] * len(states)
    out = run_legs(states, cfg, legs, device=DEVICE, hold=-1, **kw)
    return [[state for _, _, state in own] for own in out]


def clone(state):
    return State({k: v.copy() for k, v in state.arrays().items()})


# -- the closed-form scenes of tests/sim ---------------------------------------------------

def closed_form_restitution(k_n, gamma_n, m_eff):
    """e = exp(-beta pi / omega_d) for m_eff x'' = -k_n x - gamma_n x'."""
    beta = gamma_n / (2.0 * m_eff)
    omega_d = math.sqrt(k_n / m_eff - beta ** 2)
    return math.exp(-beta * math.pi / omega_d)


def restitution(dt, wall, phases=32, v=0.5):
    """Restitution averaged over 32 impact phases, the phases as 32 replicas of one run
    (see tests/sim/test_collisions.py for why the phase average)."""
    cfg = SimConfig(integration=Integration(dt=dt))
    states = []
    for k in range(phases):
        shift = k / phases * v * dt
        if wall:
            states.append(scene([5.0], [0.5 + 1e-3 + shift], vx=[0.0], vy=[-v], cfg=cfg))
        else:
            states.append(scene([5.0, 6.0 + 1e-3 + shift], [5.0, 5.0], vx=[v / 2, -v / 2],
                                vy=[0.0, 0.0], cfg=cfg))
    ends = steps_only(states, cfg, int(round(0.05 / dt)), gravity=(0.0, 0.0),
                      walls=FLOOR if wall else 0)
    if wall:
        assert all(s[0].y[0] > 0.5 for s in ends), "the disk must have left the floor"
        return float(np.mean([s[0].vy[0] / v for s in ends]))
    assert all(s[0].x[1] - s[0].x[0] > 1.0 for s in ends), "the disks must have separated"
    return float(np.mean([(s[0].vx[1] - s[0].vx[0]) / v for s in ends]))


@pytest.mark.parametrize("wall, m_eff", [(False, 0.5), (True, 1.0)])
def test_restitution_converges_to_closed_form(wall, m_eff):
    exact = closed_form_restitution(1e5, 300.0, m_eff)
    paper = restitution(1e-4, wall)
    coarse, fine = restitution(2e-5, wall), restitution(1e-5, wall)
    # The criteria of tests/sim/test_collisions.py: a few percent low at the paper's
    # dt, first-order convergence, and the Richardson extrapolation on the closed form
    # within the design's 0.2%.
    assert 0.0 < (exact - paper) / exact < 0.1
    assert 0.4 < (fine - exact) / (coarse - exact) < 0.6
    assert abs((2.0 * fine - coarse) - exact) / exact < 0.002


MU = 0.5
CRITICAL = math.degrees(math.atan(3.0 * MU))  # rolling without slipping needs tan(theta) <= 3 mu


@pytest.mark.parametrize("tangential", ["paper", "truncated"])
@pytest.mark.parametrize("theta", [10.0, CRITICAL - 2.0, CRITICAL + 2.0, 70.0])
def test_incline_rolls_below_and_slides_above_critical_angle(theta, tangential):
    t = math.radians(theta)
    cfg = SimConfig(system=System(width=1000.0), material=Material(mu=MU, tangential=tangential))
    # Released at rest at the static overlap, so that no normal bounce disturbs the start.
    start = scene([20.0], [0.5 - math.cos(t) / cfg.material.k_n], cfg=cfg)
    half, end = steps_only([start], cfg, [5000, 5000], gravity=(math.sin(t), -math.cos(t)),
                           walls=FLOOR)[0]
    # Over the second half second the tangential spring's start-up (~0.003) is long gone.
    a = (end.vx[0] - half.vx[0]) / 0.5
    if theta < CRITICAL:
        # Rolling: a = 2/3 g sin(theta) for I = m d^2 / 8, the contact point at rest.
        assert a == pytest.approx(2.0 / 3.0 * math.sin(t), rel=1e-4)
        assert end.vx[0] + 0.5 * end.w[0] == pytest.approx(0.0, abs=1e-4 * end.vx[0])
    else:
        # Sliding: kinetic friction mu m g cos(theta) against the motion.
        assert a == pytest.approx(math.sin(t) - MU * math.cos(t), rel=1e-4)
        assert end.vx[0] + 0.5 * end.w[0] > 0.01, "the contact point must be slipping"


def test_virial_identity_of_settled_frictionless_bed():
    """Sigma = -sum_i r_i (F_wall,i + m_i g) for a bed at rest (tests/sim/test_stress.py),
    on a bed the engine deposited itself.

    Frictionless walls push along their normals only: ``k_n xi - gamma_n v_n``
    (`sim.contact`), written out here per disk. The identity holds up to
    ``sum_i |r_i| |F_net,i|``, the residual of a bed only nearly at rest; the
    engine's ``fx, fy`` are the net forces with half-step velocities, which
    differ from the full-step ones by ``gamma_n dt / 2 m`` ~ 1.5% of themselves
    (a bed at rest accelerates by ``F_net / m``): hence 1.1 times that bound.
    """
    cfg = SimConfig(seed=4, system=System(n_particles=60, width=6.39), material=Material(mu=0.0),
                    equilibrium=Equilibrium(max_settle_time=10.0))
    start = initial_state(cfg)
    out = run_legs([start], cfg, [[deposition_leg(cfg, start.y), Leg(0.0, 1.0, 20000)]],
                   device=DEVICE)
    state = out[0][-1][2]
    m = measure(state, cfg)
    k_n, g_n, width = cfg.material.k_n, cfg.material.gamma_n, cfg.system.width
    half = 0.5 * state.d
    floor = np.where(half - state.y > 0, k_n * (half - state.y) - g_n * state.vy, 0.0)
    left = np.where(half - state.x > 0, k_n * (half - state.x) - g_n * state.vx, 0.0)
    over = half - (width - state.x)
    right = np.where(over > 0, -(k_n * over + g_n * state.vx), 0.0)
    fwx, fwy = left + right, floor
    gy = -state.mass
    virial = -np.array([[np.sum(state.x * fwx), np.sum(state.x * (fwy + gy))],
                        [np.sum(state.y * fwx), np.sum(state.y * (fwy + gy))]])
    sigma = np.array([[m["Sigma_xx"], m["Sigma_xy"]], [m["Sigma_yx"], m["Sigma_yy"]]])
    residual = np.sum(np.hypot(state.x, state.y) * np.hypot(state.fx, state.fy))
    trace = sigma[0, 0] + sigma[1, 1]
    assert trace > 0 and residual < 1e-2 * trace, "the check has teeth only for a bed at rest"
    np.testing.assert_allclose(sigma, virial, atol=1.1 * residual + 1e-9 * trace)
    assert m["floor_fy"] == pytest.approx(state.mass.sum(), rel=1e-3)


# -- against the numba core ----------------------------------------------------------------

def test_neighbour_lists_convert_both_ways():
    rng = np.random.default_rng(0)
    row, col = np.divmod(np.arange(30), 5)  # a triangular packing: six neighbours inside
    state = scene(0.6 + 0.95 * col + 0.475 * (row % 2), 0.6 + 0.85 * row,
                  d=rng.uniform(0.8, 1.2, 30))
    state.nb_zeta[:] = rng.normal(size=state.nb_zeta.shape)
    state.nb_touch[:] = rng.integers(0, 2, size=state.nb_touch.shape)
    j, n, zeta, touch = full_rows(state.nb_j, state.nb_n, state.nb_zeta, state.nb_touch,
                                  state.nb_j.shape[1])
    assert n.sum() == 2 * state.nb_n.sum() and n.sum() > 4 * state.n
    for i in range(state.n):
        assert list(j[i, :n[i]]) == sorted(j[i, :n[i]])
    hj, hn, hz, ht = half_rows(j, n, zeta, touch)

    def pairs(nb_j, nb_n, z, t):
        return {(i, int(nb_j[i, k])): (z[i, k], int(t[i, k]))
                for i in range(nb_n.size) for k in range(nb_n[i])}
    assert pairs(hj, hn, hz, ht) == pairs(state.nb_j, state.nb_n, state.nb_zeta, state.nb_touch)


def test_deposition_is_the_numba_cores():
    # Three disks far apart in a wide box fall straight down, bounce and settle without
    # meeting (no initial speed: a disk rolling on the floor never stops): a
    # motion with no chaos, so the engine's deposition and sim.deposit agree to rounding
    # (the same draws from the seed, the same cap, the same equilibrium step).
    cfg = SimConfig().replace(seed=2, system={"n_particles": 3, "width": 40.0},
                              deposition={"spacing": 12.0, "max_speed": 0.0},
                              equilibrium={"max_settle_time": 3.0})
    ref, result = deposit(cfg)
    start = initial_state(cfg)
    steps, settled, state = run_legs([start], cfg, [[deposition_leg(cfg, start.y)]],
                                     device=DEVICE)[0][0]
    assert result.settled and settled and steps == result.steps
    for name in ("x", "y"):
        np.testing.assert_allclose(state.in_creation_order(getattr(state, name)),
                                   ref.in_creation_order(getattr(ref, name)), rtol=0, atol=1e-12)


SMALL = SimConfig().replace(system={"n_particles": 24, "width": 5.0},
                            equilibrium={"max_settle_time": 3.0})


@pytest.fixture(scope="module")
def deposited():
    """Three small beds deposited by the numba core, one per seed."""
    return [deposit(SMALL.replace(seed=seed))[0] for seed in (1, 2, 3)]


def contacts(state):
    """The touching pairs, by the disks' numbers at creation (`sim.State.tag`)."""
    tag = state.tag
    return {frozenset((int(tag[i]), int(tag[state.nb_j[i, k]]))) for i in range(state.n)
            for k in range(state.nb_n[i]) if state.nb_touch[i, k]}


@pytest.mark.parametrize("tangential", ["paper", "truncated"])
def test_short_taps_are_the_numba_cores_to_rounding(deposited, tangential):
    """Three replicas, two taps each, from the numba core's deposits: the same steps,
    contact networks, rebuilds and last contact change, and the same positions to 1e-5 d.

    The settle cap is short (0.15 sqrt(d/g) after the pulse) so that every tap ends at
    its cap, 0.7-1.2e4 steps in. The two engines sum a disk's forces from j > i in
    different orders, a 1e-16 difference that the bed's collisions amplify (measured:
    1e-14 d after 1000 steps, 2e-10 d after 1e4, at most 1.1e-7 d after the 2.3e4 of
    two taps at nu 0.5, 3e-6 d after a third), so 1e-5 d is rounding; a missed or
    extra contact would be ~1e-3 d
    (the overlap of a resting contact) and a changed contact network fails the exact
    comparisons before.
    """
    cfg = SMALL.replace(material={"tangential": tangential}, equilibrium={"max_settle_time": 0.15})
    points = [(4.9, 0.5), (20.0, 1.0), (10.0, 0.5)]
    taps = [[(gamma, nu), (gamma * 0.5, nu)] for gamma, nu in points]
    out = run_legs([clone(s) for s in deposited], cfg,
                   [[tap_leg(cfg, g, nu) for g, nu in own] for own in taps], device=DEVICE)
    for start, own, ended in zip(deposited, taps, out):
        ref = clone(start)
        for (gamma, nu), (steps, settled, state) in zip(own, ended):
            result = run_tap(ref, cfg, gamma, nu)
            assert (steps, settled) == (result.steps, result.settled)
            assert contacts(state) == contacts(ref)
            assert list(state.clock) == list(ref.clock)
            # The numba core renumbers its disks at rebuilds; the engine keeps them.
            for name, atol in (("x", 1e-5), ("y", 1e-5), ("vy", 1e-3)):
                np.testing.assert_allclose(state.in_creation_order(getattr(state, name)),
                                           ref.in_creation_order(getattr(ref, name)),
                                           rtol=0, atol=atol)


def core_taps(start, cfg, gamma, nu, n_taps):
    """The numba core's measurements after each of ``n_taps`` taps from ``start``."""
    state, out = clone(start), []
    for _ in range(n_taps):
        run_tap(state, cfg, gamma, nu)
        out.append(measure(state, cfg))
    return out


def run_means(runs, key, drop):
    """Each run's mean of ``key`` ("trace" for Tr Sigma) over its taps after ``drop``."""
    def value(m):
        return m["Sigma_xx"] + m["Sigma_yy"] if key == "trace" else m[key]
    return np.array([np.mean([value(m) for m in run[drop:]]) for run in runs])


def z_score(a, b):
    """Two-sample z of the means of independent samples ``a`` and ``b``."""
    error = math.hypot(a.std(ddof=1) / math.sqrt(a.size), b.std(ddof=1) / math.sqrt(b.size))
    return (a.mean() - b.mean()) / error


@pytest.mark.slow
def test_steady_state_is_the_numba_cores_within_error_bars():
    """Twelve replicas of a 40-disk bed, 12 taps each at Gamma 2, nu 1: the mean phi and
    Tr Sigma of taps 5-12 through both engines, from the same deposits, agree within
    three standard errors.

    The taps are capped 1 sqrt(d/g) after the pulse, so the bed is measured while it
    still settles (the CPU device affords ~2e5 steps a replica here): a stationary
    process all the same, which a correct engine samples as the core does. The
    trajectories part after ~2e4 steps (rounding, amplified), so the runs are
    independent samples (a run's taps are correlated: the test is on per-run means);
    4 taps of transient are dropped. The test has teeth: the numba core at Gamma 4.9
    from the same deposits must fail it, a change of phi by ~0.05.
    """
    cfg = SimConfig().replace(system={"n_particles": 40, "width": 8.0},
                              material={"tangential": "truncated"},
                              equilibrium={"max_settle_time": 1.0})
    starts = [deposit(cfg.replace(seed=seed))[0] for seed in range(1, 13)]
    n_taps, drop = 12, 4
    engine = [[measure(state, cfg) for _, _, state in own]
              for own in run_legs([clone(s) for s in starts], cfg,
                                  [[tap_leg(cfg, 2.0, 1.0)] * n_taps] * len(starts),
                                  device=DEVICE)]
    core = [core_taps(s, cfg, 2.0, 1.0, n_taps) for s in starts]
    for key in ("phi", "trace"):
        z = z_score(run_means(engine, key, drop), run_means(core, key, drop))
        assert abs(z) < 3.0, (key, z)
    other = [core_taps(s, cfg, 4.9, 1.0, n_taps) for s in starts]
    assert abs(z_score(run_means(engine, "phi", drop), run_means(other, "phi", drop))) > 3.0


# -- tapbed sweep --device gpu -------------------------------------------------------------

SWEEP = {
    "sweep": {"gamma": [4.9], "nu": [0.5, 1.0], "runs": 1, "equilibration_taps": 1,
              "measured_taps": 1, "seed": 3},
    "base": {"system": {"n_particles": 12, "width": 4.0},
             "equilibrium": {"max_settle_time": 2.0},
             "output": {"snapshots": "none"}},
}
NAMES = ["g4.900_nu0.500_r00", "g4.900_nu1.000_r00"]


@pytest.fixture(scope="module")
def sweep_toml(tmp_path_factory):
    path = tmp_path_factory.mktemp("cfg") / "sweep.toml"
    path.write_text(tomli_w.dumps(SWEEP))
    return path


@pytest.fixture(scope="module")
def gpu_sweep(sweep_toml, tmp_path_factory):
    out = tmp_path_factory.mktemp("gpu") / "sweep"
    rc = cli.main(["sweep", str(sweep_toml), "-o", str(out), "--device", "gpu", "--quiet"])
    assert rc == 0
    return out


def test_sweep_on_the_device_writes_the_run_folders(gpu_sweep):
    table = pd.read_csv(gpu_sweep / "sweep.csv")
    assert list(table.columns[3:3 + len(TAPS_COLUMNS)]) == list(TAPS_COLUMNS)
    assert sorted(set(table.run)) == sorted(NAMES) and table.tap.tolist() == [1, 2, 1, 2]
    for name in NAMES:
        run = json.loads((gpu_sweep / name / "run.json").read_text())
        assert run["status"] == "finished" and run["taps_done"] == 2
        assert run["engine"]["backend"] == "warp" and run["deposition"]["steps"] > 0
        taps = pd.read_csv(gpu_sweep / name / "taps.csv")
        assert list(taps.columns[:len(TAPS_COLUMNS)]) == list(TAPS_COLUMNS)
        # The rows are sim.measure of the checkpoint's state, the state after the last tap.
        state, extra = State.load(gpu_sweep / name / "checkpoint.npz")
        cfg = from_dict(run["config"])
        assert taps.phi.iloc[-1] == measure(state, cfg)["phi"]
        assert taps.steps.sum() + run["deposition"]["steps"] == run["steps_total"]
    meta = json.loads((gpu_sweep / "sweep.json").read_text())
    assert meta["n_finished"] == 2 and meta["backend"] == "replicas of the batched engine"


def test_sweep_on_the_device_resumes_after_sigkill_to_the_same_bytes(
        gpu_sweep, sweep_toml, tmp_path, kill_sweep_after_first_tap):
    out = tmp_path / "killed"
    stderr = kill_sweep_after_first_tap(sweep_toml, out, timeout_s=300, device="gpu")
    notice = stderr.strip().splitlines()
    assert notice == ["tapbed: --device gpu: no CUDA GPU found, running the replicas on "
                      "Warp's CPU device (slow)"]
    done = [json.loads((out / n / "run.json").read_text())["status"] for n in NAMES
            if (out / n / "run.json").exists()]
    assert done.count("finished") < len(NAMES)
    summary = run_sweep(sweep_toml, out, progress=False, device="gpu")
    assert sorted(summary.finished) == sorted(NAMES)
    assert (out / "sweep.csv").read_bytes() == (gpu_sweep / "sweep.csv").read_bytes()
    for name in NAMES:
        taps = (gpu_sweep / name / "taps.csv").read_bytes()
        assert (out / name / "taps.csv").read_bytes() == taps


def test_a_replica_does_not_depend_on_its_slot_or_its_neighbours(gpu_sweep, sweep_toml, tmp_path):
    # One slot for two tasks: the second waits for the first's slot, runs alone, in
    # slot 0 instead of 1, and still gives the bytes of the sweep that ran both at once.
    sweep = load_sweep(sweep_toml)
    tasks = sweep.tasks()
    with replica_backend(sweep.base, tasks, slots=1) as (submit, slots):
        assert slots == 1
        futures = [submit({"name": t.name, "folder": str(tmp_path / t.name),
                           "config": t.config(sweep.base).to_dict()}) for t in tasks]
        assert [f.result(timeout=300)["status"] for f in futures] == ["finished"] * 2
    for t in tasks:
        assert (tmp_path / t.name / "taps.csv").read_bytes() == \
            (gpu_sweep / t.name / "taps.csv").read_bytes()


def test_run_folders_pass_between_the_numba_core_and_the_device(tmp_path):
    """A run of the numba core continues on the device, and that one on the numba core:
    the checkpoints are the same `sim.State`, and earlier taps are kept to the byte."""
    base = from_dict({**SWEEP["base"], "seed": 11})

    def config(taps):
        return base.replace(protocol={"segments": [{"gamma": 4.9, "nu": 0.5, "taps": taps}]})
    folder = tmp_path / "run"
    simulate(config(1), folder, progress=False)
    first = (folder / "taps.csv").read_text().splitlines()
    task = Task("run", 0, 11, config(2).protocol, 0, gamma=4.9, nu=0.5)
    with replica_backend(base, [task]) as (submit, _):
        result = submit({"name": "run", "folder": str(folder),
                         "config": config(2).to_dict()}).result(timeout=300)
    assert result["status"] == "finished" and result["taps_done"] == 2
    second = (folder / "taps.csv").read_text().splitlines()
    assert second[:2] == first and len(second) == 3
    assert json.loads((folder / "run.json").read_text())["engine"]["backend"] == "warp"
    simulate(config(3), folder, resume=True, progress=False)
    third = (folder / "taps.csv").read_text().splitlines()
    assert third[:3] == second and len(third) == 4


def test_without_warp_the_device_option_says_what_is_missing(sweep_toml, tmp_path, monkeypatch,
                                                             capsys):
    monkeypatch.setitem(sys.modules, "warp", None)
    with pytest.raises(InputError, match="needs NVIDIA Warp"):
        resolve_device()
    rc = cli.main(["sweep", str(sweep_toml), "-o", str(tmp_path / "none"), "--device", "gpu"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "pip install 'tapbed[gpu]'" in err[0]
    assert not (tmp_path / "none").exists()


def test_device_option_refuses_workers_and_snapshots(sweep_toml, tmp_path):
    with pytest.raises(InputError, match="--device gpu"):
        run_sweep(sweep_toml, tmp_path / "a", workers=2, device="gpu")
    data = json.loads(json.dumps(SWEEP))
    data["base"]["output"] = {"snapshots": "last"}
    with pytest.raises(InputError, match="snapshots"):
        run_sweep(data, tmp_path / "b", device="gpu")

