"""The true state between IMU samples, and the GNSS antenna's position and velocity.

A trajectory is sampled at the IMU times; receivers are not phase-locked to the IMU, so the
simulator needs the state at arbitrary times of validity. Between samples ``k-1`` and ``k``
(``u = (t - t[k-1]) / dt``):

* position by cubic Hermite interpolation of lat, lon, h with their rates from the velocity
  (:func:`navhealth.kinematics.earth.position_rate`), error ``dt^4 |r''''| / 384`` (far below
  a micrometre at 50 Hz and more for the profiles here);
* velocity by cubic Hermite interpolation with the accelerations
  ``dv_n/dt = C_nb f_b + g_n - (2 omega_ie_n + omega_en_n) x v_n`` at both samples;
* attitude by spherical linear interpolation of q_nb (error ``dt^2 |omega_dot| / 8``, about
  1e-5 rad at 100 Hz in a 1 rad/s^2 roll onset), angular rate ``omega_ib_b`` linearly.

Antenna (lever arm ``l`` in body FRD): position ``r + C_nb l`` (NED offset turned into
latitude, longitude and height with the local radii; error ``|l|^2 / R``, micrometres), and
velocity as a receiver reports it, over the earth in the local NED frame *at the antenna*:
``v_a = v_n + C_nb (omega_nb_b x l)``, ``omega_nb_b = omega_ib_b - C_bn (omega_ie_n +
omega_en_n)``. (The rigid body's velocity in the IMU's NED axes has ``omega_eb`` in place of
``omega_nb``; its extra ``omega_en x (C_nb l)``, about ``v |l| / R``, is cancelled to first order
by the rotation between the two local frames, ``(l / R) x v``.)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from navhealth.kinematics.earth import (
    earth_rate_n,
    gravity_n,
    position_rate,
    radii,
    transport_rate_n,
)
from navhealth.kinematics.rotations import quat_to_dcm

FloatArray = NDArray[np.float64]


class State(NamedTuple):
    """True state at query times (all arrays on axis 0)."""

    lat: FloatArray  #: rad
    lon: FloatArray  #: rad
    h: FloatArray  #: m
    v_n: FloatArray  #: (M, 3) m/s
    C_nb: FloatArray  #: (M, 3, 3)
    omega_ib_b: FloatArray  #: (M, 3) rad/s


def _accel_n(traj, k: NDArray[np.intp]) -> FloatArray:
    lat, h, v = traj.lat[k], traj.h[k], traj.v_n[k]
    C = quat_to_dcm(traj.q_nb[k])
    f_n = np.einsum("kij,kj->ki", C, traj.f_b[k])
    cor = np.cross(2.0 * earth_rate_n(lat) + transport_rate_n(lat, h, v), v)
    return f_n + gravity_n(lat, h) - cor


def _slerp(q0: FloatArray, q1: FloatArray, u: FloatArray) -> FloatArray:
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.abs(dot)
    ang = np.arccos(np.clip(dot, -1.0, 1.0))
    small = ang < 1e-9
    s = np.where(small, 1.0, np.sin(ang))
    w0 = np.where(small, 1.0 - u, np.sin((1.0 - u) * ang) / s)
    w1 = np.where(small, u, np.sin(u * ang) / s)
    q = w0[:, None] * q0 + w1[:, None] * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def state_at(traj, tq: ArrayLike) -> State:
    """True state of a :class:`~navhealth.simulation.trajectory.Trajectory` at times ``tq``.

    Parameters
    ----------
    traj : Trajectory
        Sampled trajectory (uniform ``t``, with ``f_b`` and ``omega_ib_b``).
    tq : array_like, shape (M,)
        Query times [s] within ``[t[0], t[-1]]``.

    Returns
    -------
    State
        Interpolated state (module notes for the accuracy).
    """
    t = np.asarray(traj.t, float)
    tq = np.asarray(tq, float)
    if tq.size and (tq.min() < t[0] - 1e-9 or tq.max() > t[-1] + 1e-9):
        raise ValueError(f"query times must lie in [{t[0]:g}, {t[-1]:g}] s")
    k = np.clip(np.searchsorted(t, tq, "left"), 1, t.size - 1)
    k0 = k - 1
    dt = t[k] - t[k0]
    u = (tq - t[k0]) / dt
    h00 = 2 * u**3 - 3 * u**2 + 1
    h10 = u**3 - 2 * u**2 + u
    h01 = -2 * u**3 + 3 * u**2
    h11 = u**3 - u**2

    def herm(x0, x1, d0, d1):
        sh = (-1,) + (1,) * (np.ndim(x0) - 1)
        return (
            h00.reshape(sh) * x0
            + (h10 * dt).reshape(sh) * d0
            + h01.reshape(sh) * x1
            + (h11 * dt).reshape(sh) * d1
        )

    p0 = np.column_stack([traj.lat[k0], traj.lon[k0], traj.h[k0]])
    p1 = np.column_stack([traj.lat[k], traj.lon[k], traj.h[k]])
    r0 = position_rate(traj.lat[k0], traj.h[k0], traj.v_n[k0])
    r1 = position_rate(traj.lat[k], traj.h[k], traj.v_n[k])
    pos = herm(p0, p1, r0, r1)
    v = herm(traj.v_n[k0], traj.v_n[k], _accel_n(traj, k0), _accel_n(traj, k))
    q = _slerp(np.asarray(traj.q_nb[k0], float), np.asarray(traj.q_nb[k], float), u)
    w = (1.0 - u)[:, None] * traj.omega_ib_b[k0] + u[:, None] * traj.omega_ib_b[k]
    return State(pos[:, 0], pos[:, 1], pos[:, 2], v, quat_to_dcm(q), w)


def antenna(st: State, lever_b: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Antenna position (lat, lon, h as an (M, 3) array) and NED velocity (M, 3).

    Parameters
    ----------
    st : State
        True IMU state at the fix times.
    lever_b : array_like, shape (3,)
        Antenna position relative to the IMU in body FRD [m].
    """
    lever = np.asarray(lever_b, float)
    off = np.einsum("kij,j->ki", st.C_nb, lever)
    w_in_n = earth_rate_n(st.lat) + transport_rate_n(st.lat, st.h, st.v_n)
    w_in_b = np.einsum("kji,kj->ki", st.C_nb, w_in_n)
    v_off = np.einsum("kij,kj->ki", st.C_nb, np.cross(st.omega_ib_b - w_in_b, lever))
    R_M, R_N = radii(st.lat)
    pos = np.column_stack(
        [
            st.lat + off[:, 0] / (R_M + st.h),
            st.lon + off[:, 1] / ((R_N + st.h) * np.cos(st.lat)),
            st.h - off[:, 2],
        ]
    )
    return pos, st.v_n + v_off
