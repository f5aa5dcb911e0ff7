"""The DEM gives the same ``taps.csv`` bytes for the same config and seed.

``data/bitwise_<law>.csv`` are the tables of two small runs (`SCENES`), one per
tangential law, as this code wrote them. Refactoring the kernels (how state
and parameters reach them) must not change a single bit; only a change that
is meant to alter rounding (the order of a floating-point sum) may rewrite
them, with ``python tests/sim/test_bitwise.py``, and must then show on
bundled tasks that the physics it gives agrees within error bars. The run
covers deposition, taps at two (Gamma, nu), walls, friction, polydisperse
contacts and neighbour-list rebuilds.
"""

import sys
from pathlib import Path

import pytest

from sim import simulate
from sim.config import from_dict

DATA = Path(__file__).parent / "data"

SCENES = {
    "paper": {
        "seed": 11,
        "system": {"n_particles": 96, "width": 7.39},
        "material": {"tangential": "paper"},
        # A short settle cap keeps the test quick; unsettled taps are compared too.
        "equilibrium": {"max_settle_time": 6.0},
        "protocol": {"segments": [{"gamma": 4.9, "nu": 0.5, "taps": 2},
                                  {"gamma": 20.0, "nu": 1.0, "taps": 2}]},
        "output": {"snapshots": "none"},
    },
    "truncated": {
        "seed": 12,
        "system": {"n_particles": 80, "width": 6.39, "polydispersity": 0.1},
        "material": {"tangential": "truncated", "mu": 0.3},
        "equilibrium": {"max_settle_time": 6.0},
        "protocol": {"segments": [{"gamma": 8.0, "nu": 0.5, "taps": 2},
                                  {"gamma": 3.0, "nu": 1.0, "taps": 1}]},
        "output": {"snapshots": "none"},
    },
}
# The plain equilibrium rule (every disk below speed_tol), the default before the
# rattler rule: its table is the one the truncated scene had then.
SCENES["truncated_plain"] = {**SCENES["truncated"],
                             "equilibrium": {"max_settle_time": 6.0, "rattler_contacts": 0}}


def run_scene(name, folder):
    """Run scene ``name`` into ``folder``; returns the bytes of its ``taps.csv``."""
    simulate(from_dict(SCENES[name]), folder, progress=False)
    return (Path(folder) / "taps.csv").read_bytes()


@pytest.mark.parametrize("name", sorted(SCENES))
def test_taps_csv_bytes_match_the_reference(name, tmp_path):
    reference = (DATA / f"bitwise_{name}.csv").read_bytes()
    got = run_scene(name, tmp_path / "run")
    assert got == reference


if __name__ == "__main__":
    import tempfile
    for scene in sys.argv[1:] or sorted(SCENES):
        with tempfile.TemporaryDirectory() as tmp:
            (DATA / f"bitwise_{scene}.csv").write_bytes(run_scene(scene, Path(tmp) / "run"))
        print(f"wrote {DATA / f'bitwise_{scene}.csv'}")
