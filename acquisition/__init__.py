"""acquisition: what was done to the bed and what the rig recorded.

The ground floor of tapbed: run folders and their ``run.toml``, tap protocols
shared with the simulation, accelerometer traces turned into per-tap Gamma and
nu, and the cell and window geometry (the exact disk-rectangle area) that both
`sim` and `imaging` measure the packing fraction with. It imports no other
tapbed package. Every config of tapbed is read through its one TOML layer
(`read_toml` and the checkers beside it), so bad input reads the same everywhere.
"""

from ._io import atomic_path, atomic_write
from ._camera import CameraModel, read_camera_model, write_camera_model
from ._config import (
    AccelerometerConfig,
    BeadsConfig,
    CameraConfig,
    CellConfig,
    PulseConfig,
    RunConfig,
    VideoConfig,
    WindowConfig,
    corners_problem,
    read_run_config,
    write_run_config,
)
from ._toml import (
    check_choice,
    check_integer,
    check_number,
    describe,
    did_you_mean,
    read_toml,
    require,
    unknown_keys,
)
from ._versions import package_version, source_digest, versions
from ._interrupt import sigint_deferred
from ._parent import ignore_sigint_and_watch_parent, watch_parent
from ._frames import (STACK_SUFFIXES, VIDEO_SUFFIXES, Frame, frame_address, image_stem,
                      resolve_frames)
from ._tables import CENTROID_COLUMNS, PHI_COLUMNS, TAPS_COLUMNS
from ._run import IMAGE_SUFFIXES, RunFolder, load_run, tap_number
from ._trace import PULSE_COLUMNS, Pulse, analyze_trace, from_g, measure_pulses, read_trace, to_g
from .errors import InputError
from .geometry import disk_rectangle_area, window_packing_fraction
from .protocol import (
    G_MM_PER_S2,
    Protocol,
    Segment,
    amplitude,
    gamma_from_amplitude,
    to_lab_amplitude,
    to_lab_nu,
    to_sim_amplitude,
    to_sim_nu,
)
from .synthetic import synthetic_trace

__all__ = [
    "G_MM_PER_S2",
    "atomic_path",
    "atomic_write",
    "IMAGE_SUFFIXES",
    "CENTROID_COLUMNS",
    "PHI_COLUMNS",
    "TAPS_COLUMNS",
    "PULSE_COLUMNS",
    "AccelerometerConfig",
    "BeadsConfig",
    "CameraConfig",
    "CameraModel",
    "CellConfig",
    "Frame",
    "InputError",
    "Protocol",
    "Pulse",
    "PulseConfig",
    "RunConfig",
    "RunFolder",
    "STACK_SUFFIXES",
    "Segment",
    "VideoConfig",
    "WindowConfig",
    "amplitude",
    "analyze_trace",
    "check_choice",
    "check_integer",
    "check_number",
    "corners_problem",
    "describe",
    "did_you_mean",
    "disk_rectangle_area",
    "frame_address",
    "from_g",
    "image_stem",
    "gamma_from_amplitude",
    "ignore_sigint_and_watch_parent",
    "load_run",
    "measure_pulses",
    "package_version",
    "read_camera_model",
    "read_run_config",
    "read_toml",
    "read_trace",
    "require",
    "resolve_frames",
    "sigint_deferred",
    "source_digest",
    "synthetic_trace",
    "tap_number",
    "to_g",
    "to_lab_amplitude",
    "to_lab_nu",
    "to_sim_amplitude",
    "to_sim_nu",
    "unknown_keys",
    "VIDEO_SUFFIXES",
    "versions",
    "watch_parent",
    "window_packing_fraction",
    "write_camera_model",
    "write_run_config",
]
