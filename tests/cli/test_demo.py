"""``tapbed demo`` end to end on the bundled sample data (slow: a live 512-disk simulation)."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from acquisition import read_run_config

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_demo_writes_the_report(tmp_path):
    out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, "-m", "tapbed", "demo", "--taps", "1", "--workers", "2",
                           "-o", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=1500)
    assert proc.returncode == 0, proc.stderr[-2000:]
    index = out / "report" / "index.html"
    assert f"report: {index}" in proc.stdout
    page = index.read_text()
    assert "computed now" in page and "bundled" in page
    # Every figure the page shows exists beside it.
    for src in re.findall(r'<img[^>]+src="([^"]+)"', page):
        assert (index.parent / src).is_file(), src
    # The sample's photos show the whole rig; each run asks for phi to its
    # window.phi_err_max. None is ok and further off its truth than that,
    # every other says why, and each run keeps most of its photos ok (its
    # steady state is the report's).
    phi = pd.read_csv(out / "experiment" / "phi.csv")
    sample = ROOT / "sample_data" / "experiment"
    for run, rows in phi.groupby("run"):
        truth = pd.read_csv(sample / run / "truth" / "phi.csv").set_index("tap")["phi"]
        limit = read_run_config(sample / run / "run.toml").window.phi_err_max
        ok = rows[rows["status"] == "ok"]
        assert (abs(ok["phi"] - truth[ok["tap"]].to_numpy()) <= limit).all(), run
        assert rows.loc[rows["status"] != "ok", "error"].str.len().gt(0).all(), run
        assert len(ok) > len(rows) / 2, run
    # One overlay per run, each of its own run, though every run has photos
    # of the same names.
    thumbs = sorted((out / "report" / "thumbnails").glob("*.png"))
    assert len(thumbs) == phi["run"].nunique() > 1
    assert len({t.read_bytes() for t in thumbs}) == len(thumbs)
    live = json.loads((out / "simulation-live" / "run.json").read_text())
    assert live["status"] == "finished" and live["config"]["system"]["n_particles"] == 512
    # One tap from a fresh deposit is no steady state: the report's states
    # come from the bundled tables alone.
    simulated = pd.read_csv(out / "report" / "tables" / "runs_simulation.csv")
    assert len(simulated) and not simulated["origin"].str.contains("simulation-live").any()
