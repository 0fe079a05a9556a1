"""Error-state estimation for a strapdown INS aided by GNSS (steps 1-3 of the unified cycle).

Notes
-----
Shapes: x is (n,), P is (n, n) stored as U (unit upper triangular) and d (n,); time series
stack on axis 0. Units SI, angles rad. Frames: v_n is resolved in NED; C_nb rotates body (FRD)
to NED. Innovation nu = z - h @ x (Bierman's sign). The INS error-state model is documented in
:mod:`navhealth.estimation.ins_model`, the record in :mod:`navhealth.estimation.forward`.
"""

from .backward import EPS_T, ErrorLagCovariance, SmoothedFlight, smooth
from .forward import GAMMA2, FilterOptions, ForwardRecord, initial_attitude, run_forward
from .ins_model import CHANNELS, I_SENSORS, StateLayout
from .linear import LinearRecord, run_linear_filter
from .robust import (
    HUBER_C,
    ROBUST_MODES,
    RobustUpdate,
    adaptive_inflation,
    chernodarov_weight,
    huber_weight,
    robust_update,
)
from .smoother import Smoothed, UDSmoothed, smooth_mbf, smooth_mbf_arrays, smooth_ud_rts
from .ud import UD, ScalarUpdate, bierman_update, mwgs, thornton_update, ud_factorize, ud_to_cov

__all__ = [
    "CHANNELS",
    "I_SENSORS", "EPS_T", "GAMMA2", "HUBER_C", "ROBUST_MODES", "UD", "FilterOptions",
    "ForwardRecord", "LinearRecord", "RobustUpdate", "ScalarUpdate", "Smoothed",
    "ErrorLagCovariance", "SmoothedFlight", "StateLayout", "UDSmoothed", "adaptive_inflation",
    "bierman_update",
    "chernodarov_weight", "huber_weight", "initial_attitude", "mwgs", "robust_update",
    "run_forward", "run_linear_filter", "smooth", "smooth_mbf", "smooth_mbf_arrays",
    "smooth_ud_rts", "thornton_update", "ud_factorize", "ud_to_cov",
]  # fmt: skip
