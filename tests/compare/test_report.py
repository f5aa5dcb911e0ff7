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


def test_thumbnails_of_runs_sharing_photo_names_differ(make_experiment, tmp_path):
    import matplotlib.image

    folder = make_experiment(nus=(30.0,), gammas=(5.0, 15.0), taps=30, overlays=False)
    table = pd.read_csv(folder / "phi.csv")
    table["image"] = [f"tap_{tap:06d}.png" for tap in table["tap"]]
    table.to_csv(folder / "phi.csv", index=False)
    runs = sorted(table["run"].unique())
    for k, run in enumerate(runs):
        (folder / "overlays" / run).mkdir()
        picture = np.zeros((30, 40, 3))
        picture[..., k] = 1.0
        matplotlib.image.imsave(folder / "overlays" / run / "tap_000030.png", picture)
    rep = build_report([folder], [], tmp_path / "r", n_boot=0)
    thumbs = sorted((tmp_path / "r" / "thumbnails").iterdir())
    assert len(thumbs) == len(runs) == 2
    assert thumbs[0].read_bytes() != thumbs[1].read_bytes()
    page = rep.index.read_text()
    assert all(f"alt='overlay of {run}'" in page for run in runs)


def test_a_transient_that_leaves_no_taps_is_refused(make_experiment, make_sweep, tmp_path):
    # The experiment's runs have 30 photos, one failed (make_experiment): 29 usable taps.
    exp = make_experiment(nus=(30.0,), gammas=(5.0, 15.0), taps=30)
    sweep = make_sweep(nus=(0.5,), gammas=(5.0, 14.0, 38.0), replicas=1, measured=60,
                       history=False)
    out = tmp_path / "r"
    for transient in (29, 30, 500):
        for exps, sims in (([exp], []), ([exp], [sweep])):
            with pytest.raises(InputError) as err:
                build_report(exps, sims, out, transient=transient, n_boot=0)
            text = str(err.value)
            assert "--transient" in text and "leaves no taps" in text and str(exp) in text
            assert "\n" not in text
            assert not out.exists()  # rejected: nothing written
    # One tap fewer than the shortest run leaves that run a tap: a report.
    build_report([exp], [sweep], out, transient=28, n_boot=0)
    assert (out / "index.html").is_file()


def test_a_rejected_report_leaves_nothing(make_sweep, tmp_path):
    sweep = make_sweep(nus=(0.5,), gammas=(5.0, 14.0, 38.0), replicas=1, measured=60,
                       history=False)
    out = tmp_path / "new" / "report"
    with pytest.raises(InputError, match="phi.csv"):
        build_report([tmp_path], [sweep], out, n_boot=0)
    assert not (tmp_path / "new").exists()  # not even the folder above the report


def test_a_report_killed_while_rewriting_keeps_whole_files(make_sweep, tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    sweep = make_sweep(nus=(0.5,), gammas=(5.0, 14.0, 38.0), replicas=1, measured=60,
                       history=False)
    out = tmp_path / "r"
    build_report([], [sweep], out, n_boot=0)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    real = Figure.savefig
    calls = []

    def dies_half_way(self, fname, **kw):
        # Writes part of the picture, then the process "dies" (here: raises).
        calls.append(fname)
        if len(calls) == 3:
            with open(fname, "wb") as fh:
                fh.write(b"\x89PNG\r\n\x1a\n half")
            raise KeyboardInterrupt
        return real(self, fname, **kw)

    monkeypatch.setattr(Figure, "savefig", dies_half_way)
    with pytest.raises(KeyboardInterrupt):
        build_report([], [sweep], out, n_boot=0)
    after = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert set(after) == set(before)  # no temporary file left either
    for path, data in after.items():
        if path.suffix == ".png":
            assert data == before[path], path


def test_a_report_rewritten_from_other_data_keeps_nothing_of_the_old(make_experiment, make_sweep,
                                                                       tmp_path):
    exp = make_experiment(nus=(30.0,), gammas=(5.0, 15.0), taps=30)
    sweep = make_sweep(nus=(0.5,), gammas=(5.0, 14.0, 38.0), replicas=1, measured=60,
                       history=False)
    out = tmp_path / "r"
    first = build_report([exp], [sweep], out, n_boot=0)
    assert any(f.name.startswith("exp_") for f in first.figures)
    assert len(list((out / "thumbnails").iterdir())) == 2
    (out / "tables" / "my_notes.txt").write_text("not the report's")
    second = build_report([], [sweep], out, n_boot=0)
    kept = {p.name for p in out.rglob("*") if p.is_file()}
    written = {p.name for p in second.tables.values()} | {
        p.name for f in second.figures for p in (f.png, f.csv)}
    assert kept == written | {"index.html", "report.json", "my_notes.txt"}
    assert not any(name.startswith(("exp_", "states_experiment")) for name in kept)
