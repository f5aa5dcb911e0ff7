"""The report renders: every figure loads in headless Chromium, tables sit behind figures."""

import os
import re
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

from acquisition import InputError
from compare import build_report
from tapbed.cli import parse_args

CHROMIUM = shutil.which("chromium")
# CI installs Chromium (.ci/run): there a missing browser is a failure, not a skip.
if CHROMIUM is None and os.environ.get("CI"):
    raise RuntimeError("CI must have headless chromium for the report tests (Debian package "
                       "chromium)")


@pytest.fixture
def report(make_sweep, make_experiment, tmp_path):
    sweep = make_sweep(nus=(0.5, 1.0), replicas=2, measured=80)
    exp = make_experiment(nus=(30.0,), taps=100)
    return build_report([exp], [sweep], tmp_path / "report", n_boot=50,
                        notes=["the companion simulation was computed now"],
                        labels={sweep: "bundled with tapbed"})


def test_every_figure_has_its_table(report):
    names = {f.name for f in report.figures}
    for expected in ("exp_phi_vs_gamma", "exp_delta_phi_vs_gamma", "exp_phi_histograms",
                     "exp_phi_vs_tap", "sim_phi_vs_gamma", "sim_delta_phi_vs_phi",
                     "sim_sigma_vs_gamma", "sim_trace_vs_gamma", "sim_Sigma_vs_trace",
                     "sim_delta_trace", "sim_phi_vs_trace", "sim_history_sweep_history",
                     "compare_rescaled"):
        assert expected in names
    for f in report.figures:
        assert f.png.stat().st_size > 1000
        assert len(pd.read_csv(f.csv)) > 0, f.name
    claims = pd.read_csv(report.tables["claims"])
    assert set(claims.columns) >= {"claim", "verdict", "evidence", "missing", "rule"}


def test_page_names_provenance_and_needs_no_network(report):
    page = report.index.read_text()
    assert "bundled with tapbed" in page
    assert "the companion simulation was computed now" in page
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", page)


@pytest.mark.skipif(CHROMIUM is None, reason="needs headless chromium (Debian package chromium)")
def test_every_image_loads_in_chromium(report, tmp_path):
    # The page's own script marks each image with data-loaded after the load event.
    dom = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         f"--user-data-dir={tmp_path / 'chromium'}", "--virtual-time-budget=10000", "--dump-dom",
         report.index.as_uri()], capture_output=True, text=True, timeout=120, check=True).stdout
    n_img = len(re.findall(r"<img ", dom))
    assert n_img >= len(report.figures)
    assert dom.count('data-loaded="yes"') == n_img
    assert 'data-loaded="no"' not in dom


def test_broken_image_is_caught(report, tmp_path):
    """The check above has teeth: a figure removed from disk is reported as not loaded."""
    if CHROMIUM is None:
        pytest.skip("needs headless chromium")
    report.figures[0].png.unlink()
    dom = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
         f"--user-data-dir={tmp_path / 'chromium2'}", "--virtual-time-budget=10000",
         "--dump-dom", report.index.as_uri()],
        capture_output=True, text=True, timeout=120, check=True).stdout
    assert dom.count('data-loaded="no"') == 1


def test_command_writes_the_report(make_sweep, tmp_path, capsys):
    sweep = make_sweep(nus=(0.5,), gammas=(5.0, 14.0, 38.0), replicas=1, measured=60,
                       history=False)
    args = parse_args("report", "--sim", str(sweep), "-o", str(tmp_path / "r"),
                      "--bootstrap", "20", "--note", "hello")
    assert args.func(args) == 0
    assert (tmp_path / "r" / "index.html").exists()
    assert "report written" in capsys.readouterr().out


def test_command_bad_input(tmp_path):
    args = parse_args("report", "-o", str(tmp_path / "r"))
    with pytest.raises(InputError, match="--exp/--sim"):
        args.func(args)
    args = parse_args("report", "--exp", str(tmp_path), "-o", str(tmp_path / "r"))
    with pytest.raises(InputError, match="phi.csv"):
        args.func(args)


def test_a_run_still_relaxing_is_named(make_sweep, tmp_path):
    sweep = make_sweep(nus=(0.5,), gammas=(5.0, 14.0, 38.0), replicas=2, measured=100,
                       history=False)
    table = pd.read_csv(sweep / "sweep.csv")
    # A slow compaction of ~5 Delta phi (0.004 at Gamma 14) over one run's measured taps.
    slow = (table["run"] == "g14_nu0.5_r1") & table["measured"]
    table.loc[slow, "phi"] += 0.02 * np.linspace(0.0, 1.0, int(slow.sum()))
    table.to_csv(sweep / "sweep.csv", index=False)
    rep = build_report([], [sweep], tmp_path / "r", n_boot=0)
    drift = [n for n in rep.notes if "still drift" in n]
    assert len(drift) == 1 and "1 of 6 runs" in drift[0] and "g14_nu0.5_r1" in drift[0]
    runs = pd.read_csv(rep.tables["runs_simulation"])
    assert (runs.set_index("run")["phi_drift"].abs() > 3).to_dict() == {
        r: r == "g14_nu0.5_r1" for r in runs["run"]}


def test_protocol_runs_of_the_same_name_in_two_folders_stay_apart(make_sweep, tmp_path):
    small = dict(nus=(0.5,), gammas=(5.0, 14.0, 38.0), replicas=1, measured=60)
    short, full = make_sweep(name="short", **small), make_sweep(name="full", seed=3, **small)
    rep = build_report([], [short, full], tmp_path / "r", n_boot=0)
    assert {"sim_history_short_history", "sim_history_full_history"} <= {
        f.name for f in rep.figures}
    segments = pd.read_csv(rep.tables["history_segments"])
    assert segments.groupby("origin").size().to_dict() == {str(short): 3, str(full): 3}
