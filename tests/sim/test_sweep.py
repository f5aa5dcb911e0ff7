"""Sweeps: pool and Dask give the same bytes, a killed sweep resumes, failures are recorded.

The runs are tiny (24 disks, a few taps, a short settle cap): these tests are
about tasks, files and bits, not about physics.
"""

import json
import os
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import pandas as pd
import pytest
import tomli_w

import sim._sweep_run
from acquisition import InputError
from sim import TAPS_COLUMNS
from sim._sweep_config import config_diff
from sim.sweep import SweepConfig, load_sweep, run_sweep, sweep_from_dict, task_seed
from tapbed.cli import parse_args

SWEEP = {
    "sweep": {"gamma": [4.9, 10.0], "nu": [0.5], "runs": 2, "equilibration_taps": 1,
              "measured_taps": 2, "seed": 5,
              "protocols": [{"name": "history", "runs": 1,
                             "segments": [{"gamma": 4.9, "nu": 0.5, "taps": 1},
                                          {"gamma": 20.0, "nu": 0.5, "taps": 1}]}]},
    "base": {"system": {"n_particles": 24, "width": 5.0},
             "equilibrium": {"max_settle_time": 5.0}},
}
NAMES = ["g4.900_nu0.500_r00", "g4.900_nu0.500_r01", "g10.000_nu0.500_r00",
         "g10.000_nu0.500_r01", "history_r00"]


def write_toml(path, data):
    path.write_text(tomli_w.dumps(data))
    return path


parse = partial(parse_args, "sweep")


@pytest.fixture(scope="module")
def sweep_toml(tmp_path_factory):
    return write_toml(tmp_path_factory.mktemp("cfg") / "sweep.toml", SWEEP)


@pytest.fixture(scope="module")
def pool_sweep(sweep_toml, tmp_path_factory):
    out = tmp_path_factory.mktemp("pool") / "sweep"
    summary = run_sweep(sweep_toml, out, workers=2, progress=False)
    assert summary.failed == () and list(summary.finished) == NAMES
    return out


def test_sweep_csv_joins_the_runs_in_task_order(pool_sweep):
    table = pd.read_csv(pool_sweep / "sweep.csv", keep_default_na=False)
    assert list(table.columns[:4]) == ["run", "replica", "protocol", "measured"]
    assert list(table.columns[4:4 + len(TAPS_COLUMNS)]) == list(TAPS_COLUMNS)
    assert list(dict.fromkeys(table.run)) == NAMES
    grid = table[table.protocol == ""]
    assert grid.tap.tolist() == [1, 2, 3] * 4 and grid.measured.tolist() == [False, True, True] * 4
    assert grid.gamma.tolist() == [4.9] * 6 + [10.0] * 6
    history = table[table.protocol == "history"]
    assert history.gamma.tolist() == [4.9, 20.0] and history.measured.all()
    # Each run's rows are its taps.csv, to the byte.
    lines = (pool_sweep / "sweep.csv").read_text().splitlines()
    for name in NAMES:
        own = (pool_sweep / name / "taps.csv").read_text().splitlines()[1:]
        assert [line.split(",", 4)[4] for line in lines if line.startswith(name + ",")] == own
    assert not list(pool_sweep.rglob("*.tmp"))
    assert not list(pool_sweep.rglob("snapshots"))


def test_sweep_json_records_tasks_seeds_and_compute_time(pool_sweep):
    meta = json.loads((pool_sweep / "sweep.json").read_text())
    assert [t["name"] for t in meta["tasks"]] == NAMES
    assert {t["status"] for t in meta["tasks"]} == {"finished"}
    assert meta["n_finished"] == 5 and meta["n_failed"] == 0
    assert meta["compute_seconds"] == pytest.approx(sum(t["wall_seconds"] for t in meta["tasks"]))
    seeds = [t["seed"] for t in meta["tasks"]]
    assert len(set(seeds)) == 5 and seeds == [task_seed(5, n) for n in NAMES]
    run = json.loads((pool_sweep / "g10.000_nu0.500_r01" / "run.json").read_text())
    assert run["seed"] == seeds[3]
    assert run["config"]["protocol"]["segments"] == [{"gamma": 10.0, "nu": 0.5, "taps": 3}]


def test_dask_cluster_gives_the_same_bytes(pool_sweep, sweep_toml, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        summary = run_sweep(sweep_toml, tmp_path / "dask", scheduler=cluster.scheduler_address,
                            progress=False)
    assert summary.failed == ()
    assert (tmp_path / "dask" / "sweep.csv").read_bytes() == \
        (pool_sweep / "sweep.csv").read_bytes()


def test_rerun_of_a_finished_sweep_runs_nothing(pool_sweep, sweep_toml):
    runs = {n: (pool_sweep / n / "run.json").read_bytes() for n in NAMES}
    table = (pool_sweep / "sweep.csv").read_bytes()
    summary = run_sweep(sweep_toml, pool_sweep, workers=1, progress=False)
    assert list(summary.finished) == NAMES
    assert {n: (pool_sweep / n / "run.json").read_bytes() for n in NAMES} == runs
    assert (pool_sweep / "sweep.csv").read_bytes() == table


def test_sweep_killed_mid_way_resumes_to_the_same_bytes(pool_sweep, sweep_toml, tmp_path,
                                                        kill_sweep_after_first_tap):
    out = tmp_path / "killed"
    kill_sweep_after_first_tap(sweep_toml, out, workers=1)
    done = [n for n in NAMES
            if (out / n / "run.json").exists()
            and json.loads((out / n / "run.json").read_text())["status"] == "finished"]
    assert len(done) < len(NAMES)
    summary = run_sweep(sweep_toml, out, workers=2, progress=False)
    assert list(summary.finished) == NAMES
    assert (out / "sweep.csv").read_bytes() == (pool_sweep / "sweep.csv").read_bytes()
    meta = json.loads((out / "sweep.json").read_text())
    assert {t["status"] for t in meta["tasks"]} == {"finished"}


def _pool_workers(pid):
    """PIDs of the process-pool workers a driver spawned (Linux /proc)."""
    def read(path):
        try:
            return Path(path).read_text()
        except OSError:  # the process has just ended
            return ""
    children = read(f"/proc/{pid}/task/{pid}/children").split()
    return [int(c) for c in children if "spawn_main" in read(f"/proc/{c}/cmdline")]


@pytest.mark.skipif(not os.path.exists("/proc/self/task"), reason="needs Linux /proc")
def test_a_lost_worker_does_not_lose_its_task(pool_sweep, sweep_toml, tmp_path):
    """kill -9 of one pool worker mid-task: the same sweep call still finishes every task."""
    out = tmp_path / "lost"
    code = ("import sys; from sim.sweep import run_sweep; "
            "s = run_sweep(sys.argv[1], sys.argv[2], workers=2, progress=False); "
            "print(s.failed); sys.exit(1 if s.failed else 0)")
    proc = subprocess.Popen([sys.executable, "-c", code, str(sweep_toml), str(out)])
    deadline = time.time() + 120
    killed = False
    try:
        while time.time() < deadline and not killed:
            started = any((p / "checkpoint.npz").exists() for p in out.glob("g*"))
            workers = _pool_workers(proc.pid)
            if started and workers:
                os.kill(workers[0], signal.SIGKILL)
                killed = True
            elif proc.poll() is not None:
                pytest.fail("the sweep finished before a worker could be killed")
            time.sleep(0.01)
        assert killed
        assert proc.wait(timeout=300) == 0, json.loads((out / "sweep.json").read_text())["tasks"]
    finally:
        if proc.poll() is None:
            proc.kill()
    meta = json.loads((out / "sweep.json").read_text())
    assert {t["status"] for t in meta["tasks"]} == {"finished"}
    assert (out / "sweep.csv").read_bytes() == (pool_sweep / "sweep.csv").read_bytes()


def test_a_different_config_in_the_folder_is_refused(pool_sweep, tmp_path):
    other = json.loads(json.dumps(SWEEP))
    other["base"]["system"]["n_particles"] = 25
    before = (pool_sweep / "sweep.json").read_bytes()
    with pytest.raises(InputError, match=r"base\.system\.n_particles.*24.*25"):
        run_sweep(write_toml(tmp_path / "other.toml", other), pool_sweep, workers=1,
                  progress=False)
    assert (pool_sweep / "sweep.json").read_bytes() == before


def _grown(sweep):
    grown = json.loads(json.dumps(SWEEP))
    grown["sweep"].update(sweep)
    return grown


def test_a_grown_sweep_ends_as_if_started_grown(pool_sweep, tmp_path):
    """More Gamma values, runs, measured taps and protocol runs: the bytes of a fresh sweep."""
    import shutil
    grown = _grown({"gamma": [4.9, 7.0, 10.0], "runs": 3, "measured_taps": 3})
    grown["sweep"]["protocols"][0]["runs"] = 2
    path = write_toml(tmp_path / "grown.toml", grown)
    direct = run_sweep(path, tmp_path / "direct", workers=2, progress=False)
    assert direct.failed == () and len(direct.finished) == 11
    out = tmp_path / "grown"
    shutil.copytree(pool_sweep, out)
    summary = run_sweep(path, out, workers=2, progress=False)
    assert summary.finished == direct.finished
    assert (out / "sweep.csv").read_bytes() == (tmp_path / "direct" / "sweep.csv").read_bytes()
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["config"] == json.loads((tmp_path / "direct" / "sweep.json").read_text())["config"]


@pytest.mark.parametrize("sweep, field", [
    ({"gamma": [4.9]}, r"sweep\.gamma.*\[10\.0\] missing"),
    ({"measured_taps": 1}, r"sweep\.measured_taps.*at least 2"),
    ({"runs": 101}, r"sweep\.runs.*rename the task folders"),
    ({"equilibration_taps": 2}, r"sweep\.equilibration_taps.*the same value"),
    ({"protocols": []}, r"sweep\.protocols\.history.*the protocol kept"),
])
def test_a_sweep_that_does_not_only_grow_is_refused(pool_sweep, tmp_path, sweep, field):
    before = (pool_sweep / "sweep.json").read_bytes()
    with pytest.raises(InputError, match=field) as err:
        run_sweep(write_toml(tmp_path / "other.toml", _grown(sweep)), pool_sweep, workers=1,
                  progress=False)
    assert "a sweep can only grow" in str(err.value)
    assert (pool_sweep / "sweep.json").read_bytes() == before


def test_a_folder_that_is_not_a_sweep_is_refused(sweep_toml, tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="no sweep.json"):
        run_sweep(sweep_toml, tmp_path, workers=1, progress=False)


def test_a_failing_task_is_recorded_and_the_rest_done(tmp_path, capsys):
    data = {"sweep": {"gamma": [4.9, 1.0e6], "nu": [0.5], "runs": 1, "equilibration_taps": 0,
                      "measured_taps": 1, "seed": 2},
            "base": SWEEP["base"]}
    # Gamma 1e6 presses the bed into the floor by far more than max_overlap in one step.
    args = parse(str(write_toml(tmp_path / "s.toml", data)), "-o", str(tmp_path / "out"),
                 "--workers", "2", "--quiet")
    assert args.func(args) == 1
    printed = capsys.readouterr().out
    assert "2 tasks: 1 finished, 1 failed" in printed
    assert "g1000000.000_nu0.500_r00: BlowUpError" in printed
    meta = json.loads((tmp_path / "out" / "sweep.json").read_text())
    failed = meta["tasks"][1]
    assert failed["name"] == "g1000000.000_nu0.500_r00" and failed["status"] == "failed"
    assert failed["error"].startswith("BlowUpError: tap 1")
    table = pd.read_csv(tmp_path / "out" / "sweep.csv")
    assert set(table.run) == {"g4.900_nu0.500_r00"} and "protocol" not in table.columns


def test_cli_takes_workers_or_scheduler_not_both(sweep_toml, tmp_path):
    with pytest.raises(SystemExit):
        parse(str(sweep_toml), "-o", str(tmp_path), "--workers", "2",
              "--scheduler", "tcp://127.0.0.1:8786")
    with pytest.raises(InputError, match="--workers"):
        run_sweep(sweep_toml, tmp_path / "w", workers=0, progress=False)


def test_unreachable_scheduler_is_an_input_error(sweep_toml, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(sim._sweep_run, "DASK_CONNECT_SECONDS", 0.5)
    with pytest.raises(InputError, match="cannot reach a Dask scheduler"):
        run_sweep(sweep_toml, tmp_path / "never", scheduler="tcp://127.0.0.1:9", progress=False)
    assert not (tmp_path / "never").exists()


def test_task_seeds_depend_on_the_task_only():
    small = sweep_from_dict({**SWEEP, "sweep": {**SWEEP["sweep"], "gamma": [10.0]}})
    big = sweep_from_dict(SWEEP)
    seeds = {t.name: t.seed for t in big.tasks()}
    assert all(seeds[t.name] == t.seed for t in small.tasks())
    assert task_seed(5, "history_r00") != task_seed(6, "history_r00")


def test_base_defaults_to_no_snapshots_unless_it_asks():
    assert sweep_from_dict(SWEEP).base.output.snapshots == "none"
    asked = {**SWEEP, "base": {**SWEEP["base"], "output": {"snapshots": "last"}}}
    assert sweep_from_dict(asked).base.output.snapshots == "last"


@pytest.mark.parametrize("change, field", [
    ({"sweep": {"gama": [1.0]}}, r"sweep\.gama: unknown key \(did you mean 'gamma'\?\)"),
    ({"sweep": {"nu": [0.5, -1.0]}}, r"sweep\.nu\[1\]: expected a number > 0"),
    ({"sweep": {"gamma": [4.9, 4.9]}}, r"sweep\.gamma: expected distinct values"),
    ({"sweep": {"runs": 0}}, r"sweep\.runs: expected an integer >= 1"),
    ({"sweep": {"measured_taps": None}}, r"sweep\.measured_taps: missing"),
    ({"sweep": {"protocols": [{"name": "2x", "segments": [{"gamma": 1, "nu": 1, "taps": 1}]}]}},
     r"sweep\.protocols\[0\]\.name: expected a name"),
    ({"sweep": {"protocols": [{"name": "h", "segments": [{"gamma": 1, "nu": 0, "taps": 1}]}]}},
     r"sweep\.protocols\[0\]\.segments\[0\]"),
    ({"base": {"seed": 3}}, r"base\.seed: not allowed in a sweep"),
    ({"base": {"system": {"width": 1.0}}}, r"base\.system\.width: expected a box width"),
    ({"base": {"sytem": {}}}, r"base\.sytem: unknown key \(did you mean 'system'\?\)"),
])
def test_bad_sweep_configs_name_the_file_and_field(tmp_path, change, field):
    data = json.loads(json.dumps(SWEEP))
    for table, values in change.items():
        for key, value in values.items():
            if value is None:
                del data[table][key]
            else:
                data[table][key] = value
    path = write_toml(tmp_path / "bad.toml", data)
    with pytest.raises(InputError, match=r"bad\.toml: " + field):
        load_sweep(path)


def test_sweep_config_needs_some_task():
    with pytest.raises(InputError, match="sweep: expected a grid"):
        SweepConfig()


def test_config_diff_names_the_first_differing_key():
    assert config_diff({"a": {"b": 1, "c": [1]}}, {"a": {"b": 1, "c": [1]}}) is None
    assert config_diff({"a": {"b": 1, "c": [1]}}, {"a": {"b": 1, "c": [2]}}) == ("a.c", [1], [2])
    assert config_diff({"a": 1}, {"a": 1, "z": 0}) == ("z", None, 0)


@pytest.mark.parametrize("name", ["sweep_nu0.5", "sweep_nu1.0", "history", "history_paper"])
def test_the_bundled_configs_are_those_their_tables_were_made_with(name):
    # A user who runs the README's tapbed sweep command on a bundled folder must
    # get the sweep that made it, not a refusal because a default has changed since.
    root = Path(__file__).resolve().parents[2] / "sample_data" / "simulation"
    folder = root / name.removeprefix("sweep_")
    config = load_sweep(root / f"{name}.toml").to_dict()
    assert sim._sweep_run._previous(folder, config)["config"]["sweep"] == config["sweep"]
