"""Kinematics: WGS-84 earth model, rotations and the strapdown mechanization (pure).

Notes
-----
Units SI, angles in radians. Frames: body FRD (x forward, y right, z down), navigation frame
local-level NED; ``q_nb`` / ``C_nb`` rotate body to NED (quaternions Hamilton, scalar first);
Euler angles are ZYX (roll, pitch, heading). IMU increments ``dv``, ``dtheta`` cover
``(t[k-1], t[k]]``. See :mod:`.earth`, :mod:`.rotations` and :mod:`.strapdown`.
"""

from .earth import (
    E2,
    GAMMA_E,
    GAMMA_P,
    GM,
    OMEGA_IE,
    A,
    B,
    F,
    earth_rate_n,
    gravity_n,
    ned_offset_m,
    normal_gravity,
    position_rate,
    radii,
    transport_rate_n,
)
from .rotations import (
    attitude_error_rad,
    dcm_to_euler,
    dcm_to_quat,
    euler_to_dcm,
    euler_to_quat,
    quat_conjugate,
    quat_multiply,
    quat_normalize,
    quat_to_dcm,
    quat_to_euler,
    quat_to_rotvec,
    rotvec_to_quat,
    skew,
)
from .strapdown import (
    Increments,
    NavSolution,
    NavState,
    mechanize,
    pack_nav,
    stationary_increments,
    unpack_nav,
)

__all__ = [
    "A",
    "B",
    "E2",
    "F",
    "GAMMA_E",
    "GAMMA_P",
    "GM",
    "OMEGA_IE",
    "Increments",
    "NavSolution",
    "NavState",
    "attitude_error_rad",
    "dcm_to_euler",
    "dcm_to_quat",
    "earth_rate_n",
    "euler_to_dcm",
    "euler_to_quat",
    "gravity_n",
    "mechanize",
    "ned_offset_m",
    "normal_gravity",
    "pack_nav",
    "position_rate",
    "quat_conjugate",
    "quat_multiply",
    "quat_normalize",
    "quat_to_dcm",
    "quat_to_euler",
    "quat_to_rotvec",
    "radii",
    "rotvec_to_quat",
    "skew",
    "stationary_increments",
    "transport_rate_n",
    "unpack_nav",
]
