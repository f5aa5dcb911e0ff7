"""benchmarks/peer_ensemble.py on run folders whose steady states are known by construction."""

import numpy as np
import pandas as pd
import pytest

from acquisition import TAPS_COLUMNS


def _run(folder, phi, settled=None, z=3.2):
    """A run folder whose taps have the given phi; Tr Sigma = 1000 phi, z constant."""
    n = len(phi)
    folder.mkdir(parents=True)
    taps = pd.DataFrame(0.0, index=range(n), columns=list(TAPS_COLUMNS))
    taps["tap"], taps["phi"], taps["z"] = np.arange(1, n + 1), phi, z
    taps["Sigma_xx"], taps["Sigma_yy"] = 400.0 * np.asarray(phi), 600.0 * np.asarray(phi)
    taps["settled"] = np.ones(n, bool) if settled is None else settled
    taps.to_csv(folder / "taps.csv", index=False)
    return folder


def test_ensemble_leaves_out_the_transient_and_capped_taps(peer_ensemble, tmp_path):
    rng = np.random.default_rng(5)
    levels = [0.84, 0.85, 0.86]
    runs = {}
    for k, level in enumerate(levels):
        phi = level + 1e-4 * rng.standard_normal(30)
        phi[:10] = 0.80               # the compaction transient, left out by skip = 10
        settled = np.ones(30, bool)
        settled[20] = False
        phi[20] = 0.99                # a capped tap, left out of the steady state
        runs[f"r{k}"] = peer_ensemble.read_run(_run(tmp_path / f"r{k}", phi, settled))
    per_run, combined, capped = peer_ensemble.ensemble(runs, skip=10)
    assert capped == (3, 90)
    for k, level in enumerate(levels):
        # 19 taps of noise 1e-4: their mean is within 5 standard errors of the level.
        assert per_run[f"r{k}"]["phi"].mean == pytest.approx(level, abs=5 * 1e-4 / 19 ** 0.5)
    phi = combined["phi"]
    assert phi.n_runs == 3
    assert phi.mean == pytest.approx(np.mean([s["phi"].mean for s in per_run.values()]))
    # The runs' levels differ far more than their own errors: the spread sets the error.
    # Each run's mean carries noise 1e-4 / sqrt(19), which moves the sd of the three
    # levels (0.01) by about as much: five times that, both ways, bounds it.
    assert phi.spread == pytest.approx(0.01, abs=5 * np.sqrt(2) * 1e-4 / 19 ** 0.5)
    assert phi.sem == pytest.approx(phi.spread / 3 ** 0.5)
    assert combined["Tr Sigma"].mean == pytest.approx(1000.0 * phi.mean)


def test_tap_by_tap_is_the_spread_over_runs_at_each_tap(peer_ensemble, tmp_path):
    runs = {name: peer_ensemble.read_run(_run(tmp_path / name, phi))
            for name, phi in {"a": [0.80, 0.82], "b": [0.82, 0.86]}.items()}
    s = peer_ensemble.tap_by_tap(runs, "phi")
    assert s["mean"].tolist() == pytest.approx([0.81, 0.84])
    assert s["sd"].tolist() == pytest.approx([0.02 / 2 ** 0.5, 0.04 / 2 ** 0.5])


def test_z_between_sets_and_figure(peer_ensemble, tmp_path, capsys):
    a = [_run(tmp_path / f"a{k}", np.full(12, 0.84 + 0.002 * k)) for k in range(3)]
    # A run still in its transient adds no steady state, and the set says so.
    a.append(_run(tmp_path / "a_new", np.full(2, 0.70)))
    b = [_run(tmp_path / f"b{k}", np.full(12, 0.85 + 0.002 * k)) for k in range(3)]
    args = ["--skip", "2", "--runs", "one"] + [str(f) for f in a] + ["--runs", "two"] \
        + [str(f) for f in b] + ["--plot", str(tmp_path / "fig.png")]
    assert peer_ensemble.main(args) == 0
    out = capsys.readouterr().out
    # Each set: sd 0.002 over 3 runs, error 0.002/sqrt(3); the means are 0.01 apart.
    z = 0.01 / np.hypot(0.002 / 3 ** 0.5, 0.002 / 3 ** 0.5)
    assert f"phi {z:+.2f}" in out
    assert "| **one, 3 of 4 runs** |" in out and "| **two, 3 runs** |" in out
    assert (tmp_path / "fig.png").stat().st_size > 0


def test_a_folder_without_taps_is_one_line_and_status_2(peer_ensemble, tmp_path, capsys):
    assert peer_ensemble.main(["--runs", "x", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: {tmp_path}: no taps.csv (expected a run folder)"
