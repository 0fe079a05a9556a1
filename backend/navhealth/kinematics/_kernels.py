"""Private numba kernels: the earth model's hot-loop twins and the strapdown step.

Nothing here validates its inputs; :mod:`navhealth.kinematics.strapdown` does.

Conventions (see :mod:`navhealth.kinematics.strapdown` for the full statement)
-------------------------------------------------------------------------------
``nav`` is float64[10] ``[lat, lon, h, vn, ve, vd, q0, q1, q2, q3]``: geodetic latitude and
longitude [rad], ellipsoidal height [m], NED velocity [m/s] and ``q_nb`` (Hamilton, scalar
first, body FRD -> NED). ``dv``, ``dth`` are the accelerometer and gyro increments
``int f_b dt``, ``int omega_ib_b dt`` over ``(t - dt, t]`` [m/s, rad].

Algorithm (Savage, "Strapdown Analytics", 2nd ed., ch. 7; two-sample forms)
------------------------------------------------------------------------------
1. Mid-interval earth quantities. Predict ``v_mid = v + 1/2 (C_nb dv + (g - w x v) dt)`` with
   the Coriolis rate ``w = 2 omega_ie_n + omega_en_n`` at the start, then
   ``p_mid = p + dt/2 * rate((v + v_mid) / 2)``; evaluate ``R_M, R_N, g, omega_ie_n,
   omega_en_n`` there. ``zeta = (omega_ie_n + omega_en_n) dt`` is the rotation of the
   navigation frame over the interval.
2. Velocity. In the body frame at the *start* of the interval
   ``dv_b = dv + 1/2 dth x dv + 1/6 dth x (dth x dv) + 1/12 (dth_prev x dv + dv_prev x dth)``
   (rotation compensation to second order in the rotation angle, plus two-sample sculling);
   the 1/6 term is the second-order term of ``C_b(k-1)b(t)``, without which a body turning at
   ``w`` in a specific force ``f`` suffers a rectified error ``w^2 f dt^2 / 6`` (1e-6 m/s^2 at
   0.08 rad/s and 100 Hz). The result is resolved in the navigation frame at *mid-interval*
   ``dv_n = (I - 1/2 [zeta x]) C_nb dv_b``; then
   ``v+ = v + dv_n + (g - (2 omega_ie + omega_en) x v_mid) dt``.
3. Position. Trapezoidal velocity with mid-interval radii:
   ``lat+ = lat + dt (vn + vn+) / 2 / (R_M + h_mid)``,
   ``lon+ = lon + dt (ve + ve+) / 2 / ((R_N + h_mid) cos lat_mid)``, ``h+ = h - dt (vd + vd+) / 2``.
4. Attitude. ``phi = dth + 1/12 dth_prev x dth`` (two-sample coning),
   ``q_nb+ = exp(-zeta) * q_nb * exp(phi)``, renormalized.
"""

from __future__ import annotations

import math

import numba

from .earth import E2, GAMMA_E, K_SOMIGLIANA, M_RATIO, OMEGA_IE, A, F

_A = A
_E2 = E2
_F = F
_GAMMA_E = GAMMA_E
_K = K_SOMIGLIANA
_M = M_RATIO
_W = OMEGA_IE


@numba.njit(cache=True)
def radii_nb(lat):
    """``(R_M, R_N)`` [m] at geodetic latitude ``lat`` [rad]."""
    s = math.sin(lat)
    w2 = 1.0 - _E2 * s * s
    w = math.sqrt(w2)
    return _A * (1.0 - _E2) / (w2 * w), _A / w


@numba.njit(cache=True)
def normal_gravity_nb(lat, h):
    """Normal gravity [m/s^2]: Somigliana plus the second-order height series (earth.py)."""
    s2 = math.sin(lat) ** 2
    g0 = _GAMMA_E * (1.0 + _K * s2) / math.sqrt(1.0 - _E2 * s2)
    return g0 * (1.0 - 2.0 / _A * (1.0 + _F + _M - 2.0 * _F * s2) * h + 3.0 * h * h / (_A * _A))


@numba.njit(cache=True)
def normal_gravity_dlat_nb(lat, h):
    """d(normal gravity)/d(latitude) [m/s^2/rad] of :func:`normal_gravity_nb`, analytically.

    With s2 = sin^2(lat): g = g0(s2) H(s2, h), d s2/d lat = sin(2 lat), and
    dg0/ds2 = gamma_e (k / w + (1 + k s2) e^2 / (2 w^3)), dH/ds2 = 4 f h / a, w^2 = 1 - e^2 s2.
    """
    s2 = math.sin(lat) ** 2
    w2 = 1.0 - _E2 * s2
    w = math.sqrt(w2)
    g0 = _GAMMA_E * (1.0 + _K * s2) / w
    dg0 = _GAMMA_E * (_K / w + (1.0 + _K * s2) * _E2 / (2.0 * w2 * w))
    H = 1.0 - 2.0 / _A * (1.0 + _F + _M - 2.0 * _F * s2) * h + 3.0 * h * h / (_A * _A)
    dH = 4.0 * _F * h / _A
    return (dg0 * H + g0 * dH) * math.sin(2.0 * lat)


@numba.njit(cache=True)
def _earth_terms(lat, h, vn, ve):
    """Earth quantities at one point: ``R_M, R_N, gamma, omega_ie_n, omega_en_n`` (scalars)."""
    s = math.sin(lat)
    c = math.cos(lat)
    s2 = s * s
    w2 = 1.0 - _E2 * s2
    w = math.sqrt(w2)
    R_M = _A * (1.0 - _E2) / (w2 * w)
    R_N = _A / w
    g0 = _GAMMA_E * (1.0 + _K * s2) / w
    g = g0 * (1.0 - 2.0 / _A * (1.0 + _F + _M - 2.0 * _F * s2) * h + 3.0 * h * h / (_A * _A))
    # omega_ie_n = W [cos lat, 0, -sin lat]
    wie_n = _W * c
    wie_d = -_W * s
    # omega_en_n = [ve / (R_N + h), -vn / (R_M + h), -ve tan(lat) / (R_N + h)]
    ren = R_N + h
    wen_n = ve / ren
    wen_e = -vn / (R_M + h)
    wen_d = -ve * s / (c * ren)
    return R_M, R_N, g, wie_n, wie_d, wen_n, wen_e, wen_d


@numba.njit(cache=True)
def earth_terms_nb(lat, h, v_n, out):
    """Fill ``out[0:9]`` with ``R_M, R_N, gamma, omega_ie_n (3), omega_en_n (3)`` (for tests)."""
    R_M, R_N, g, wie_n, wie_d, wen_n, wen_e, wen_d = _earth_terms(lat, h, v_n[0], v_n[1])
    out[0] = R_M
    out[1] = R_N
    out[2] = g
    out[3] = wie_n
    out[4] = 0.0
    out[5] = wie_d
    out[6] = wen_n
    out[7] = wen_e
    out[8] = wen_d


@numba.njit(cache=True)
def _rotvec_dquat(x, y, z):
    """``exp(phi) - 1`` as ``(q0 - 1, q1, q2, q3)``, accurate for small ``|phi|``.

    Returning the difference from the identity keeps the tiny updates of slow motions from
    being lost to rounding (``cos(a/2) - 1 = -sin^2(a/2) / (1 + cos(a/2))``); series below
    1e-4 rad.
    """
    a2 = x * x + y * y + z * z
    if a2 < 1e-8:
        # cos(a/2) - 1 = -a^2/8 + a^4/384, sin(a/2)/a = 1/2 - a^2/48 + a^4/3840 (error < 1e-25)
        cm1 = -a2 / 8.0 + a2 * a2 / 384.0
        k = 0.5 - a2 / 48.0 + a2 * a2 / 3840.0
    else:
        a = math.sqrt(a2)
        c = math.cos(0.5 * a)
        sa = math.sin(0.5 * a)
        cm1 = -sa * sa / (1.0 + c)
        k = sa / a
    return cm1, k * x, k * y, k * z


@numba.njit(cache=True)
def strapdown_step(nav, dv, dth, dv_prev, dth_prev, dt):
    """Advance ``nav`` in place over one IMU interval (module docstring, steps 1-4)."""
    lat = nav[0]
    lon = nav[1]
    h = nav[2]
    vn = nav[3]
    ve = nav[4]
    vd = nav[5]
    q0 = nav[6]
    q1 = nav[7]
    q2 = nav[8]
    q3 = nav[9]
    dvx, dvy, dvz = dv[0], dv[1], dv[2]
    dtx, dty, dtz = dth[0], dth[1], dth[2]
    pvx, pvy, pvz = dv_prev[0], dv_prev[1], dv_prev[2]
    ptx, pty, ptz = dth_prev[0], dth_prev[1], dth_prev[2]

    # C_nb of q_nb (start of interval)
    c00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    c01 = 2.0 * (q1 * q2 - q0 * q3)
    c02 = 2.0 * (q1 * q3 + q0 * q2)
    c10 = 2.0 * (q1 * q2 + q0 * q3)
    c11 = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    c12 = 2.0 * (q2 * q3 - q0 * q1)
    c20 = 2.0 * (q1 * q3 - q0 * q2)
    c21 = 2.0 * (q2 * q3 + q0 * q1)
    c22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3

    # --- 1. mid-interval earth quantities from a predictor --------------------------------
    R_M, R_N, g, wie_n, wie_d, wen_n, wen_e, wen_d = _earth_terms(lat, h, vn, ve)
    # w = 2 omega_ie_n + omega_en_n; a_c = w x v (Coriolis at the start of the interval)
    wx = 2.0 * wie_n + wen_n
    wy = wen_e
    wz = 2.0 * wie_d + wen_d
    acx = wy * vd - wz * ve
    acy = wz * vn - wx * vd
    acz = wx * ve - wy * vn
    # v_mid = v + 1/2 (C_nb dv + (g_n - w x v) dt)
    vn_m = vn + 0.5 * (c00 * dvx + c01 * dvy + c02 * dvz - acx * dt)
    ve_m = ve + 0.5 * (c10 * dvx + c11 * dvy + c12 * dvz - acy * dt)
    vd_m = vd + 0.5 * (c20 * dvx + c21 * dvy + c22 * dvz + (g - acz) * dt)
    # p_mid = p + dt/2 * rate((v + v_mid) / 2)
    lat_m = lat + 0.25 * dt * (vn + vn_m) / (R_M + h)
    h_m = h - 0.25 * dt * (vd + vd_m)
    R_M, R_N, g, wie_n, wie_d, wen_n, wen_e, wen_d = _earth_terms(lat_m, h_m, vn_m, ve_m)
    # zeta = (omega_ie_n + omega_en_n) dt
    zx = (wie_n + wen_n) * dt
    zy = wen_e * dt
    zz = (wie_d + wen_d) * dt

    # --- 2. velocity ------------------------------------------------------------------------
    # r = dth x dv (rotation compensation, first and second order)
    rx = dty * dvz - dtz * dvy
    ry = dtz * dvx - dtx * dvz
    rz = dtx * dvy - dty * dvx
    # dv_b = dv + 1/2 dth x dv + 1/6 dth x (dth x dv) + 1/12 (dth_prev x dv + dv_prev x dth)
    bx = dvx + 0.5 * rx + (dty * rz - dtz * ry) / 6.0
    by = dvy + 0.5 * ry + (dtz * rx - dtx * rz) / 6.0
    bz = dvz + 0.5 * rz + (dtx * ry - dty * rx) / 6.0
    bx += (pty * dvz - ptz * dvy + pvy * dtz - pvz * dty) / 12.0
    by += (ptz * dvx - ptx * dvz + pvz * dtx - pvx * dtz) / 12.0
    bz += (ptx * dvy - pty * dvx + pvx * dty - pvy * dtx) / 12.0
    # u = C_nb dv_b
    ux = c00 * bx + c01 * by + c02 * bz
    uy = c10 * bx + c11 * by + c12 * bz
    uz = c20 * bx + c21 * by + c22 * bz
    # dv_n = u - 1/2 zeta x u
    dnx = ux - 0.5 * (zy * uz - zz * uy)
    dny = uy - 0.5 * (zz * ux - zx * uz)
    dnz = uz - 0.5 * (zx * uy - zy * ux)
    # Coriolis: w = 2 omega_ie_n + omega_en_n; a_c = w x v_mid
    wx = 2.0 * wie_n + wen_n
    wy = wen_e
    wz = 2.0 * wie_d + wen_d
    acx = wy * vd_m - wz * ve_m
    acy = wz * vn_m - wx * vd_m
    acz = wx * ve_m - wy * vn_m
    # v+ = v + dv_n + (g_n - w x v_mid) dt
    vn1 = vn + dnx - acx * dt
    ve1 = ve + dny - acy * dt
    vd1 = vd + dnz + (g - acz) * dt

    # --- 3. position (trapezoidal velocity, mid-interval radii) ------------------------------
    nav[0] = lat + 0.5 * dt * (vn + vn1) / (R_M + h_m)
    nav[1] = lon + 0.5 * dt * (ve + ve1) / ((R_N + h_m) * math.cos(lat_m))
    nav[2] = h - 0.5 * dt * (vd + vd1)
    nav[3] = vn1
    nav[4] = ve1
    nav[5] = vd1

    # --- 4. attitude ------------------------------------------------------------------------
    # phi = dth + 1/12 dth_prev x dth ; q_b = exp(phi) ; q_n = exp(-zeta)
    b0, b1, b2, b3 = _rotvec_dquat(
        dtx + (pty * dtz - ptz * dty) / 12.0,
        dty + (ptz * dtx - ptx * dtz) / 12.0,
        dtz + (ptx * dty - pty * dtx) / 12.0,
    )
    n0, n1, n2, n3 = _rotvec_dquat(-zx, -zy, -zz)
    # With db = exp(phi) - 1 and dn = exp(-zeta) - 1:
    # q+ = (1 + dn) * q * (1 + db) = q + d,  d = q * db + dn * (q + q * db)
    e0 = q0 * b0 - q1 * b1 - q2 * b2 - q3 * b3
    e1 = q0 * b1 + q1 * b0 + q2 * b3 - q3 * b2
    e2 = q0 * b2 - q1 * b3 + q2 * b0 + q3 * b1
    e3 = q0 * b3 + q1 * b2 - q2 * b1 + q3 * b0
    r0 = q0 + e0
    r1 = q1 + e1
    r2 = q2 + e2
    r3 = q3 + e3
    p0 = q0 + (e0 + (n0 * r0 - n1 * r1 - n2 * r2 - n3 * r3))
    p1 = q1 + (e1 + (n0 * r1 + n1 * r0 + n2 * r3 - n3 * r2))
    p2 = q2 + (e2 + (n0 * r2 - n1 * r3 + n2 * r0 + n3 * r1))
    p3 = q3 + (e3 + (n0 * r3 + n1 * r2 - n2 * r1 + n3 * r0))
    # renormalize: |q| deviates from 1 by O(1e-16) per step
    s = 1.0 / math.sqrt(p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3)
    nav[6] = p0 * s
    nav[7] = p1 * s
    nav[8] = p2 * s
    nav[9] = p3 * s


@numba.njit(cache=True)
def mechanize_kernel(nav0, dv, dth, dt, out):
    """Integrate ``N`` samples: ``out[0] = nav0``, ``out[k]`` after increment ``k`` (k >= 1).

    ``dv``, ``dth`` are (N, 3) and ``dt`` is (N,) with ``dt[k] = t[k] - t[k-1]``; increment 0
    is not integrated, it only serves as the previous interval of the two-sample corrections
    at step 1.
    """
    nav = nav0.copy()
    n = dv.shape[0]
    for j in range(10):
        out[0, j] = nav[j]
    for k in range(1, n):
        strapdown_step(nav, dv[k], dth[k], dv[k - 1], dth[k - 1], dt[k])
        for j in range(10):
            out[k, j] = nav[j]


__all__ = [
    "earth_terms_nb",
    "mechanize_kernel",
    "normal_gravity_nb",
    "radii_nb",
    "strapdown_step",
]
