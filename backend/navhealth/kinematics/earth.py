"""WGS-84 earth model: ellipsoid, radii of curvature, normal gravity, earth and transport rate.

Conventions
-----------
Geodetic latitude ``lat`` and longitude ``lon`` in radians, ellipsoidal height ``h`` in metres.
The navigation frame is local-level NED (north, east, down). "Gravity" is normal gravity: the
sum of gravitation and the centrifugal acceleration of the earth's rotation, so a stationary
accelerometer triad measures specific force ``f_n = -g_n``.

All functions here are plain numpy on scalars or arrays; the ``_nb`` twins in
``navhealth.kinematics._kernels`` are the numba versions used inside hot loops.

References
----------
NIMA TR8350.2, "Department of Defense World Geodetic System 1984", 3rd ed., 2000
(constants, Somigliana formula eq. 4-1, height series eq. 4-3).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: semi-major axis a [m]
A = 6378137.0
#: flattening f
F = 1.0 / 298.257223563
#: semi-minor axis b [m]
B = A * (1.0 - F)
#: first eccentricity squared e^2
E2 = F * (2.0 - F)
#: earth rotation rate omega_ie [rad/s]
OMEGA_IE = 7.292115e-5
#: gravitational constant GM [m^3/s^2]
GM = 3.986004418e14
#: normal gravity at the equator gamma_e [m/s^2]
GAMMA_E = 9.7803253359
#: normal gravity at the pole gamma_p [m/s^2]
GAMMA_P = 9.8321849378
#: Somigliana constant k = (b gamma_p - a gamma_e) / (a gamma_e)
K_SOMIGLIANA = (B * GAMMA_P - A * GAMMA_E) / (A * GAMMA_E)
#: m = omega^2 a^2 b / GM
M_RATIO = OMEGA_IE**2 * A**2 * B / GM

FloatArray = NDArray[np.float64]


def radii(lat: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Meridian and prime-vertical radii of curvature.

    Parameters
    ----------
    lat : array_like
        Geodetic latitude [rad].

    Returns
    -------
    R_M, R_N : ndarray
        Meridian radius ``a (1 - e^2) / (1 - e^2 sin^2 lat)^(3/2)`` and prime-vertical
        (transverse) radius ``a / sqrt(1 - e^2 sin^2 lat)`` [m].
    """
    s2 = np.sin(np.asarray(lat, dtype=float)) ** 2
    w = np.sqrt(1.0 - E2 * s2)
    return A * (1.0 - E2) / w**3, A / w


def normal_gravity(lat: ArrayLike, h: ArrayLike = 0.0) -> FloatArray:
    """Magnitude of WGS-84 normal gravity at latitude and ellipsoidal height.

    Somigliana's closed form on the ellipsoid, then the second-order height series
    ``gamma_h = gamma [1 - 2/a (1 + f + m - 2 f sin^2 lat) h + 3 h^2 / a^2]``.

    Parameters
    ----------
    lat : array_like
        Geodetic latitude [rad].
    h : array_like
        Ellipsoidal height [m].

    Returns
    -------
    ndarray
        Normal gravity [m/s^2], positive (it points down in NED).
    """
    s2 = np.sin(np.asarray(lat, dtype=float)) ** 2
    h = np.asarray(h, dtype=float)
    g0 = GAMMA_E * (1.0 + K_SOMIGLIANA * s2) / np.sqrt(1.0 - E2 * s2)
    return g0 * (1.0 - 2.0 / A * (1.0 + F + M_RATIO - 2.0 * F * s2) * h + 3.0 * h**2 / A**2)


def gravity_n(lat: ArrayLike, h: ArrayLike = 0.0) -> FloatArray:
    """Normal gravity vector in NED, ``[0, 0, gamma(lat, h)]``, shape ``(..., 3)``."""
    g = normal_gravity(lat, h)
    out = np.zeros(np.shape(g) + (3,))
    out[..., 2] = g
    return out


def earth_rate_n(lat: ArrayLike) -> FloatArray:
    """Earth rotation rate resolved in NED, ``omega_ie_n = W [cos lat, 0, -sin lat]``."""
    lat = np.asarray(lat, dtype=float)
    out = np.zeros(lat.shape + (3,))
    out[..., 0] = OMEGA_IE * np.cos(lat)
    out[..., 2] = -OMEGA_IE * np.sin(lat)
    return out


def transport_rate_n(lat: ArrayLike, h: ArrayLike, v_n: ArrayLike) -> FloatArray:
    """Transport rate of the NED frame over the earth, ``omega_en_n``.

    ``[v_e / (R_N + h), -v_n / (R_M + h), -v_e tan(lat) / (R_N + h)]``.
    """
    lat = np.asarray(lat, dtype=float)
    h = np.asarray(h, dtype=float)
    v_n = np.asarray(v_n, dtype=float)
    R_M, R_N = radii(lat)
    out = np.empty(np.broadcast_shapes(lat.shape, h.shape, v_n.shape[:-1]) + (3,))
    out[..., 0] = v_n[..., 1] / (R_N + h)
    out[..., 1] = -v_n[..., 0] / (R_M + h)
    out[..., 2] = -v_n[..., 1] * np.tan(lat) / (R_N + h)
    return out


def position_rate(lat: ArrayLike, h: ArrayLike, v_n: ArrayLike) -> FloatArray:
    """Time derivative of geodetic position ``[dlat/dt, dlon/dt, dh/dt]`` from NED velocity."""
    lat = np.asarray(lat, dtype=float)
    h = np.asarray(h, dtype=float)
    v_n = np.asarray(v_n, dtype=float)
    R_M, R_N = radii(lat)
    out = np.empty(np.broadcast_shapes(lat.shape, h.shape, v_n.shape[:-1]) + (3,))
    out[..., 0] = v_n[..., 0] / (R_M + h)
    out[..., 1] = v_n[..., 1] / ((R_N + h) * np.cos(lat))
    out[..., 2] = -v_n[..., 2]
    return out


def ned_offset_m(
    lat: ArrayLike,
    lon: ArrayLike,
    h: ArrayLike,
    lat_ref: ArrayLike,
    lon_ref: ArrayLike,
    h_ref: ArrayLike,
) -> FloatArray:
    """Small NED displacement [m] of ``(lat, lon, h)`` from a reference point (local radii).

    Accurate to millimetres for offsets of a few kilometres; used for position errors, where
    the two points are close.
    """
    lat = np.asarray(lat, dtype=float)
    lat_ref = np.asarray(lat_ref, dtype=float)
    R_M, R_N = radii(lat_ref)
    h_ref = np.asarray(h_ref, dtype=float)
    dn = (np.asarray(lat) - lat_ref) * (R_M + h_ref)
    de = (
        (np.asarray(lon, dtype=float) - np.asarray(lon_ref, dtype=float))
        * (R_N + h_ref)
        * np.cos(lat_ref)
    )
    dd = -(np.asarray(h, dtype=float) - h_ref)
    return np.stack(np.broadcast_arrays(dn, de, dd), axis=-1)
