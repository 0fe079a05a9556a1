"""Throughput of the strapdown mechanization (``make bench``; not part of ``make test``).

Measures ``mechanize_kernel`` on 2 million IMU samples (after a warm-up call that compiles or
loads it) against the target of 2 million samples/s on one core, and against a baseline
measured in the same run: the same algorithm written as a plain numpy loop, one step per
Python iteration, on a short slice.
"""

from __future__ import annotations

import time

import numpy as np

from navhealth.kinematics import _kernels, earth, rotations
from navhealth.kinematics.strapdown import pack_nav

TARGET = 2.0e6  # samples/s, one core


def _inputs(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    dt = np.full(n, 0.01)
    dv = rng.normal(0.0, 2e-3, (n, 3))
    dv[:, 2] -= 9.8 * 0.01
    dth = rng.normal(0.0, 3e-4, (n, 3))
    nav0 = pack_nav(np.deg2rad(55.0), np.deg2rad(37.0), 3000.0, [150.0, 80.0, -2.0], [1, 0, 0, 0])
    return nav0, np.ascontiguousarray(dv), np.ascontiguousarray(dth), dt


def _numpy_step(nav, dv, dth, dv_prev, dth_prev, dt):
    """The same step as the kernel, written with the numpy functions of earth and rotations."""
    lat, lon, h = nav[0], nav[1], nav[2]
    v, q = nav[3:6], nav[6:10]
    C = rotations.quat_to_dcm(q)
    w = 2.0 * earth.earth_rate_n(lat) + earth.transport_rate_n(lat, h, v)
    v_mid = v + 0.5 * (C @ dv + (earth.gravity_n(lat, h) - np.cross(w, v)) * dt)
    R_M, _ = earth.radii(lat)
    lat_m = lat + 0.25 * dt * (v[0] + v_mid[0]) / (R_M + h)
    h_m = h - 0.25 * dt * (v[2] + v_mid[2])
    R_M, R_N = earth.radii(lat_m)
    w_ie = earth.earth_rate_n(lat_m)
    w_en = earth.transport_rate_n(lat_m, h_m, v_mid)
    zeta = (w_ie + w_en) * dt
    r = np.cross(dth, dv)
    dv_b = dv + 0.5 * r + np.cross(dth, r) / 6.0
    dv_b += (np.cross(dth_prev, dv) + np.cross(dv_prev, dth)) / 12.0
    u = C @ dv_b
    v1 = v + u - 0.5 * np.cross(zeta, u)
    v1 += (earth.gravity_n(lat_m, h_m) - np.cross(2.0 * w_ie + w_en, v_mid)) * dt
    out = np.empty(10)
    out[0] = lat + 0.5 * dt * (v[0] + v1[0]) / (R_M + h_m)
    out[1] = lon + 0.5 * dt * (v[1] + v1[1]) / ((R_N + h_m) * np.cos(lat_m))
    out[2] = h - 0.5 * dt * (v[2] + v1[2])
    out[3:6] = v1
    phi = dth + np.cross(dth_prev, dth) / 12.0
    qn = rotations.quat_multiply(
        rotations.rotvec_to_quat(-zeta),
        rotations.quat_multiply(q, rotations.rotvec_to_quat(phi)),
    )
    out[6:10] = qn / np.linalg.norm(qn)
    return out


def _numpy_loop(nav0, dv, dth, dt):
    out = np.empty((dv.shape[0], 10))
    out[0] = nav0
    for k in range(1, dv.shape[0]):
        out[k] = _numpy_step(out[k - 1], dv[k], dth[k], dv[k - 1], dth[k - 1], dt[k])
    return out


def main() -> None:
    n_fast, n_slow = 2_000_000, 3_000
    nav0, dv, dth, dt = _inputs(n_fast)
    out = np.empty((n_fast, 10))
    _kernels.mechanize_kernel(nav0, dv[:16], dth[:16], dt[:16], out[:16])  # compile / load
    _kernels.mechanize_kernel(nav0, dv, dth, dt, out)  # touch the output pages
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        _kernels.mechanize_kernel(nav0, dv, dth, dt, out)
        best = min(best, time.perf_counter() - t0)
    rate = n_fast / best

    t0 = time.perf_counter()
    ref = _numpy_loop(nav0, dv[:n_slow], dth[:n_slow], dt[:n_slow])
    base = n_slow / (time.perf_counter() - t0)
    # the baseline is the same algorithm: it must agree with the kernel
    agree = np.abs(ref - out[:n_slow]).max()

    print(f"{'quantity':<40}{'measured':>14}{'target':>14}{'ratio':>10}")
    print(f"{'mechanize_kernel [samples/s]':<40}{rate:>14.3e}{TARGET:>14.3e}{rate / TARGET:>10.2f}")
    print(f"{'numpy per-step loop [samples/s]':<40}{base:>14.3e}{'':>14}{'':>10}")
    print(f"{'speed-up kernel / numpy loop':<40}{rate / base:>14.0f}{'':>14}{'':>10}")
    print(f"{'max |kernel - numpy| over the slice':<40}{agree:>14.1e}{'':>14}{'':>10}")


if __name__ == "__main__":
    main()
