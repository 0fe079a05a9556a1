"""Strapdown inertial mechanization from IMU increments, in the local-level NED frame.

Conventions
-----------
* Body frame FRD (x forward, y right, z down); navigation frame NED at the current position;
  earth model WGS-84 (:mod:`navhealth.kinematics.earth`).
* The navigation state is geodetic latitude and longitude [rad], ellipsoidal height [m], NED
  velocity ``v_n`` [m/s] over the earth, and the attitude quaternion ``q_nb`` (Hamilton, scalar
  first) rotating body to NED, ``v_n = C_nb v_b``.
* IMU sample ``k`` holds the increments ``dv[k] = int f_b dt`` [m/s] (specific force) and
  ``dtheta[k] = int omega_ib_b dt`` [rad] (inertial angular rate) over ``(t[k-1], t[k]]``.
* **Time tagging.** The state passed to :func:`mechanize` is the state at ``t[0]``; increment
  ``k >= 1`` moves it from ``t[k-1]`` to ``t[k]`` with ``dt = t[k] - t[k-1]``. Increment 0,
  which covers the interval *before* ``t[0]``, is not integrated; it is used only as the
  "previous interval" of the two-sample coning and sculling corrections of step 1 (pass
  zeros when it is not known). The solution therefore has one row per IMU sample, row ``k``
  at ``t[k]``.

Algorithm
---------
At IMU rate, per interval (details and equations in :mod:`navhealth.kinematics._kernels`):
attitude by the rotation-vector quaternion with the two-sample coning correction
``phi = dth + (1/12) dth_prev x dth`` and the navigation-frame rotation
``zeta = (omega_ie_n + omega_en_n) dt`` evaluated at mid-interval; velocity with the rotation
compensation ``(1/2) dth x dv`` and the two-sample sculling correction
``(1/12) (dth_prev x dv + dv_prev x dth)``, resolved with the attitude at mid-interval
(body frame at the start of the interval, navigation frame at its middle), plus normal gravity
and Coriolis ``-(2 omega_ie_n + omega_en_n) x v_n`` at mid-interval; position by trapezoidal
integration of velocity with the radii of curvature at mid-interval. The two-sample
corrections assume equal consecutive intervals; with jittered time steps they remain
first-order correct.

References
----------
P. G. Savage, "Strapdown Analytics", 2nd ed., Strapdown Associates, 2007, ch. 7 and 19.
P. D. Groves, "Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems",
2nd ed., Artech House, 2013, ch. 5.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernels
from .earth import earth_rate_n, gravity_n
from .rotations import quat_normalize, quat_to_dcm, quat_to_euler

FloatArray = NDArray[np.float64]


class NavState(NamedTuple):
    """One navigation state (the unpacked form of the kernel's ``nav`` float64[10])."""

    lat: float  #: geodetic latitude [rad]
    lon: float  #: longitude [rad]
    h: float  #: ellipsoidal height [m]
    v_n: FloatArray  #: NED velocity (3,) [m/s]
    q_nb: FloatArray  #: attitude quaternion body FRD -> NED (4,), scalar first


class Increments(NamedTuple):
    """IMU increments over one or more intervals, body FRD."""

    dv: FloatArray  #: velocity increments int f_b dt [m/s], (..., 3)
    dtheta: FloatArray  #: angle increments int omega_ib_b dt [rad], (..., 3)


@dataclass(frozen=True)
class NavSolution:
    """Navigation solution at the IMU epochs ``t`` (row ``k`` is the state at ``t[k]``).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Epochs [s].
    lat, lon : ndarray, shape (N,)
        Geodetic latitude and longitude [rad].
    h : ndarray, shape (N,)
        Ellipsoidal height [m].
    v_n : ndarray, shape (N, 3)
        NED velocity [m/s].
    q_nb : ndarray, shape (N, 4)
        Attitude quaternion body FRD -> NED, scalar first, unit norm.
    """

    t: FloatArray
    lat: FloatArray
    lon: FloatArray
    h: FloatArray
    v_n: FloatArray
    q_nb: FloatArray

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def euler(self) -> FloatArray:
        """Roll, pitch, heading (N, 3) [rad], ZYX aerospace sequence, heading in (-pi, pi]."""
        return quat_to_euler(self.q_nb)

    @property
    def C_nb(self) -> FloatArray:
        """Direction cosine matrices body -> NED, (N, 3, 3)."""
        return quat_to_dcm(self.q_nb)

    def state(self, k: int) -> NavState:
        """The state at epoch index ``k`` (negative indices count from the end)."""
        return NavState(
            float(self.lat[k]),
            float(self.lon[k]),
            float(self.h[k]),
            self.v_n[k].copy(),
            self.q_nb[k].copy(),
        )

    @classmethod
    def from_nav(cls, t: ArrayLike, nav: ArrayLike) -> NavSolution:
        """Build from a stack of packed states ``nav`` (N, 10), as written by the kernel."""
        nav = np.asarray(nav, dtype=float)
        if nav.ndim != 2 or nav.shape[1] != 10:
            raise ValueError(f"nav must have shape (N, 10); got {nav.shape}")
        t = np.asarray(t, dtype=float)
        if t.shape != (nav.shape[0],):
            raise ValueError(f"t must have shape ({nav.shape[0]},); got {t.shape}")
        return cls(
            t=t,
            lat=nav[:, 0].copy(),
            lon=nav[:, 1].copy(),
            h=nav[:, 2].copy(),
            v_n=nav[:, 3:6].copy(),
            q_nb=nav[:, 6:10].copy(),
        )


def pack_nav(lat: float, lon: float, h: float, v_n: ArrayLike, q_nb: ArrayLike) -> FloatArray:
    """Pack a navigation state into the kernel layout.

    Parameters
    ----------
    lat, lon : float
        Geodetic latitude and longitude [rad].
    h : float
        Ellipsoidal height [m].
    v_n : array_like, shape (3,)
        NED velocity [m/s].
    q_nb : array_like, shape (4,)
        Attitude quaternion body -> NED, scalar first; normalized here (it must not be zero).

    Returns
    -------
    ndarray, shape (10,)
        ``[lat, lon, h, vn, ve, vd, q0, q1, q2, q3]``, float64, C-contiguous.
    """
    v_n = np.asarray(v_n, dtype=float)
    q_nb = np.asarray(q_nb, dtype=float)
    if v_n.shape != (3,) or q_nb.shape != (4,):
        raise ValueError(f"need v_n (3,) and q_nb (4,); got {v_n.shape}, {q_nb.shape}")
    vals = np.array([lat, lon, h], dtype=float)
    if not (np.all(np.isfinite(vals)) and np.all(np.isfinite(v_n)) and np.all(np.isfinite(q_nb))):
        raise ValueError("navigation state must be finite")
    if abs(vals[0]) >= 0.5 * np.pi:
        raise ValueError(f"|lat| must be < pi/2 (radians); got {vals[0]}")
    norm = float(np.linalg.norm(q_nb))
    if norm < 1e-6:
        raise ValueError("q_nb must be a (nearly) unit quaternion; got norm ~ 0")
    return np.concatenate([vals, v_n, q_nb / norm])


def unpack_nav(nav: ArrayLike) -> NavState:
    """Unpack ``[lat, lon, h, vn, ve, vd, q0, q1, q2, q3]`` into a :class:`NavState`."""
    nav = np.asarray(nav, dtype=float)
    if nav.shape != (10,):
        raise ValueError(f"nav must have shape (10,); got {nav.shape}")
    return NavState(float(nav[0]), float(nav[1]), float(nav[2]), nav[3:6].copy(), nav[6:].copy())


def mechanize(
    t: ArrayLike,
    dv: ArrayLike,
    dtheta: ArrayLike,
    *,
    lat0: float,
    lon0: float,
    h0: float,
    v_n0: ArrayLike,
    q_nb0: ArrayLike,
) -> NavSolution:
    """Integrate IMU increments with the strapdown mechanization (module docstring).

    Parameters
    ----------
    t : array_like, shape (N,)
        IMU epochs [s], strictly increasing, N >= 1.
    dv : array_like, shape (N, 3)
        Velocity increments over ``(t[k-1], t[k]]`` in body FRD [m/s].
    dtheta : array_like, shape (N, 3)
        Angle increments over ``(t[k-1], t[k]]`` in body FRD [rad].
    lat0, lon0 : float
        Latitude and longitude at ``t[0]`` [rad].
    h0 : float
        Ellipsoidal height at ``t[0]`` [m].
    v_n0 : array_like, shape (3,)
        NED velocity at ``t[0]`` [m/s].
    q_nb0 : array_like, shape (4,)
        Attitude quaternion body -> NED at ``t[0]`` (scalar first; normalized here).

    Returns
    -------
    NavSolution
        N rows; row 0 is the initial state, row ``k`` the state at ``t[k]`` after applying
        increments ``1..k``. Increment 0 is not integrated (it is the interval ending at
        ``t[0]``); it only enters the two-sample corrections of the first step.

    Examples
    --------
    >>> import numpy as np
    >>> from navhealth.kinematics import mechanize, stationary_increments
    >>> inc = stationary_increments(0.8, 100.0, [1.0, 0.0, 0.0, 0.0], 0.01)
    >>> t = np.arange(101) * 0.01
    >>> sol = mechanize(t, np.tile(inc.dv, (101, 1)), np.tile(inc.dtheta, (101, 1)),
    ...                 lat0=0.8, lon0=0.1, h0=100.0, v_n0=[0, 0, 0], q_nb0=[1, 0, 0, 0])
    >>> bool(np.abs(sol.v_n).max() < 1e-9)
    True
    """
    nav0 = pack_nav(lat0, lon0, h0, v_n0, q_nb0)
    t = np.ascontiguousarray(t, dtype=float)
    dv = np.ascontiguousarray(dv, dtype=float)
    dtheta = np.ascontiguousarray(dtheta, dtype=float)
    n = t.shape[0] if t.ndim == 1 else -1
    if n < 1 or dv.shape != (n, 3) or dtheta.shape != (n, 3):
        raise ValueError(
            f"need t (N,), dv (N, 3), dtheta (N, 3) with N >= 1; "
            f"got {t.shape}, {dv.shape}, {dtheta.shape}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(dv)) and np.all(np.isfinite(dtheta))):
        raise ValueError("t, dv and dtheta must be finite")
    dt = np.empty(n)
    dt[0] = 0.0
    dt[1:] = np.diff(t)
    if n > 1 and np.any(dt[1:] <= 0.0):
        k = int(np.argmax(dt[1:] <= 0.0)) + 1
        raise ValueError(f"t must be strictly increasing; t[{k}] = {t[k]} <= t[{k - 1}]")
    out = np.empty((n, 10))
    _kernels.mechanize_kernel(nav0, dv, dtheta, dt, out)
    return NavSolution.from_nav(t, out)


def stationary_increments(lat: float, h: float, q_nb: ArrayLike, dt: float) -> Increments:
    """Exact increments of an ideal IMU at rest on the earth over an interval ``dt``.

    At rest the NED frame turns with the earth and the body keeps its attitude, so the body
    rates are constant: ``f_b = -C_bn g_n`` and ``omega_ib_b = C_bn omega_ie_n``; the
    increments are these times ``dt`` exactly.

    Parameters
    ----------
    lat : float
        Geodetic latitude [rad].
    h : float
        Ellipsoidal height [m].
    q_nb : array_like, shape (4,)
        Attitude body -> NED (normalized here).
    dt : float
        Interval length [s], positive.

    Returns
    -------
    Increments
        ``dv`` (3,) [m/s] and ``dtheta`` (3,) [rad].
    """
    q_nb = np.asarray(q_nb, dtype=float)
    if q_nb.shape != (4,) or not np.all(np.isfinite(q_nb)) or np.linalg.norm(q_nb) < 1e-6:
        raise ValueError(f"q_nb must be a finite non-zero (4,) quaternion; got {q_nb!r}")
    if not dt > 0.0:
        raise ValueError(f"dt must be positive; got {dt}")
    C_bn = quat_to_dcm(quat_normalize(q_nb)).T
    dv = -C_bn @ gravity_n(lat, h) * dt  # f_b = -C_bn g_n
    dtheta = C_bn @ earth_rate_n(lat) * dt  # omega_ib_b = C_bn omega_ie_n
    return Increments(dv, dtheta)


__all__ = [
    "Increments",
    "NavSolution",
    "NavState",
    "mechanize",
    "pack_nav",
    "stationary_increments",
    "unpack_nav",
]
