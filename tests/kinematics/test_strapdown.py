"""Strapdown mechanization against analytic motions with exact IMU increments.

The reference is independent of the code under test: a trajectory is written in closed form
(latitude, longitude, height and their rates, ``q_nb``) as numpy expressions that also accept
complex time, so that the complex-step derivative ``Im f(t + i e) / e`` gives the exact
acceleration ``dv_n/dt`` and quaternion rate. The body rates then follow from the kinematic
equations, ``f_b = C_bn (dv_n/dt - g_n + (2 omega_ie + omega_en) x v_n)`` and
``omega_ib_b = C_bn (omega_ie + omega_en) + omega_nb_b`` with ``omega_nb_b = 2 vec(q* qdot)``,
and the increments are their integrals over each interval by 6-node Gauss-Legendre
quadrature (exact to rounding for these smooth motions).
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from navhealth.kinematics import (
    OMEGA_IE,
    _kernels,
    attitude_error_rad,
    earth,
    mechanize,
    ned_offset_m,
    normal_gravity,
    pack_nav,
    quat_to_dcm,
    stationary_increments,
    unpack_nav,
)
from navhealth.kinematics.earth import E2, A

DEG = np.pi / 180.0
ARCSEC = DEG / 3600.0
TWO_PI = 2.0 * np.pi
_EPS = 1e-30  # complex step
_GL_X, _GL_W = np.polynomial.legendre.leggauss(6)


# --------------------------------------------------------------------------- reference
def _radii_c(lat):
    """Radii of curvature, complex-safe (the textbook formulas, written out again)."""
    w2 = 1.0 - E2 * np.sin(lat) ** 2
    return A * (1.0 - E2) / w2**1.5, A / np.sqrt(w2)


def _qmul(p, q):
    """Hamilton product of quaternion stacks shaped (4, ...)."""
    p0, p1, p2, p3 = p
    q0, q1, q2, q3 = q
    return np.stack(
        [
            p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
            p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
            p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
            p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0,
        ]
    )


def _euler_q(roll, pitch, heading):
    """ZYX Euler angles to q_nb, shaped (4, ...), complex-safe."""
    r, p, y = 0.5 * roll, 0.5 * pitch, 0.5 * heading
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def _kinematics(traj, t):
    """Reference state and exact body rates at real epochs ``t`` (1-D)."""
    lat, lon, h, lat_dot, lon_dot, h_dot, q = traj(t + 1j * _EPS)
    R_M, R_N = _radii_c(lat)
    v = np.stack([(R_M + h) * lat_dot, (R_N + h) * np.cos(lat) * lon_dot, -h_dot])
    a_n = (v.imag / _EPS).T  # dv_n/dt by complex step
    q_dot = q.imag / _EPS
    v_n, q, lat, lon, h = v.real.T, q.real, lat.real, lon.real, h.real
    q_conj = q * np.array([1.0, -1.0, -1.0, -1.0])[:, None]
    omega_nb_b = 2.0 * _qmul(q_conj, q_dot)[1:].T  # qdot = 1/2 q (0, omega_nb_b)
    w_ie = earth.earth_rate_n(lat)
    w_en = earth.transport_rate_n(lat, h, v_n)
    f_n = a_n - earth.gravity_n(lat, h) + np.cross(2.0 * w_ie + w_en, v_n)
    C_nb = quat_to_dcm(q.T)
    f_b = np.einsum("kji,kj->ki", C_nb, f_n)
    omega_ib_b = np.einsum("kji,kj->ki", C_nb, w_ie + w_en) + omega_nb_b
    return lat, lon, h, v_n, q.T, f_b, omega_ib_b


def _increments(traj, t):
    """Exact increments over ``(t[k-1], t[k]]``; row 0 covers ``(t0 - (t1 - t0), t0]``."""
    edges = np.concatenate([[2.0 * t[0] - t[1]], t])
    lo, hi = edges[:-1], edges[1:]
    half = 0.5 * (hi - lo)
    nodes = 0.5 * (lo + hi)[:, None] + half[:, None] * _GL_X
    *_, f_b, w_b = _kinematics(traj, nodes.ravel())
    wts = (half[:, None] * _GL_W)[..., None]
    n = t.shape[0]
    return (f_b.reshape(n, 6, 3) * wts).sum(1), (w_b.reshape(n, 6, 3) * wts).sum(1)


class _Errors:
    """Worst errors of a solution against the reference over all epochs."""

    def __init__(self, sol, ref):
        lat, lon, h, v_n, q = ref
        d = ned_offset_m(sol.lat, sol.lon, sol.h, lat, lon, h)
        self.pos = np.abs(d).max()  # m, worst NED component
        self.horiz = np.linalg.norm(d[:, :2], axis=1).max()
        self.vel = np.abs(sol.v_n - v_n).max()  # m/s
        self.att = attitude_error_rad(sol.q_nb, q).max()  # rad


def _run(traj, t, **kw):
    dv, dth = _increments(traj, t)
    lat, lon, h, v_n, q, _, _ = _kinematics(traj, t)
    sol = mechanize(t, dv, dth, lat0=lat[0], lon0=lon[0], h0=h[0], v_n0=v_n[0], q_nb0=q[0])
    return sol, (lat, lon, h, v_n, q), dv, dth


def _step_loop(nav0, dv, dth, dt, corrections):
    """Python loop over strapdown_step; ``corrections=False`` zeroes the previous samples."""
    nav = nav0.copy()
    zero = np.zeros(3)
    out = np.empty((dv.shape[0], 10))
    out[0] = nav
    for k in range(1, dv.shape[0]):
        pv, pt = (dv[k - 1], dth[k - 1]) if corrections else (zero, zero)
        _kernels.strapdown_step(nav, dv[k], dth[k], pv, pt, dt)
        out[k] = nav
    return out


def _fixed_point(lat0, lon0, h0):
    def position(t):
        z = 0.0 * t
        return lat0 + z, lon0 + z, h0 + z, z, z, z

    return position


# --------------------------------------------------------------------------- stationary
@pytest.mark.parametrize("lat_deg", [0.0, 45.0, 89.0])
def test_stationary_ideal_imu_measures_gravity_and_earth_rate(lat_deg):
    # a check of stationary_increments and the constants, against the published values
    published = {0.0: 9.7803253359, 89.0: None, 45.0: None}[lat_deg]
    lat = lat_deg * DEG
    q = np.array([0.9, 0.1, -0.3, 0.2])
    dt = 0.01
    inc = stationary_increments(lat, 500.0, q, dt)
    g = np.linalg.norm(inc.dv) / dt
    assert abs(g / normal_gravity(lat, 500.0) - 1.0) < 1e-7
    if published is not None:  # at h = 0 the equator must give gamma_e of TR8350.2
        g0 = np.linalg.norm(stationary_increments(lat, 0.0, q, dt).dv) / dt
        assert abs(g0 / published - 1.0) < 1e-7
    assert abs(np.linalg.norm(inc.dtheta) / dt - 7.292115e-5) < 1e-10
    # in NED the increments are the exact physical vectors
    C_nb = quat_to_dcm(q / np.linalg.norm(q))
    np.testing.assert_allclose(C_nb @ inc.dv / dt, [0, 0, -normal_gravity(lat, 500.0)], atol=1e-12)
    w = C_nb @ inc.dtheta / dt
    np.testing.assert_allclose(w, OMEGA_IE * np.array([np.cos(lat), 0, -np.sin(lat)]), atol=1e-18)


@pytest.mark.parametrize(
    ("lat_deg", "euler_deg"),
    [(0.0, (0.0, 0.0, 0.0)), (45.0, (10.0, -5.0, 135.0)), (-70.0, (-30.0, 60.0, -20.0))],
)
def test_stationary_one_hour_stays_put(lat_deg, euler_deg):
    lat, lon, h = lat_deg * DEG, 30.0 * DEG, 250.0
    q = _euler_q(*(np.deg2rad(euler_deg)))
    n = 360_001  # 1 h at 100 Hz
    t = np.arange(n) * 0.01
    inc = stationary_increments(lat, h, q, 0.01)
    dv = np.tile(inc.dv, (n, 1))
    dth = np.tile(inc.dtheta, (n, 1))
    sol = mechanize(t, dv, dth, lat0=lat, lon0=lon, h0=h, v_n0=np.zeros(3), q_nb0=q)
    d = ned_offset_m(sol.lat, sol.lon, sol.h, lat, lon, h)
    # rounding only: horizontal errors stay below a micrometre; the vertical channel is
    # unstable (e-folding time sqrt(R / 2g) ~ 570 s) and grows 1e-13 m/s to micrometres
    assert np.abs(d[:, :2]).max() < 1e-6  # m, over the whole hour
    assert np.abs(d[:, 2]).max() < 1e-4
    assert np.abs(sol.v_n).max() < 1e-7  # m/s
    assert attitude_error_rad(sol.q_nb, q).max() < 1e-11  # rad


# --------------------------------------------------------------------------- steady flight
def test_constant_velocity_east_along_a_parallel():
    # level flight due east at 250 m/s along the 60 deg parallel for 1 h, body aligned with NED.
    # Body rates are constant, so the increments are exactly rate * dt.
    lat, lon0, h = 60.0 * DEG, 0.0, 10_000.0
    v_n = np.array([0.0, 250.0, 0.0])
    q = np.array([1.0, 0.0, 0.0, 0.0])
    _, R_N = earth.radii(lat)
    w_ie = earth.earth_rate_n(lat)
    w_en = earth.transport_rate_n(lat, h, v_n)
    f_n = np.cross(2.0 * w_ie + w_en, v_n) - earth.gravity_n(lat, h)  # dv_n/dt = 0
    dt = 0.01
    n = 360_001
    t = np.arange(n) * dt
    dv = np.tile(f_n * dt, (n, 1))
    dth = np.tile((w_ie + w_en) * dt, (n, 1))
    sol = mechanize(t, dv, dth, lat0=lat, lon0=lon0, h0=h, v_n0=v_n, q_nb0=q)
    lon_ref = lon0 + v_n[1] * t / ((R_N + h) * np.cos(lat))
    d = ned_offset_m(sol.lat, sol.lon, sol.h, lat, lon_ref, h)
    assert np.abs(d).max() < 1e-3  # m after 900 km
    assert np.abs(sol.v_n - v_n).max() < 1e-7
    assert attitude_error_rad(sol.q_nb, q).max() < 1e-10


# --------------------------------------------------------------------------- maneuvers
def _maneuvering(lat0=50.0 * DEG, lon0=10.0 * DEG, h0=3000.0, vib=0.0):
    """Smooth flight: weaving ground track 150-330 m/s, climbing, banking to 34 deg."""
    R0 = 6.37e6
    wn, we, wh = TWO_PI / 300, TWO_PI / 200, TWO_PI / 240
    c0 = np.cos(lat0)

    def traj(t):
        lat = lat0 + (150 * t + 3000 * np.sin(wn * t)) / R0
        lat_dot = (150 + 3000 * wn * np.cos(wn * t)) / R0
        lon = lon0 + (100 * t + 5000 * np.sin(we * t)) / (R0 * c0)
        lon_dot = (100 + 5000 * we * np.cos(we * t)) / (R0 * c0)
        h = h0 + 500 * (1 - np.cos(wh * t)) + 2 * t
        h_dot = 500 * wh * np.sin(wh * t) + 2
        roll = 0.6 * np.sin(TWO_PI * t / 90) + vib * np.sin(TWO_PI * 3 * t)
        pitch = 0.15 * np.sin(TWO_PI * t / 60 + 1) + vib * np.cos(TWO_PI * 3 * t)
        heading = 0.3 + TWO_PI * t / 400 + 0.5 * np.sin(TWO_PI * t / 150)
        return lat, lon, h, lat_dot, lon_dot, h_dot, _euler_q(roll, pitch, heading)

    return traj


def test_maneuvering_flight_20_min_closure():
    t = np.arange(120_001) * 0.01
    sol, ref, _, _ = _run(_maneuvering(), t)
    e = _Errors(sol, ref)
    # acceptance for the simulator closure is 0.5 m, 2 mm/s, 5 arcsec; the mechanization
    # itself does three orders of magnitude better on exact increments
    assert e.pos < 1e-3
    assert e.vel < 1e-5
    assert e.att < 0.01 * ARCSEC


def test_maneuvering_flight_1_h_horizontal():
    t = np.arange(360_001) * 0.01
    sol, ref, _, _ = _run(_maneuvering(), t)
    e = _Errors(sol, ref)
    assert e.horiz < 2e-3  # m (acceptance of the simulator closure: 5 m)
    assert e.att < 0.01 * ARCSEC


def test_maneuvering_with_3hz_angular_vibration():
    # 2 mrad coning-like vibration at 3 Hz on top of the maneuvers: the two-sample coning
    # residual (~(Omega dt)^2 of the coning rate) sets the attitude drift
    t = np.arange(30_001) * 0.01
    sol, ref, _, _ = _run(_maneuvering(vib=2e-3), t)
    e = _Errors(sol, ref)
    assert e.att < 0.15 * ARCSEC
    assert e.vel < 1e-4
    assert e.pos < 0.03


def test_jittered_time_steps():
    rng = np.random.default_rng(11)
    dt = 0.01 * (1.0 + rng.uniform(-0.05, 0.05, 6000))
    t = np.concatenate([[0.0], np.cumsum(dt)])
    sol, ref, _, _ = _run(_maneuvering(), t)
    e = _Errors(sol, ref)
    assert e.pos < 1e-3
    assert e.vel < 1e-5
    assert e.att < 0.05 * ARCSEC


# --------------------------------------------------------------------------- coning, sculling
def test_coning_correction():
    # classic coning at a fixed point: the body axis x sweeps a cone of half-angle a at Omega,
    # q_nb(t) = q0 * [cos(a/2), 0, sin(a/2) cos(Omega t), sin(a/2) sin(Omega t)]
    a, Om = 1.0 * DEG, TWO_PI * 2.0
    q0 = _euler_q(0.1, -0.2, 0.7)[:, None]
    position = _fixed_point(40.0 * DEG, 0.0, 100.0)

    def traj(t):
        one = np.ones_like(t)
        cone = np.stack(
            [
                np.cos(a / 2) * one,
                0 * t,
                np.sin(a / 2) * np.cos(Om * t),
                np.sin(a / 2) * np.sin(Om * t),
            ]
        )
        return *position(t), _qmul(q0, cone)

    t = np.arange(6001) * 0.01
    # closed form of the coning body rate (independent of the complex-step reference):
    # omega_b = Omega [-2 sin^2(a/2), -sin a sin(Omega t), sin a cos(Omega t)] + earth rate
    tc = np.array([0.123, 1.7])
    *_, w_b = _kinematics(traj, tc)
    lat, _, h, _, q, _, _ = _kinematics(traj, tc)
    w_ie_b = np.einsum("kji,kj->ki", quat_to_dcm(q), earth.earth_rate_n(lat))
    w_cone = Om * np.stack(
        [
            -2 * np.sin(a / 2) ** 2 * np.ones(2),
            -np.sin(a) * np.sin(Om * tc),
            np.sin(a) * np.cos(Om * tc),
        ],
        -1,
    )
    np.testing.assert_allclose(w_b - w_ie_b, w_cone, atol=1e-15)

    dv, dth = _increments(traj, t)
    lat, lon, h, v_n, q, _, _ = _kinematics(traj, t)
    nav0 = pack_nav(lat[0], lon[0], h[0], v_n[0], q[0])
    with_c = _step_loop(nav0, dv, dth, 0.01, corrections=True)
    without = _step_loop(nav0, dv, dth, 0.01, corrections=False)
    err_with = attitude_error_rad(with_c[:, 6:], q).max()
    err_without = attitude_error_rad(without[:, 6:], q).max()
    # uncorrected drift: the commutativity error a^2 Omega^3 dt^2 / 12 = 5e-6 rad/s (62" in
    # 60 s); the two-sample residual is O((Omega dt)^2) of that (measured 0.20")
    assert err_without > 50 * ARCSEC
    assert err_with < 0.25 * ARCSEC
    assert err_with < err_without / 200
    # the kernel loop and mechanize agree
    np.testing.assert_allclose(
        mechanize(t, dv, dth, lat0=lat[0], lon0=lon[0], h0=h[0], v_n0=v_n[0], q_nb0=q[0]).q_nb,
        with_c[:, 6:],
        atol=1e-15,
    )


def test_sculling_correction():
    # sculling: roll oscillation theta0 sin(Omega t) with an in-phase lateral acceleration
    # A sin(Omega t) (east displacement -A/Omega^2 sin(Omega t)); single-axis rotation, so
    # there is no coning and the difference comes from sculling alone.
    th0, acc, Om = 0.5 * DEG, 2.0, TWO_PI * 4.0
    lat0, lon0, h0 = 30.0 * DEG, 0.0, 0.0
    _, R_N = earth.radii(lat0)
    k = 1.0 / ((R_N + h0) * np.cos(lat0))

    def traj(t):
        z = 0.0 * t
        lon = lon0 - k * acc / Om**2 * np.sin(Om * t)
        lon_dot = -k * acc / Om * np.cos(Om * t)
        return lat0 + z, lon, h0 + z, z, lon_dot, z, _euler_q(th0 * np.sin(Om * t), z, z)

    t = np.arange(6001) * 0.01
    dv, dth = _increments(traj, t)
    lat, lon, h, v_n, q, _, _ = _kinematics(traj, t)
    nav0 = pack_nav(lat[0], lon[0], h[0], v_n[0], q[0])
    with_c = _step_loop(nav0, dv, dth, 0.01, corrections=True)
    without = _step_loop(nav0, dv, dth, 0.01, corrections=False)
    err_with = np.abs(with_c[:, 3:6] - v_n).max()
    err_without = np.abs(without[:, 3:6] - v_n).max()
    # rectified sculling 1/2 theta0 A = 8.7e-3 m/s^2; without the correction the error grows
    # at ~(Omega dt)^2 / 6 of it (5.4e-3 m/s in 60 s), with it at ~1/80 of that (6.6e-5 m/s)
    assert err_without > 3e-3
    assert err_with < 1e-4
    assert err_with < err_without / 50


# --------------------------------------------------------------------------- API
def test_pack_unpack_and_validation():
    nav = pack_nav(0.5, -1.0, 12.0, [1.0, 2.0, 3.0], [2.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(nav, [0.5, -1.0, 12.0, 1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0])
    s = unpack_nav(nav)
    assert (s.lat, s.lon, s.h) == (0.5, -1.0, 12.0)
    np.testing.assert_array_equal(s.v_n, [1, 2, 3])
    with pytest.raises(ValueError):
        pack_nav(2.0, 0.0, 0.0, [0, 0, 0], [1, 0, 0, 0])  # |lat| > pi/2: degrees by mistake
    with pytest.raises(ValueError):
        pack_nav(0.1, 0.0, 0.0, [0, 0], [1, 0, 0, 0])
    with pytest.raises(ValueError):
        unpack_nav(np.zeros(9))
    t = np.array([0.0, 0.01, 0.01])
    z = np.zeros((3, 3))
    kw = dict(lat0=0.1, lon0=0.0, h0=0.0, v_n0=[0, 0, 0], q_nb0=[1, 0, 0, 0])
    with pytest.raises(ValueError, match="strictly increasing"):
        mechanize(t, z, z, **kw)
    with pytest.raises(ValueError):
        mechanize(t[:2], z, z, **kw)
    with pytest.raises(ValueError):
        mechanize([0.0, np.nan, 1.0], z, z, **kw)
    sol = mechanize([0.0], np.zeros((1, 3)), np.zeros((1, 3)), **kw)
    assert len(sol) == 1 and sol.state(0).lat == 0.1
    np.testing.assert_allclose(sol.euler, [[0.0, 0.0, 0.0]])
    np.testing.assert_allclose(sol.C_nb[0], np.eye(3))


_NOJIT_SCRIPT = """
import json, sys
import numpy as np
from navhealth.kinematics import _kernels
data = json.loads(sys.stdin.read())
out = np.empty((len(data["dt"]), 10))
_kernels.mechanize_kernel(np.array(data["nav0"]), np.array(data["dv"]), np.array(data["dth"]),
                          np.array(data["dt"]), out)
e = np.empty(9)
_kernels.earth_terms_nb(0.7, 100.0, np.array([1.0, 2.0, 3.0]), e)
g = _kernels.normal_gravity_nb(0.7, 100.0)
rm, rn = _kernels.radii_nb(0.7)
print(json.dumps({"out": out.tolist(), "earth": e.tolist(), "g": g, "r": [rm, rn],
                  "jit": hasattr(_kernels.mechanize_kernel, "py_func")}))
"""


def test_kernels_without_jit_match_compiled():
    # runs the kernels as plain Python (coverage of their lines) and compares with the JIT
    rng = np.random.default_rng(7)
    n = 12
    nav0 = pack_nav(0.7, 0.2, 300.0, [50.0, -20.0, 1.0], [0.9, 0.1, 0.2, -0.3])
    dv = np.ascontiguousarray(rng.normal(0, 0.05, (n, 3)) + [0, 0, -0.098])
    dth = np.ascontiguousarray(rng.normal(0, 1e-3, (n, 3)))
    dth[3] = 1e-7  # exercises the small-angle series of exp(phi)
    dt = np.full(n, 0.01)
    payload = json.dumps(
        {"nav0": nav0.tolist(), "dv": dv.tolist(), "dth": dth.tolist(), "dt": dt.tolist()}
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    res = subprocess.run(
        [sys.executable, "-c", _NOJIT_SCRIPT],
        input=payload,
        capture_output=True,
        text=True,
        env=env,
        check=True,
        timeout=120,
    )
    got = json.loads(res.stdout)
    assert got["jit"] is False
    out = np.empty((n, 10))
    _kernels.mechanize_kernel(nav0, dv, dth, dt, out)
    np.testing.assert_allclose(np.array(got["out"]), out, rtol=1e-13, atol=1e-13)
    e = np.empty(9)
    _kernels.earth_terms_nb(0.7, 100.0, np.array([1.0, 2.0, 3.0]), e)
    np.testing.assert_allclose(got["earth"], e, rtol=1e-14)
    assert got["g"] == pytest.approx(_kernels.normal_gravity_nb(0.7, 100.0), rel=1e-15)
    np.testing.assert_allclose(got["r"], _kernels.radii_nb(0.7), rtol=1e-15)
