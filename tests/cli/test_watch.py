"""``tapbed watch`` follows a run folder that a played rig writes at 2 taps per second."""

import json
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

import compare
from tapbed.cli import main

SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "experiment" / "nu25hz_g04.0"


def _rig(run, taps, period=0.5):
    """Write the sample run's photos and traces into ``run`` as a rig does, one tap a period.

    Each photo is written in two parts with a pause between, as a camera's
    file grows on disk, and its trace after it; the last tap has no trace
    (its photo is complete once its size stays put).
    """
    for tap in taps:
        start = time.monotonic()
        (photo,) = (SAMPLE / "images").glob(f"tap_{tap:06d}.*")
        data = photo.read_bytes()
        with open(run / "images" / photo.name, "wb") as fh:
            fh.write(data[: len(data) // 2])
            fh.flush()
            time.sleep(0.05)
            fh.write(data[len(data) // 2:])
        if tap != taps[-1]:
            shutil.copy(SAMPLE / "accel" / f"tap_{tap:06d}.csv", run / "accel")
        time.sleep(max(0.0, period - (time.monotonic() - start)))


def _watch(run, out, *extra):
    return subprocess.Popen([sys.executable, "-m", "tapbed", "watch", str(run), "-o", str(out),
                             "--interval", "0.1", *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _tells_the_truth(out):
    """watch.json against the steady state of the phi.csv beside it, as compare computes it."""
    doc = json.loads((out / "watch.json").read_text())
    table = pd.read_csv(out / "phi.csv")
    ok = table[table.status == "ok"]
    st = compare.steady_state(ok.phi)
    assert doc["taps"] == len(table) and doc["ok"] == len(ok)
    assert doc["last_tap"] == table.tap.iloc[-1]
    assert (doc["transient"], doc["n_steady"]) == (st.transient, st.n)
    assert doc["steady_since_tap"] == ok.tap.iloc[st.transient]
    assert doc["mean"] == pytest.approx(st.mean, rel=1e-12)
    assert doc["sem"] == pytest.approx(st.sem, rel=1e-12)
    assert doc["tau_int"] == pytest.approx(st.tau_int, rel=1e-12)
    return doc, table


@pytest.mark.slow
def test_watch_follows_a_rig_and_writes_what_process_writes(tmp_path):
    run, out = tmp_path / "nu25hz_g04.0", tmp_path / "watch"
    (run / "images").mkdir(parents=True)
    (run / "accel").mkdir()
    shutil.copy(SAMPLE / "run.toml", run)
    taps = sorted(int(p.stem.split("_")[1]) for p in (SAMPLE / "images").glob("tap_*"))

    first = _watch(run, out, "--target-taps", "4")
    time.sleep(2.0)  # watch is up and sees an empty folder first
    rig = threading.Thread(target=_rig, args=(run, taps))
    rig.start()
    try:
        # The steady signal: status 0 once 4 steady taps are in.
        stdout, stderr = first.communicate(timeout=240)
        assert first.returncode == 0, stderr
        assert "target reached" in stdout
        doc, table = _tells_the_truth(out)
        assert doc["state"] == "reached" and doc["reached"] and doc["n_steady"] >= 4
        assert doc["forecast"]["taps"] == 0 and len(table) < len(taps)  # the rig goes on
        lines = [ln for ln in stdout.splitlines() if ln.startswith("tap ")]
        assert [int(ln.split()[1]) for ln in lines] == table.tap.tolist()  # one line per tap
        page = (out / "watch.html").read_text()
        assert "<meta http-equiv=\"refresh\"" in page and "<polyline" in page
        # The page shows the latest photo's overlay, and only that one is kept.
        latest = f"overlays/{run.name}/tap_{table.tap.iloc[-1]:06d}.png"
        assert doc["overlay"] == latest and f'src="{latest}"' in page
        assert [p.name for p in (out / "overlays" / run.name).iterdir()] == [Path(latest).name]

        # Started again it resumes; a Ctrl-C stops it cleanly; a third one finishes.
        second = _watch(run, out)
        # Two taps more than the first saw, unless the rig has fewer left (a slow first
        # watch under load leaves few); a watch that dies or stalls fails, never hangs.
        wanted, deadline = min(len(table) + 2, len(taps)), time.monotonic() + 240
        while json.loads((out / "watch.json").read_text())["taps"] < wanted:
            assert second.poll() is None, second.communicate()[1]
            assert time.monotonic() < deadline, "the resumed watch took no new tap in 240 s"
            time.sleep(0.1)
        second.send_signal(signal.SIGINT)
        stdout, stderr = second.communicate(timeout=60)
        assert second.returncode == 130, stderr
        assert "resumed" in stdout and json.loads((out / "watch.json").read_text())[
            "state"] == "stopped"
    finally:
        rig.join()
    # Polling, as on a network share.
    third = _watch(run, out, "--idle-exit", "3", "--target-err", "1e-9", "--poll")
    stdout, stderr = third.communicate(timeout=240)
    assert third.returncode == 1, stderr  # idle before an impossible target
    doc, table = _tells_the_truth(out)
    assert doc["state"] == "idle" and not doc["reached"] and table.tap.tolist() == taps
    assert table.gamma_source.tolist() == ["measured"] * (len(taps) - 1) + ["commanded"]
    assert doc["forecast"]["err_taps"] > 0 and doc["taps_per_s"] == pytest.approx(2.0, rel=0.25)

    # Byte for byte what tapbed process writes for the finished folder.
    assert main(["process", str(run), "-o", str(tmp_path / "process"), "--workers", "1",
                 "--quiet"]) == 0
    assert (out / "phi.csv").read_bytes() == (tmp_path / "process" / "phi.csv").read_bytes()


def test_bad_options_and_folders(tmp_path, capsys):
    assert main(["watch", str(tmp_path / "none"), "-o", str(tmp_path / "o")]) == 2
    assert "expected a run folder" in capsys.readouterr().err
    assert main(["watch", str(SAMPLE), "-o", str(tmp_path / "o"), "--target-err", "-1"]) == 2
    assert "--target-err" in capsys.readouterr().err
