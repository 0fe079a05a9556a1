"""Simulated GNSS timing and geometry: phase, jitter, latency, lever arm, any rate ratio.

Independent references: the state between IMU samples is checked against a trajectory
integrated at twice the rate (its odd samples), the antenna velocity against the time
derivative of the antenna position, and the timing against the settings' definitions.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from navhealth.kinematics.earth import ned_offset_m
from navhealth.kinematics.rotations import attitude_error_rad, dcm_to_quat
from navhealth.simulation import Trajectory, reference_flight, simulate_flight
from navhealth.simulation.sampling import antenna, state_at


@pytest.fixture(scope="module")
def fine() -> Trajectory:
    return reference_flight(600.0, imu_hz=200.0, seed=41)


def _every_other(tr: Trajectory) -> Trajectory:
    sl = slice(0, None, 2)
    return Trajectory(
        t=tr.t[sl], lat=tr.lat[sl], lon=tr.lon[sl], h=tr.h[sl], v_n=tr.v_n[sl],
        q_nb=tr.q_nb[sl], dv=tr.dv[sl], dtheta=tr.dtheta[sl], segments=tr.segments,
        imu_hz=tr.imu_hz / 2, f_b=tr.f_b[sl], omega_ib_b=tr.omega_ib_b[sl],
    )  # fmt: skip


def test_state_between_samples_matches_a_finer_integration(fine):
    """Interpolated at 100 Hz midpoints = the 200 Hz trajectory's own samples there."""
    coarse = _every_other(fine)
    odd = slice(1, len(fine.t) - 1, 2)
    st = state_at(coarse, fine.t[odd])
    dp = ned_offset_m(st.lat, st.lon, st.h, fine.lat[odd], fine.lon[odd], fine.h[odd])
    assert np.abs(dp).max() < 1e-5  # m
    assert np.abs(st.v_n - fine.v_n[odd]).max() < 1e-5  # m/s
    assert attitude_error_rad(dcm_to_quat(st.C_nb), fine.q_nb[odd]).max() < 2e-5  # rad
    assert np.abs(st.omega_ib_b - fine.omega_ib_b[odd]).max() < 1e-3  # rad/s
    # and the motion is not trivial there: a linear interpolation of velocity errs far more
    lin = 0.5 * (coarse.v_n[:-1] + coarse.v_n[1:])[: st.v_n.shape[0]]
    assert np.abs(lin - fine.v_n[odd]).max() > 100 * np.abs(st.v_n - fine.v_n[odd]).max()


def test_antenna_velocity_is_the_derivative_of_its_position(fine):
    """Central difference of the antenna track over +-1 sample (the trajectory's own samples,
    no interpolation), in the NED frame at the antenna, against v_n + C_nb (omega_nb_b x l);
    difference error O(dt^2 l |omega''|)."""
    lever = np.array([10.0, -2.0, 1.5])
    k = np.arange(20000, 100000, 200)
    dt = fine.t[1] - fine.t[0]
    p0, v0 = antenna(state_at(fine, fine.t[k]), lever)
    pm, _ = antenna(state_at(fine, fine.t[k - 1]), lever)
    pp, _ = antenna(state_at(fine, fine.t[k + 1]), lever)
    d = ned_offset_m(pp[:, 0], pp[:, 1], pp[:, 2], pm[:, 0], pm[:, 1], pm[:, 2]) / (2 * dt)
    v_imu = fine.v_n[k]
    assert np.abs(v0 - v_imu).max() > 0.1  # the lever term matters on this flight
    # the difference's own error is 1.7e-5 m/s on the IMU track alone here, and terms of order
    # v |l| / R (3e-4 m/s at most on this flight) are first-order only in the local frames
    np.testing.assert_allclose(d, v0, atol=1.5e-4)


def test_phase_jitter_latency_and_lever_arm_in_the_log(fine):
    tr = _every_other(fine)
    period = 0.1
    log = simulate_flight(tr, seed=5, imu_hz=100.0, gnss_hz=10.0, gnss_phase_s=0.013,
                          gnss_jitter_s=0.002, gnss_latency_s=0.25, lever_arm_m=(10, 0, -1),
                          ideal=True)  # fmt: skip
    assert log.manifest.gnss_latency_s == 0.25
    assert log.manifest.lever_arm_m == (10.0, 0.0, -1.0)
    tv = log.gnss.t - 0.25  # stamps = validity + latency
    j = np.round((tv - 0.013) / period)
    e = tv - 0.013 - j * period
    assert np.array_equal(j, np.arange(j.size))  # one fix per period, in order
    M = e.size
    lo, hi = stats.chi2.ppf([1e-6, 1 - 1e-6], M) / M
    assert lo < np.mean(e**2) / 0.002**2 < hi
    # ideal: the fixes are exactly the antenna at their times of validity
    pos, vel = antenna(state_at(tr, tv), (10.0, 0.0, -1.0))
    np.testing.assert_allclose(np.radians(log.gnss.lat_deg), pos[:, 0], rtol=0, atol=1e-13)
    np.testing.assert_allclose(log.gnss.v_n, vel, atol=1e-12)
    np.testing.assert_allclose(log.air.t, tv, atol=1e-12)  # baro at validity, no latency
    # undeclared latency: same late stamps, nothing in the manifest
    late = simulate_flight(tr, seed=5, imu_hz=100.0, gnss_latency_s=0.25,
                           gnss_latency_declared=False, ideal=True)  # fmt: skip
    assert late.manifest.gnss_latency_s == 0.0
    np.testing.assert_allclose(late.gnss.t, np.arange(late.gnss.t.size) * 0.1 + 0.25)


def test_default_timing_is_unchanged():
    """No phase, jitter, latency or lever arm: fixes on every decim-th IMU sample, as before."""
    tr = reference_flight(600.0, imu_hz=100.0, seed=42)
    log = simulate_flight(tr, seed=42, ideal=True)
    np.testing.assert_array_equal(log.gnss.t, tr.t[::10])
    np.testing.assert_array_equal(log.gnss.alt_m, tr.h[::10])
    assert log.manifest.gnss_latency_s == 0.0


@pytest.mark.parametrize(("imu_hz", "gnss_hz"), [(50.0, 20.0), (400.0, 1.0), (100.0, 3.0)])
def test_any_rate_ratio(imu_hz, gnss_hz):
    tr = reference_flight(600.0, imu_hz=imu_hz, seed=43)
    log = simulate_flight(tr, seed=43, imu_hz=imu_hz, gnss_hz=gnss_hz, ideal=True)
    n = int(np.floor(600.0 * gnss_hz + 1e-9)) + 1
    np.testing.assert_allclose(log.gnss.t, np.arange(n) / gnss_hz, atol=1e-12)
    st = state_at(tr, log.gnss.t)
    np.testing.assert_allclose(log.gnss.v_n, st.v_n, atol=1e-12)
