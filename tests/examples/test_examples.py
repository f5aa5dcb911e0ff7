"""The examples run as a user runs them: a fresh Python on a small run folder."""

import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "sample_data" / "experiment" / "nu25hz_g04.0"


@pytest.mark.parametrize("taps", [(16, 17, 18)])
def test_steady_state_example_runs(tmp_path, taps):
    # Three of the sample run's photos keep the run short; the script is the
    # user's, unchanged: only its run and output folders are pointed here.
    run = tmp_path / SAMPLE.name
    (run / "images").mkdir(parents=True)
    shutil.copy(SAMPLE / "run.toml", run)
    for tap in taps:
        (photo,) = (SAMPLE / "images").glob(f"tap_{tap:06d}.*")
        shutil.copy(photo, run / "images")
    out = tmp_path / "out"
    env = {"TAPBED_RUN": str(run), "TAPBED_OUT": str(out), "MPLBACKEND": "Agg",
           "PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT), "HOME": str(tmp_path)}
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "steady_state.py")],
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    table = pd.read_csv(out / "phi.csv")
    assert table.tap.tolist() == list(taps) and (table.status == "ok").all()
    assert "over " in done.stdout and (out / "steady_state.png").stat().st_size > 1000
    # The printed mean is the steady mean of the table the script wrote.
    import compare
    state = compare.steady_state(table.phi)
    assert f"phi = {state.mean:.4f}" in done.stdout
