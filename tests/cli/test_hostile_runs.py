"""Hostile run folders and flags through the ``tapbed`` command: one line, exit 2, no traceback.

Each row builds an input a careless user (or a broken disk) gives, runs the
real entry point (`tapbed.cli.main`) in this process, and checks the status,
that stderr is one line naming the file, flag or key, and that nothing was
written. A traceback would fail the test by escaping ``main``.
"""

import pandas as pd
import pytest
import tomli_w

from tapbed.cli import main

RUN = {
    "cell": {"width_mm": 10.0, "height_mm": 150.0, "gap_mm": 1.15},
    "beads": {"diameter_mm": 1.0, "count": 150},
    "pulse": {"nu_hz": 30.0, "gamma": 10.0, "shape": "half-sine"},
    "window": {"margin_mm": 2.0},
}


def run_folder(root, photos=(1, 2)):
    """A run folder with tiny stand-in photos (these rows fail before any is read)."""
    folder = root / "run"
    (folder / "images").mkdir(parents=True)
    (folder / "run.toml").write_text(tomli_w.dumps(RUN))
    for tap in photos:
        (folder / "images" / f"tap_{tap:04d}.png").write_bytes(b"\x89PNG stand-in")
    return folder


def processed(root, taps=3):
    """A processed experiment folder: two runs of ``taps`` usable photos each."""
    folder = root / "exp"
    folder.mkdir()
    rows = [{"tap": t, "image": f"tap_{t:04d}.png", "gamma": g, "nu": 30.0,
             "phi": 0.80 + 0.001 * t, "n_beads": 150, "px_per_mm": 26.0, "status": "ok",
             "error": "", "run": f"g{g:g}"} for g in (5.0, 10.0) for t in range(1, taps + 1)]
    pd.DataFrame(rows).to_csv(folder / "phi.csv", index=False)
    return folder


def no_images(root):
    folder = run_folder(root, photos=())
    (folder / "images").rmdir()
    return ["process", str(folder)], [str(folder), "images/: missing"]


def empty_images(root):
    folder = run_folder(root, photos=())
    return ["process", str(folder)], [str(folder), "images/: no photos"]


def dangling_link(root):
    folder = run_folder(root, photos=())
    (folder / "images" / "tap_0001.png").symlink_to(root / "unmounted" / "tap_0001.png")
    return ["process", str(folder)], [str(folder), "tap_0001.png (a link to", "does not exist"]


def folder_named_like_a_photo(root):
    folder = run_folder(root, photos=())
    (folder / "images" / "tap_0001.png").mkdir()
    return ["process", str(folder)], [str(folder), "tap_0001.png (a folder, not a photo)"]


def run_missing(root):
    return ["process", str(root / "nowhere")], [str(root / "nowhere"), "expected a run folder"]


def no_workers(root):
    return ["process", str(run_folder(root)), "--workers", "0"], ["--workers", ">= 1"]


def negative_overlays(root):
    return ["process", str(run_folder(root)), "--overlays", "-1"], ["--overlays"]


def transient_as_long_as_a_run(root):
    exp = processed(root, taps=3)
    return ["report", "--exp", str(exp), "--transient", "3"], [
        "--transient", "leaves no taps", str(exp)]


def transient_longer_than_a_run(root):
    exp = processed(root, taps=3)
    return ["report", "--exp", str(exp), "--transient", "1000"], ["--transient", "leaves no taps"]


def negative_transient(root):
    return ["report", "--exp", str(processed(root)), "--transient", "-1"], ["--transient"]


def not_a_processed_folder(root):
    (root / "empty").mkdir()
    return ["report", "--exp", str(root / "empty")], [str(root / "empty"), "phi.csv"]


def inspect_missing_run(root):
    return ["inspect", str(root / "nowhere")], [str(root / "nowhere"), "expected a run folder"]


ROWS = [no_images, empty_images, dangling_link, folder_named_like_a_photo, run_missing,
        no_workers, negative_overlays, transient_as_long_as_a_run, transient_longer_than_a_run,
        negative_transient, not_a_processed_folder, inspect_missing_run]


@pytest.mark.parametrize("row", ROWS, ids=[r.__name__ for r in ROWS])
def test_hostile_input_is_one_line_and_exit_2(row, tmp_path, capsys):
    argv, words = row(tmp_path)
    out = tmp_path / "out"
    flag = "--out" if argv[0] == "report" else "--output"
    capsys.readouterr()
    assert main([*argv, flag, str(out)] + (["--quiet"] if argv[0] == "process" else [])) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith(f"tapbed {argv[0]}: error: "), err
    for word in words:
        assert word in err, (word, err)
    assert not out.exists()  # refused before anything was written


def test_an_interrupted_process_is_one_line_and_exit_130(tmp_path, capsys, monkeypatch):
    import imaging

    def interrupted(path, config):
        raise KeyboardInterrupt

    monkeypatch.setattr(imaging, "process_photo", interrupted)
    folder = run_folder(tmp_path)
    out = tmp_path / "out"
    assert main(["process", str(folder), "-o", str(out), "--workers", "1", "--quiet"]) == 130
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "interrupted" in err and "resume" in err, err
    phi = pd.read_csv(out / "phi.csv", keep_default_na=False)
    assert phi.status.tolist() == ["error", "error"]
    assert all("not processed (interrupted)" in e for e in phi.error)
    assert not list(out.glob("photos/*/*.json"))  # an interruption is no photo's result
