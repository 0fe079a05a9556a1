"""Closure: the mechanization on the simulator's ideal increments reproduces the trajectory.

The simulator (:mod:`navhealth.simulation.trajectory`) derives its increments from the
continuous kinematics of the flight (analytic profiles, Gauss-Legendre integrals of f_b and
omega_ib_b); the mechanization (:mod:`navhealth.kinematics.strapdown`) integrates them with its
own discrete algorithm (coning, sculling, rotation compensation, mid-interval earth terms).
Pure inertial, no aiding: any inconsistency in either one, in gravity, earth rate, transport
rate or the time tagging of the increments shows as a growing navigation error.

Acceptance (issue): a 20 min manoeuvring flight at 100 Hz within 0.5 m (all three axes),
2 mm/s and 5 arcsec at every epoch; a 1 h flight within 5 m horizontally (the pure-inertial
vertical channel diverges without aiding, so it is bounded over the 20 min only). The last
test shows the bounds have teeth: plausible but wrong increments break them.
"""

from __future__ import annotations

import numpy as np
import pytest

from navhealth.kinematics import attitude_error_rad, mechanize, ned_offset_m, transport_rate_n
from navhealth.kinematics.rotations import quat_to_dcm
from navhealth.simulation.trajectory import Trajectory, reference_flight

ARCSEC = np.pi / (180.0 * 3600.0)


def _errors(tr: Trajectory, dv: np.ndarray, dtheta: np.ndarray) -> dict[str, np.ndarray]:
    sol = mechanize(
        tr.t,
        dv,
        dtheta,
        lat0=tr.lat[0],
        lon0=tr.lon[0],
        h0=tr.h[0],
        v_n0=tr.v_n[0],
        q_nb0=tr.q_nb[0],
    )
    dp = ned_offset_m(sol.lat, sol.lon, sol.h, tr.lat, tr.lon, tr.h)
    return {
        "pos": np.linalg.norm(dp, axis=1),
        "horiz": np.hypot(dp[:, 0], dp[:, 1]),
        "vert": np.abs(dp[:, 2]),
        "vel": np.linalg.norm(sol.v_n - tr.v_n, axis=1),
        "att": attitude_error_rad(sol.q_nb, tr.q_nb),
    }


@pytest.fixture(scope="module")
def flight_20min() -> Trajectory:
    return reference_flight(1200.0, imu_hz=100.0, seed=1)


def test_closure_20_min_manoeuvring_flight(flight_20min: Trajectory) -> None:
    tr = flight_20min
    # the flight does manoeuvre: steep banks, climbs and descents, speed changes
    assert np.rad2deg(np.abs(tr.euler[:, 0])).max() >= 45.0
    assert np.abs(tr.v_n[:, 2]).max() > 5.0
    e = _errors(tr, tr.dv, tr.dtheta)
    assert e["pos"].max() < 0.5  # every epoch, 3-D (includes the vertical channel)
    assert e["vert"].max() < 0.5
    assert e["vel"].max() < 2e-3
    assert e["att"].max() < 5.0 * ARCSEC


def test_closure_1_h_flight_horizontal() -> None:
    tr = reference_flight(3600.0, imu_hz=100.0, seed=0)
    e = _errors(tr, tr.dv, tr.dtheta)
    assert e["horiz"].max() < 5.0
    k20 = int(1200 * tr.imu_hz)
    assert e["vert"][:k20].max() < 0.5  # vertical bounded over the first 20 min


def test_closure_bounds_reject_wrong_increments(flight_20min: Trajectory) -> None:
    """Wrong-but-plausible IMU data must fail the same bounds (the check proves something)."""
    tr = flight_20min
    dt = 1.0 / tr.imu_hz
    # 1. rectangle rule: rates sampled at the interval end times dt (half-sample time shift)
    e = _errors(tr, tr.f_b * dt, tr.omega_ib_b * dt)
    assert e["vel"].max() > 10 * 2e-3 and e["att"].max() > 10 * 5.0 * ARCSEC
    # 2. gyro increments without the transport rate of the NED frame
    C_bn = np.transpose(quat_to_dcm(tr.q_nb), (0, 2, 1))
    w_en_b = np.einsum("kij,kj->ki", C_bn, transport_rate_n(tr.lat, tr.h, tr.v_n))
    e = _errors(tr, tr.dv, tr.dtheta - w_en_b * dt)
    assert e["vel"].max() > 2e-3 and e["pos"].max() > 0.5
    # 3. increments tagged one sample late (dv[k] taken as the interval ending at t[k+1])
    e = _errors(tr, np.roll(tr.dv, 1, axis=0), np.roll(tr.dtheta, 1, axis=0))
    assert e["vel"].max() > 2e-3
