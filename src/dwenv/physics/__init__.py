"""Pure, batched physics of downwash-aware quadrotors (no env API here).

Arrays carry leading batch dimensions ``(B, N, ...)``: B scenes of N UAVs each.
"""

from dwenv.physics.downwash import downwash_effect, jet_hits
from dwenv.physics.dynamics import StepInfo, UAVState, collective_thrust, limit_tilt, step
from dwenv.physics.jet import jet_acceleration, jet_reach, overlap_fraction
from dwenv.physics.params import DownwashParams, QuadrotorParams
from dwenv.physics.rotation import attitude_from_axis, rotation_matrix, tilt_angle
from dwenv.physics.threads import get_threads, set_threads

__all__ = [
    "DownwashParams",
    "QuadrotorParams",
    "StepInfo",
    "UAVState",
    "attitude_from_axis",
    "collective_thrust",
    "downwash_effect",
    "get_threads",
    "jet_acceleration",
    "jet_reach",
    "jet_hits",
    "limit_tilt",
    "overlap_fraction",
    "rotation_matrix",
    "set_threads",
    "step",
    "tilt_angle",
]
