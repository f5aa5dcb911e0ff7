"""sim: our 2D soft-disk DEM of the paper's tapped bed (numba).

Units: disk diameter ``d``, disk mass ``m``, gravity ``g``; time in
``sqrt(d/g)``. The contact law is in `sim.contact`, the time loop in
`sim.integrate`; a run is `simulate(SimConfig(...), out_dir)`.
"""

from .config import SimConfig, load_config, stable_dt
from .measure import measure
from .run import TAPS_COLUMNS, simulate
from .state import State
from .tap import BlowUpError, deposit, run_tap, warm_up
from .sweep import SweepConfig, load_sweep, run_sweep

__all__ = ["BlowUpError", "SimConfig", "State", "SweepConfig", "TAPS_COLUMNS", "deposit",
           "load_config", "load_sweep", "measure", "run_sweep", "run_tap", "simulate",
           "stable_dt", "warm_up"]
