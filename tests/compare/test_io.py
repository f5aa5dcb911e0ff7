"""Loaders: the column contract and one-line errors."""

import numpy as np
import pandas as pd
import pytest

from acquisition import InputError
from compare import load_experiment, load_simulation, simulation_series


def test_sweep_splits_constant_and_protocol_runs(make_sweep):
    data = load_simulation(make_sweep(nus=(0.5,), gammas=(5.0, 20.0), replicas=2))
    assert data.kind == "sweep"
    assert (data.taps["Tr_Sigma"] == data.taps["Sigma_xx"] + data.taps["Sigma_yy"]).all()
    constant, protocols = simulation_series(data)
    assert len(constant) == 4 and len(protocols) == 1
    assert [s.gamma for s in protocols[0]] == [4.9, 61.5, 4.9]
    assert all(s.n_equilibration == 40 for s in constant)


def test_single_run_folder(make_sweep, tmp_path):
    table = pd.read_csv(make_sweep(nus=(0.5,), gammas=(5.0,), replicas=1, history=False)
                        / "sweep.csv")
    run = tmp_path / "run"
    run.mkdir()
    table.drop(columns=["run", "replica", "measured"]).to_csv(run / "taps.csv", index=False)
    data = load_simulation(run)
    assert data.kind == "run" and data.taps["run"].unique().tolist() == ["run"]
    constant, protocols = simulation_series(data)
    assert len(constant) == 1 and not protocols


def test_missing_column_names_file_and_field(make_sweep):
    sweep = make_sweep(nus=(0.5,), gammas=(5.0,), replicas=1, history=False)
    pd.read_csv(sweep / "sweep.csv").drop(columns=["Sigma_xy"]).to_csv(sweep / "sweep.csv",
                                                                       index=False)
    with pytest.raises(InputError) as err:
        load_simulation(sweep)
    assert err.value.field == "Sigma_xy" and str(sweep / "sweep.csv") in str(err.value)


def test_not_a_simulation_folder(tmp_path):
    with pytest.raises(InputError, match="sweep.csv"):
        load_simulation(tmp_path)


def test_experiment_keeps_ok_rows_and_finds_thumbnails(make_experiment):
    data = load_experiment(make_experiment(nus=(30.0,), gammas=(5.0, 15.0), taps=20))
    assert data.n_rows == 40 and data.n_rejected == 2
    assert (data.taps["status"] == "ok").all()
    assert set(data.thumbnails) == {"run_30Hz_G5", "run_30Hz_G15"}


def test_experiment_counts_left_out_rows_by_reason(make_experiment):
    folder = make_experiment(nus=(30.0,), gammas=(5.0,), taps=10, overlays=False)
    table = pd.read_csv(folder / "phi.csv")
    assert table.loc[7, "status"] == "error"  # the fixture's one failed photo
    table.loc[[2, 3, 4], "status"] = "warning"
    table.loc[5, "gamma"] = np.nan
    table.to_csv(folder / "phi.csv", index=False)
    data = load_experiment(folder)
    assert data.rejected == {"error": 1, "no gamma/nu/phi": 1, "warning": 3}
    assert data.n_rejected == 5 and len(data.taps) == 5


def test_experiment_without_overlays(make_experiment):
    data = load_experiment(make_experiment(nus=(30.0,), gammas=(5.0,), taps=10, overlays=False))
    assert data.thumbnails == {}


def test_thumbnails_are_keyed_by_run_and_file(make_experiment):
    import matplotlib.image

    # Every run has a tap_000020.png, and one run's name begins another's.
    folder = make_experiment(nus=(30.0,), gammas=(1.0, 10.0, 15.0), taps=20, overlays=False)
    table = pd.read_csv(folder / "phi.csv")
    table["image"] = [f"tap_{tap:06d}.png" for tap in table["tap"]]
    table.to_csv(folder / "phi.csv", index=False)
    colours = {"run_30Hz_G10": (1.0, 0.0, 0.0), "run_30Hz_G15": (0.0, 0.0, 1.0)}
    for run, colour in colours.items():
        (folder / "overlays" / run).mkdir()
        matplotlib.image.imsave(folder / "overlays" / run / "tap_000020.png",
                                np.broadcast_to(colour, (30, 40, 3)).copy())
        matplotlib.image.imsave(folder / "overlays" / run / "tap_000001.png",
                                np.zeros((30, 40, 3)))
    data = load_experiment(folder)
    assert data.thumbnails == {run: folder / "overlays" / run / "tap_000020.png"
                               for run in colours}
