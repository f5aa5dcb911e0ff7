"""``tapbed process`` end to end on small run folders of synthetic photos.

Scenes: a 10 mm cell of 150 beads at 26 px/mm (0.23 MPix photos); phi is
checked to the paper's resolution, 1e-3 (see tests/imaging/test_detect.py).
"""

import json
from functools import partial

import numpy as np
import pandas as pd
import pytest
import tomli_w

from acquisition import InputError, synthetic_trace
from imaging import synthetic
from tapbed.cli import main, parse_args

RUN = {
    "cell": {"width_mm": 10.0, "height_mm": 150.0, "gap_mm": 1.15},
    "beads": {"diameter_mm": 1.0, "count": 150},
    "pulse": {"nu_hz": 30.0, "gamma": 10.0, "shape": "half-sine"},
    "window": {"margin_mm": 2.0},
    "accelerometer": {"units": "g"},
}


parse = partial(parse_args, "process", "--quiet")


@pytest.fixture
def make_run(tmp_path):
    """``make_run(name, taps=(1, 2, 3), traces=(1, 2), corrupt=(4,))`` -> (folder, truths)."""

    def make(name="run", taps=(1, 2, 3), traces=(1, 2), corrupt=(4,), style="back"):
        folder = tmp_path / name
        (folder / "images").mkdir(parents=True)
        (folder / "run.toml").write_text(tomli_w.dumps(RUN))
        truths = {}
        for tap in taps:
            x, y, z = synthetic.dense_packing(150, 10.0, seed=tap)
            image, truth = synthetic.render(x, y, 1.0, 10.0, z_mm=z, style=style,
                                            px_per_mm=26.0, seed=tap, margin_mm=2.0)
            synthetic.write_photo(folder / "images" / f"tap_{tap:04d}.png", image, truth,
                                  truth_path=tmp_path / f"{name}_truth_{tap}.json")
            truths[tap] = truth
        for tap in corrupt:
            (folder / "images" / f"tap_{tap:04d}.png").write_bytes(b"\x89PNG truncated")
        if traces:
            (folder / "accel").mkdir()
            for tap in traces:
                t, a = synthetic_trace(12.0, 25.0, seed=tap)
                np.savetxt(folder / "accel" / f"tap_{tap:04d}.csv", np.column_stack([t, a]),
                           delimiter=",", header="t_s,a", comments="")
        return folder, truths

    return make


def test_end_to_end_with_a_corrupt_photo(make_run, tmp_path, capsys):
    folder, truths = make_run()
    out = tmp_path / "out"
    args = parse(str(folder), "-o", str(out), "--workers", "2", "--overlays", "2")
    assert args.func(args) == 0
    assert "4 photos (4 processed, 0 already done), 1 with errors" in capsys.readouterr().out
    phi = pd.read_csv(out / "phi.csv", keep_default_na=False)
    assert list(phi.columns)[:9] == ["tap", "image", "gamma", "nu", "phi", "n_beads",
                                     "px_per_mm", "status", "error"]
    assert {"run", "gamma_source", "centroids"} <= set(phi.columns)
    assert phi.tap.tolist() == [1, 2, 3, 4]
    assert phi.status.tolist() == ["ok", "ok", "ok", "error"]
    assert "tap_0004.png" in phi.error[3] and "not a readable" in phi.error[3]
    # Traces at 12 g, 25 Hz for taps 1-2 (2% noise: within 5%); the commanded
    # 10 g, 30 Hz for the others.
    assert phi.gamma_source.tolist() == ["measured", "measured", "commanded", "commanded"]
    assert abs(phi.gamma[0] - 12.0) < 0.6 and abs(phi.nu[1] - 25.0) < 1.25
    assert phi.gamma[2] == 10.0 and phi.nu[3] == 30.0
    for tap, truth in truths.items():
        row = phi[phi.tap == tap].iloc[0]
        assert abs(float(row.phi) - truth["phi"]) <= 1e-3
        assert row.n_beads == 150 and row.run == "run"
        cents = pd.read_csv(out / row.centroids)
        assert list(cents.columns)[:4] == ["x_px", "y_px", "x_mm", "y_mm"]
        score = synthetic.score_detection(cents.x_px, cents.y_px, truth)
        assert score["recall"] == 1.0 and score["precision"] == 1.0
    assert (out / "centroids" / "run" / "tap_0004.csv").is_file()
    assert sorted(p.name for p in (out / "overlays" / "run").iterdir()) == ["tap_0001.png"]
    meta = json.loads((out / "process.json").read_text())
    assert meta["photos"] == 4 and meta["errors"] == 1 and "opencv" in meta["versions"]
    assert not list(out.rglob("*.tmp"))


def test_second_call_skips_what_is_done(make_run, tmp_path, capsys):
    folder, _ = make_run(traces=())
    out = tmp_path / "out"
    args = parse(str(folder), "-o", str(out), "--workers", "1")
    assert args.func(args) == 0
    first = pd.read_csv(out / "phi.csv", keep_default_na=False)
    capsys.readouterr()
    assert args.func(args) == 0
    assert "(0 processed, 4 already done)" in capsys.readouterr().out
    pd.testing.assert_frame_equal(first, pd.read_csv(out / "phi.csv", keep_default_na=False))
    # A photo replaced since (here: the corrupt one fixed) is done again.
    x, y, z = synthetic.dense_packing(150, 10.0, seed=9)
    image, _ = synthetic.render(x, y, 1.0, 10.0, z_mm=z, style="back", px_per_mm=26.0, seed=9)
    synthetic.write_photo(folder / "images" / "tap_0004.png", image, {},
                          truth_path=tmp_path / "t4.json")
    assert args.func(args) == 0
    assert "(1 processed, 3 already done), 0 with errors" in capsys.readouterr().out


def test_several_runs_share_photo_names(make_run, tmp_path):
    a, _ = make_run("a", taps=(1, 2), corrupt=(), traces=())
    b, _ = make_run("b", taps=(1,), corrupt=(), traces=(), style="ring")
    out = tmp_path / "out"
    args = parse(str(a), str(b), "-o", str(out), "--workers", "1")
    assert args.func(args) == 0
    phi = pd.read_csv(out / "phi.csv")
    assert phi.run.tolist() == ["a", "a", "b"] and phi.tap.tolist() == [1, 2, 1]
    assert (out / "centroids" / "a" / "tap_0001.csv").is_file()
    assert (out / "centroids" / "b" / "tap_0001.csv").is_file()


def test_bad_input_is_one_line_naming_the_field(make_run, tmp_path):
    folder, _ = make_run(taps=(1,), corrupt=(), traces=())
    bad = dict(RUN, cell={"width_mm": -3.0, "height_mm": 150.0, "gap_mm": 1.15})
    (folder / "run.toml").write_text(tomli_w.dumps(bad))
    args = parse(str(folder), "-o", str(tmp_path / "out"))
    with pytest.raises(InputError) as err:
        args.func(args)
    assert "run.toml" in str(err.value) and "cell.width_mm" in str(err.value)
    assert "\n" not in str(err.value)
    with pytest.raises(InputError, match="--workers"):
        args = parse(str(folder), "-o", str(tmp_path / "out"), "--workers", "0")
        args.func(args)
    with pytest.raises(InputError, match="expected a run folder"):
        args = parse(str(tmp_path / "nowhere"), "-o", str(tmp_path / "out"))
        args.func(args)


def test_through_the_tapbed_command(make_run, tmp_path, capsys):
    # The real entry point: a bad run.toml is one line on stderr, exit 2.
    folder, _ = make_run(taps=(1,), corrupt=(), traces=())
    (folder / "run.toml").write_text(tomli_w.dumps(dict(RUN, beads={"diameter_mm": 1.0})))
    capsys.readouterr()
    assert main(["process", str(folder), "-o", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "beads.count" in err and "run.toml" in err
