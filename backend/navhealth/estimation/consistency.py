"""Simulation-only integrity checks: true state errors, NEES and sigma coverage (ALGORITHMS 7).

With the truth of a simulated flight known, the residual error of the corrected solution is
expressed in the filter's state coordinates (navigation: computed - true; sensor states: true
error - estimate). Its estimate after the reset is 0 with covariance P_{i|i}; the smoothed
estimate is -d_i with covariance P_{i|E}.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from navhealth.flightlog.log import Truth
from navhealth.kinematics.earth import ned_offset_m
from navhealth.kinematics.rotations import euler_to_dcm, quat_to_dcm

FloatArray = NDArray[np.float64]


def true_state(nav: FloatArray, est: FloatArray, truth: Truth, k: NDArray[np.int64]) -> FloatArray:
    """True residual error of a corrected solution in state coordinates, (E, 15).

    Parameters
    ----------
    nav : ndarray, shape (E, 10)
        Corrected navigation states [lat, lon, h, v_n, q_nb] at the epochs.
    est : ndarray, shape (E, >= 6)
        Sensor-error estimates (accelerometer, gyro first) at the epochs.
    truth : Truth
        The simulation's truth at IMU epochs.
    k : ndarray of int, shape (E,)
        IMU sample index of each epoch.
    """
    lat_t = np.radians(truth.lat_deg[k])
    lon_t = np.radians(truth.lon_deg[k])
    dr = ned_offset_m(nav[:, 0], nav[:, 1], nav[:, 2], lat_t, lon_t, truth.alt_m[k])
    dv = nav[:, 3:6] - truth.v_n[k]
    eul = np.radians(truth.euler_deg[k])
    C_true = euler_to_dcm(eul[:, 0], eul[:, 1], eul[:, 2])
    M = quat_to_dcm(nav[:, 6:10]) @ np.swapaxes(C_true, -1, -2)  # = I - [phi x]
    phi = 0.5 * np.stack(
        [M[:, 1, 2] - M[:, 2, 1], M[:, 2, 0] - M[:, 0, 2], M[:, 0, 1] - M[:, 1, 0]], axis=-1
    )
    ba = truth.accel_err[k] - est[:, 0:3]
    bg = truth.gyro_err[k] - est[:, 3:6]
    return np.column_stack([dr, dv, phi, ba, bg])


def nees(e: FloatArray, U: FloatArray, d: FloatArray) -> FloatArray:
    """Normalised estimation error squared e' P^-1 e per epoch, P = U diag(d) U' (E, n, n)."""
    # P^-1 = U^-T D^-1 U^-1: solve U y = e, then sum y^2 / d
    y = np.linalg.solve(U, e[..., None])[..., 0]
    return np.sum(y**2 / d, axis=-1)
