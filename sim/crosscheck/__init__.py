"""Cross-checks of our DEM against pymunk and closed forms, scene by scene.

The only place in the project that imports pymunk. Each scene runs in our
DEM and in pymunk, set up as closely as pymunk's rigid-body model allows
(what differs is in `sim.crosscheck._engines`), and is held against the
closed form where one exists; every row says its tolerance and why.
"""

from pathlib import Path

from ._figures import draw
from ._scenes import column, drop, incline, oblique, pile, silo
from ._table import COLUMNS, Check, SceneResult, check, format_table, to_frame

__all__ = ["COLUMNS", "Check", "SCENES", "SceneResult", "check", "column", "draw", "drop",
           "format_table", "incline", "oblique", "pile", "run_all", "silo", "to_frame"]

SCENES = {"drop": drop, "incline": incline, "column": column, "pile": pile, "silo": silo,
          "oblique": oblique}
"""The scenes by name, each a function returning a `SceneResult`."""


def run_all(out_dir=None, scenes=None, pile_kwargs=None):
    """Run the scenes; with ``out_dir``, write ``crosscheck.csv`` and a figure per scene.

    ``pile_kwargs`` overrides the pile's size (the command drops the paper's
    box, the tests a small one). Returns the list of `SceneResult`.
    """
    results = []
    for name in scenes or SCENES:
        kwargs = pile_kwargs or {} if name == "pile" else {}
        results.append(SCENES[name](**kwargs))
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        to_frame([c for r in results for c in r.checks]).to_csv(out / "crosscheck.csv",
                                                                index=False)
        for r in results:
            draw(r, out / f"{r.name.replace(' ', '_')}.png")
    return results
