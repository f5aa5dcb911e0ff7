"""acquisition: what was done to the bed and what the rig recorded.

The ground floor of tapbed: run folders and their ``run.toml``, tap protocols
shared with the simulation, accelerometer traces turned into per-tap Gamma and
nu, and the cell and window geometry (the exact disk-rectangle area) that both
`sim` and `imaging` measure the packing fraction with. It imports no other
tapbed package.
"""

from .errors import InputError
from .geometry import disk_rectangle_area, window_packing_fraction
from .protocol import Protocol, Segment, to_lab_nu, to_sim_nu

__all__ = [
    "InputError",
    "Protocol",
    "Segment",
    "disk_rectangle_area",
    "to_lab_nu",
    "to_sim_nu",
    "window_packing_fraction",
]
