"""sim: our 2D soft-disk DEM of the paper's tapped bed (numba).

Units: disk diameter ``d``, disk mass ``m``, gravity ``g``; time in
``sqrt(d/g)``. The contact law is in `sim.contact`, a tap in `sim.tap`;
a run is `simulate(SimConfig(...), out_dir)`. The compiled kernels
(`sim._verlet`, `sim._forces`, `sim._neighbours`) take the typed bundles of
`sim._bundles`.
"""

from .config import (Deposition, Equilibrium, Integration, Material, Output, SimConfig, System,
                     load_config, stable_dt)
from .measure import measure
from .run import TAPS_COLUMNS, simulate
from .state import State
from .tap import BlowUpError, deposit, run_tap, warm_up
from .sweep import SweepConfig, load_sweep, run_sweep

__all__ = ["BlowUpError", "Deposition", "Equilibrium", "Integration", "Material", "Output",
           "SimConfig", "State", "SweepConfig", "System", "TAPS_COLUMNS", "deposit",
           "load_config", "load_sweep", "measure", "run_sweep", "run_tap", "simulate",
           "stable_dt", "warm_up"]
