"""simulate_flight: error models, faults, GNSS/baro outputs and truth on small seeded flights.

Most tests use a synthetic stand-in trajectory (any smooth signal will do: the simulator only
adds errors to what it is given), so they need no trajectory integration. Statistical checks
use chi-square(M) quantiles at a two-sided 1e-6 level for sample variances, Bartlett's
autocovariance variance for the Gauss-Markov part (see test_errors.py), and 5 sd otherwise.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from navhealth.kinematics.earth import ned_offset_m, radii
from navhealth.kinematics.rotations import euler_to_quat
from navhealth.sensor_model import SENSORS, default_model, parse_model
from navhealth.simulation import Trajectory, reference_flight, simulate_flight

HZ = 100.0
DT = 1.0 / HZ


def stand_in(n: int, imu_hz: float = HZ) -> Trajectory:
    """A smooth made-up flight: northbound at 100 m/s, gentle rolling, wavy specific force."""
    t = np.arange(n) / imu_hz
    dt = 1.0 / imu_hz
    h = 1000.0 + 20.0 * np.sin(0.05 * t)
    lat0 = np.radians(55.75)
    R_M, _ = radii(lat0)
    lat = lat0 + 100.0 * t / (R_M + 1000.0)
    lon = np.full(n, np.radians(37.6))
    v_n = np.column_stack([np.full(n, 100.0), np.zeros(n), -np.cos(0.05 * t)])
    q_nb = euler_to_quat(0.2 * np.sin(0.1 * t), 0.05 + 0.0 * t, np.full(n, np.radians(30.0)))
    f_b = np.column_stack([0.5 * np.sin(0.3 * t) + 1.0, 0.2 * np.cos(0.7 * t), -9.8 + 0.0 * t])
    w_b = np.column_stack([0.01 * np.sin(t), 0.02 * np.cos(0.5 * t), 0.005 + 0.0 * t])
    return Trajectory(
        t=t,
        lat=lat,
        lon=lon,
        h=h,
        v_n=v_n,
        q_nb=q_nb,
        dv=f_b * dt,
        dtheta=w_b * dt,
        segments=[("cruise", 0.0, float(t[-1]))],
        imu_hz=imu_hz,
        f_b=f_b,
        omega_ib_b=w_b,
    )


def model_with(**axis_fields):
    """Mid-grade model with every IMU axis's fields replaced."""
    d = default_model().to_dict()
    for triad in ("accel", "gyro"):
        for ax in "xyz":
            d[triad][ax].update(axis_fields)
    return parse_model(d)


def chi2_ok(sample_var: float, true_var: float, M: int) -> bool:
    lo, hi = stats.chi2.ppf([5e-7, 1 - 5e-7], M) / M
    return lo < sample_var / true_var < hi


def inc(log):
    return np.hstack([log.imu.dv, log.imu.dtheta])


def ideal_inc(traj):
    return np.hstack([traj.dv, traj.dtheta])


def gnss_ned_error(log, traj):
    k = np.searchsorted(traj.t, log.gnss.t)
    return ned_offset_m(
        np.radians(log.gnss.lat_deg),
        np.radians(log.gnss.lon_deg),
        log.gnss.alt_m,
        traj.lat[k],
        traj.lon[k],
        traj.h[k],
    )


TRAJ = stand_in(2001)  # 20 s


def test_ideal_gives_exactly_the_trajectory():
    log = simulate_flight(TRAJ, ideal=True, with_truth=True)
    np.testing.assert_array_equal(log.imu.dv, TRAJ.dv)
    np.testing.assert_array_equal(log.imu.dtheta, TRAJ.dtheta)
    np.testing.assert_array_equal(log.imu.t, TRAJ.t)
    k = np.arange(0, 2001, 10)
    np.testing.assert_array_equal(log.gnss.t, TRAJ.t[k])
    np.testing.assert_allclose(log.gnss.lat_deg, np.degrees(TRAJ.lat[k]), rtol=0, atol=1e-13)
    np.testing.assert_array_equal(log.gnss.alt_m, TRAJ.h[k])
    np.testing.assert_array_equal(log.gnss.v_n, TRAJ.v_n[k])
    np.testing.assert_array_equal(log.air.baro_alt_m, TRAJ.h[k])
    assert np.all(log.truth.accel_err == 0) and np.all(log.truth.gyro_err == 0)


def test_manifest_clock_and_initial_state():
    log = simulate_flight(TRAJ, seed=4, tail="RA-89001")
    m = log.manifest
    assert (m.tail, m.flight_id, m.imu_kind, m.imu_rate_hz, m.gnss_rate_hz) == (
        "RA-89001",
        "RA-89001-0004",
        "increments",
        100.0,
        10.0,
    )
    assert m.sensor_model is None  # the analysis must not see the truth
    assert m.start_utc == "2026-12-01T08:00:00Z" and m.imu_serial == "IMU-SIM-0001"
    assert log.imu.t[0] == 0.0 and log.gnss.t[0] == 0.0 and log.air.t[0] == 0.0
    i = m.initial
    assert i.has_attitude
    assert (i.lat_deg, i.lon_deg, i.alt_m) == pytest.approx((55.75, 37.6, 1000.0), abs=1e-12)
    assert (i.vn, i.ve, i.vd) == (100.0, 0.0, -1.0)
    assert (i.roll_deg, i.pitch_deg, i.heading_deg) == pytest.approx(
        (0.0, np.degrees(0.05), 30.0), abs=1e-9
    )


def test_reproducible_by_seed():
    a = simulate_flight(TRAJ, seed=1, with_truth=True, gnss_outlier_rate=0.1)
    b = simulate_flight(TRAJ, seed=1, with_truth=True, gnss_outlier_rate=0.1)
    c = simulate_flight(TRAJ, seed=2, with_truth=True, gnss_outlier_rate=0.1)
    for x, y in (
        (a.imu.dv, b.imu.dv),
        (a.gnss.lat_deg, b.gnss.lat_deg),
        (a.air.baro_alt_m, b.air.baro_alt_m),
    ):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.truth.gyro_err, b.truth.gyro_err)
    assert not np.array_equal(a.imu.dv, c.imu.dv)
    assert not np.array_equal(a.gnss.v_n, c.gnss.v_n)


def test_white_noise_density_of_the_increments():
    traj = stand_in(100_001)
    model = model_with(bias_sigma=1e-15)  # leave only white noise
    log = simulate_flight(traj, true_model=model, seed=3)
    noise = inc(log) - ideal_inc(traj)
    M = noise.shape[0]
    for i, name in enumerate(SENSORS):
        N = model.axis(name).noise_density
        assert chi2_ok(np.mean(noise[:, i] ** 2), N**2 * DT, M), name  # Var = N^2 dt
        rho1 = np.dot(noise[:-1, i], noise[1:, i]) / np.dot(noise[:, i], noise[:, i])
        assert abs(rho1) < 5 / np.sqrt(M), name
    # the six axes are independent
    c = np.corrcoef(noise.T)
    assert np.all(np.abs(c[np.triu_indices(6, 1)]) < 5 / np.sqrt(M))


def test_truth_error_is_the_gauss_markov_part_with_its_autocovariance():
    # tau = 1 s, T = 1000 s: 4.5 Bartlett sd is about 20 % of sigma^2 at lag 0
    traj = stand_in(100_001)
    sigma, tau = 2e-3, 1.0
    model = model_with(bias_sigma=sigma, tau_s=tau)
    log = simulate_flight(traj, true_model=model, seed=8, with_truth=True)
    err = np.hstack([log.truth.accel_err, log.truth.gyro_err])
    # white part = measured - ideal - truth error: density as specified
    white = inc(log) - ideal_inc(traj) - err * DT
    M = err.shape[0]
    phi = np.exp(-DT / tau)
    for i in range(6):
        N = model.axis(SENSORS[i]).noise_density
        assert chi2_ok(np.mean(white[:, i] ** 2), N**2 * DT, M)
        for m in (0, 100):
            r = np.dot(err[: M - m, i], err[m:, i]) / (M - m)
            p2 = phi**2
            sd = sigma**2 * np.sqrt(
                (
                    (1 + p2) / (1 - p2)
                    + (2 * m + 1) * phi ** (2 * m)
                    + 2 * phi ** (2 * m + 2) / (1 - p2)
                )
                / M
            )
            assert abs(r - sigma**2 * np.exp(-m * DT / tau)) < 4.5 * sd, (i, m)


def test_scale_factor_multiplies_the_true_signal_and_enters_the_truth():
    sf_sigma = 1e-3
    model = model_with(bias_sigma=1e-15, noise_density=1e-15, scale_factor_sigma=sf_sigma)
    draws = []
    for seed in range(40):
        log = simulate_flight(TRAJ, true_model=model, seed=seed, with_truth=True)
        u = ideal_inc(TRAJ)
        d = inc(log) - u
        s = np.sum(d * u, axis=0) / np.sum(u * u, axis=0)  # least squares d = s u per axis
        np.testing.assert_allclose(d, s * u, rtol=0, atol=1e-14)  # y = u (1 + s) exactly
        err = np.hstack([log.truth.accel_err, log.truth.gyro_err])
        np.testing.assert_allclose(err * DT, s * u, rtol=0, atol=1e-14)
        assert np.all(np.abs(s) > 0)
        draws.extend(s)
    M = len(draws)
    assert chi2_ok(np.mean(np.square(draws)), sf_sigma**2, M)


def test_turn_on_bias_adds_a_constant_of_the_specified_sigma():
    model = model_with(bias_sigma=1e-15, noise_density=1e-15, turn_on_bias_sigma=5e-3)
    short = stand_in(11)
    b = []
    for seed in range(300):
        err = simulate_flight(
            short, true_model=model, seed=seed, with_truth=True, with_baro=False
        ).truth
        e = np.hstack([err.accel_err, err.gyro_err])
        np.testing.assert_allclose(e, e[:1].repeat(len(e), 0), atol=1e-12)
        b.extend(e[0])
    assert chi2_ok(np.mean(np.square(b)), 5e-3**2, len(b))


# ---- faults: same seed with and without the fault differ by exactly the fault --------------


def _pair(fault: str, **kw):
    base = simulate_flight(TRAJ, seed=5, with_truth=True, **kw)
    hit = simulate_flight(TRAJ, seed=5, with_truth=True, faults=[fault], **kw)
    return base, hit


def test_step_on_an_epoch_and_between_epochs():
    base, hit = _pair("accel_y:step:5:0.02")
    d = inc(hit) - inc(base)
    t = TRAJ.t
    np.testing.assert_array_equal(d[:, [0, 2, 3, 4, 5]], 0.0)
    np.testing.assert_allclose(d[t <= 5.0, 1], 0.0, atol=0)  # nothing up to START
    np.testing.assert_allclose(d[t > 5.0, 1], 0.02 * DT, rtol=1e-9)  # offset * dt afterwards
    np.testing.assert_allclose(
        hit.truth.accel_err[t > 5, 1] - base.truth.accel_err[t > 5, 1], 0.02, rtol=1e-6
    )
    base, hit = _pair("accel_y:step:5.003:0.02:2")
    d = (inc(hit) - inc(base))[:, 1]
    k = np.searchsorted(t, 5.003)  # the increment (5.00, 5.01] is hit for 7 ms
    assert d[k] == pytest.approx(0.02 * 0.007, rel=1e-6)
    np.testing.assert_allclose(d[k + 1 : k + 200], 0.02 * DT, rtol=1e-9)
    assert d[k + 200] == pytest.approx(0.02 * 0.003, rel=1e-6)  # window ends at 7.003
    np.testing.assert_array_equal(d[:k], 0.0)
    np.testing.assert_array_equal(d[k + 201 :], 0.0)


def test_ramp_grows_from_start():
    base, hit = _pair("gyro_x:ramp:10:1e-5")
    d = (inc(hit) - inc(base))[:, 3]
    t = TRAJ.t
    np.testing.assert_array_equal(d[t <= 10.0], 0.0)
    after = t > 10.0
    expected = 1e-5 * ((t - 10.0) - DT / 2) * DT  # exact integral of the ramp over the interval
    np.testing.assert_allclose(d[after], expected[after], rtol=1e-6)


def test_sigma_magnitude_resolved_against_the_true_model():
    model = model_with(bias_sigma=2e-6)
    base, hit = _pair("gyro_z:step:3:20sigma", true_model=model)
    d = (inc(hit) - inc(base))[:, 5]
    np.testing.assert_allclose(d[TRAJ.t > 3.0], 20 * 2e-6 * DT, rtol=1e-6)
    np.testing.assert_array_equal(d[TRAJ.t <= 3.0], 0.0)


def test_noise_fault_multiplies_the_density_from_start():
    traj = stand_in(60_001)
    model = model_with(bias_sigma=1e-15)
    base = simulate_flight(traj, seed=2, true_model=model, with_truth=True)
    hit = simulate_flight(
        traj, seed=2, true_model=model, with_truth=True, faults=["accel_z:noise:100:4"]
    )
    t = traj.t
    np.testing.assert_array_equal(hit.imu.dv[t < 100, 2], base.imu.dv[t < 100, 2])
    noise = hit.imu.dv[:, 2] - traj.dv[:, 2]
    after = t > 100.0
    N = model.axis("accel_z").noise_density
    assert chi2_ok(np.mean(noise[after] ** 2), (4 * N) ** 2 * DT, int(after.sum()))
    np.testing.assert_array_equal(hit.imu.dv[:, :2], base.imu.dv[:, :2])


def test_stuck_freezes_the_output_at_start():
    base, hit = _pair("gyro_y:stuck:7:")
    t = TRAJ.t
    y = hit.imu.dtheta[:, 1]
    np.testing.assert_array_equal(y[t <= 7.0], base.imu.dtheta[t <= 7.0, 1])
    k = np.searchsorted(t, 7.0)
    np.testing.assert_array_equal(y[t > 7.0], y[k])
    # the truth error of a stuck sample is measured minus ideal, whole
    np.testing.assert_allclose(
        hit.truth.gyro_err[t > 7, 1] * DT, y[t > 7] - TRAJ.dtheta[t > 7, 1], atol=1e-18
    )


@pytest.mark.parametrize(
    ("fault", "col", "factor"),
    [("gyro_z:scale:7:0.01", 5, 1.01), ("accel_x:scale:7.003:-2500ppm:5", 0, 0.9975)],
)
def test_scale_multiplies_the_whole_output_after_start(fault, col, factor):
    """Every increment whose mid-interval time is in the window is the fault-free one times
    (1 + MAG), bit for bit up to the product's rounding; the others and other axes unchanged."""
    base, hit = _pair(fault)
    t_mid = TRAJ.t - 0.5 * DT
    start = float(fault.split(":")[2])
    end = start + float(fault.split(":")[4]) if fault.count(":") == 4 else np.inf
    on = (t_mid >= start) & (t_mid < end)
    assert on.any() and (~on).any()
    y, y0 = inc(hit)[:, col], inc(base)[:, col]
    np.testing.assert_array_equal(y[~on], y0[~on])
    np.testing.assert_array_equal(y[on], y0[on] * factor)
    others = [c for c in range(6) if c != col]
    np.testing.assert_array_equal(inc(hit)[:, others], inc(base)[:, others])
    # the truth error (y - u - white) / dt: f err0 + (f - 1) u / dt, f = 1 + MAG
    err = np.hstack([hit.truth.accel_err, hit.truth.gyro_err])[:, col]
    err0 = np.hstack([base.truth.accel_err, base.truth.gyro_err])[:, col]
    ideal = ideal_inc(TRAJ)[:, col] / DT
    np.testing.assert_allclose(
        err[on], factor * err0[on] + (factor - 1.0) * ideal[on], rtol=1e-9, atol=1e-12
    )
    np.testing.assert_array_equal(err[~on], err0[~on])


def test_tau_fault_changes_the_correlation_time():
    # mid-grade tau 300 s -> 0.2 s at 100 s: lag-1 correlation e^{-dt/0.2} = 0.951 afterwards
    traj = stand_in(30_001)
    base = simulate_flight(traj, seed=9, with_truth=True)
    hit = simulate_flight(traj, seed=9, with_truth=True, faults=["accel_x:tau:100:0.2"])
    t = traj.t
    before = t < 100.0
    np.testing.assert_array_equal(hit.truth.accel_err[before, 0], base.truth.accel_err[before, 0])
    for log, tau, sel in ((hit, 0.2, t > 100.5), (base, 300.0, t > 100.5)):
        e = log.truth.accel_err[sel, 0]
        phi_hat = np.dot(e[:-1], e[1:]) / np.dot(e[:-1], e[:-1])
        phi = np.exp(-DT / tau)
        assert abs(phi_hat - phi) < 5 * np.sqrt((1 - phi**2) / e.size) + 1e-6, (tau, phi_hat)
    # sigma is kept across the change
    e = hit.truth.accel_err[t > 100.5, 0]
    assert abs(np.mean(e**2) / 1e-6 - 1) < 4.5 * np.sqrt(2 * 0.2 / (e.size * DT))


def test_gnss_spikes_only_for_their_duration():
    base, hit = _pair("gnss_pos:spikes:3:50:2")
    d = gnss_ned_error(hit, TRAJ) - gnss_ned_error(base, TRAJ)
    on = (hit.gnss.t >= 3.0) & (hit.gnss.t < 5.0)
    np.testing.assert_allclose(np.abs(d[on]), 50.0, rtol=1e-6)
    np.testing.assert_allclose(d[~on], 0.0, atol=1e-6)
    assert 0 < np.mean(d[on] > 0) < 1  # random signs
    np.testing.assert_array_equal(hit.gnss.v_n, base.gnss.v_n)
    _, default = _pair("gnss_pos:spikes:3:50")
    d = gnss_ned_error(default, TRAJ) - gnss_ned_error(base, TRAJ)
    on = (base.gnss.t >= 3.0) & (base.gnss.t < 13.0)
    assert np.all(np.abs(d[on]) > 49) and np.all(np.abs(d[~on]) < 1e-6)


def test_gnss_velocity_ramp_stuck_and_baro_step():
    base, hit = _pair("gnss_vel:ramp:4:0.1")
    tg = base.gnss.t
    np.testing.assert_allclose(
        hit.gnss.v_n - base.gnss.v_n, (0.1 * np.maximum(tg - 4, 0))[:, None] * [1, 1, 1], atol=1e-12
    )
    base, hit = _pair("gnss_vel:stuck:6")
    k = np.searchsorted(tg, 6.0)
    np.testing.assert_array_equal(
        hit.gnss.v_n[tg > 6], np.broadcast_to(base.gnss.v_n[k], (int((tg > 6).sum()), 3))
    )
    np.testing.assert_array_equal(hit.gnss.v_n[tg <= 6], base.gnss.v_n[tg <= 6])
    base, hit = _pair("baro:step:8:2sigma")
    np.testing.assert_allclose(
        hit.air.baro_alt_m - base.air.baro_alt_m, np.where(tg >= 8, 20.0, 0.0), atol=1e-9
    )
    np.testing.assert_array_equal(hit.imu.dv, base.imu.dv)


def test_gnss_noise_std_and_sigma_columns():
    traj = stand_in(200_001)
    model = default_model()
    log = simulate_flight(traj, seed=12)
    e = gnss_ned_error(log, traj)
    M = e.shape[0]
    for i in range(3):
        assert chi2_ok(np.mean(e[:, i] ** 2), model.gnss.pos_sigma_m[i] ** 2, M), i
    k = np.searchsorted(traj.t, log.gnss.t)
    ev = log.gnss.v_n - traj.v_n[k]
    for i in range(3):
        assert chi2_ok(np.mean(ev[:, i] ** 2), model.gnss.vel_sigma_mps[i] ** 2, M), i
    np.testing.assert_array_equal(log.gnss.sigma_pos, np.tile(model.gnss.pos_sigma_m, (M, 1)))
    np.testing.assert_array_equal(log.gnss.sigma_vel, np.tile(model.gnss.vel_sigma_mps, (M, 1)))
    # baro: constant bias (one draw) plus white noise of noise_m
    eb = log.air.baro_alt_m - traj.h[k]
    assert chi2_ok(np.var(eb), model.baro.noise_m**2, M - 1)
    assert abs(np.mean(eb)) < 6 * model.baro.bias_sigma_m


def test_gnss_rate_outages_and_outliers():
    log = simulate_flight(TRAJ, gnss_hz=5.0, gnss_outages=[(2.0, 4.0), (10.0, 10.5)])
    expected = np.arange(0, 2001, 20) / HZ
    keep = ~(((expected >= 2) & (expected < 4)) | ((expected >= 10) & (expected < 10.5)))
    np.testing.assert_array_equal(log.gnss.t, expected[keep])
    assert log.air.t.size == expected.size  # outages do not touch the baro
    traj = stand_in(100_001)
    log = simulate_flight(traj, seed=6, gnss_outlier_rate=0.05)
    e = gnss_ned_error(log, traj)
    bad = np.all(np.abs(e) > 5 * np.array([1.5, 1.5, 3.0]), axis=1)
    M = e.shape[0]
    assert abs(bad.mean() - 0.05) < 5 * np.sqrt(0.05 * 0.95 / M)
    sig = np.array([1.5, 1.5, 3.0])
    assert np.all(np.abs(np.abs(e[bad]) - 10 * sig) < 5 * sig)  # 10 sigma outlier + noise


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"gnss_phase_s": 0.1}, "gnss_phase_s must be in"),
        ({"gnss_jitter_s": 0.02}, "gnss_jitter_s must be in"),
        ({"gnss_latency_s": -0.1}, "gnss_latency_s must be in"),
        ({"lever_arm_m": (1.0, 2.0)}, "lever_arm_m must be 3"),
        ({"lever_arm_m": (1.0, 2.0, 200.0)}, "within ±100 m"),
        ({"gnss_hz": 200.0}, "gnss_hz must be in"),
        ({"imu_hz": 50.0}, "uniform at imu_hz=50"),
        ({"seed": -1}, "seed"),
        ({"gnss_outlier_rate": 2.0}, "outlier_rate"),
        ({"gnss_outages": [(5.0, 1.0)]}, "start < end"),
        ({"start_utc": "yesterday"}, "ISO-8601"),
        ({"faults": ["accel_x:boom:1:1"]}, "unknown kind 'boom'"),
        ({"faults": ["baro:step:1:1"], "with_baro": False}, "no baro"),
    ],
)
def test_invalid_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        simulate_flight(TRAJ, **kw)


def test_default_trajectory_is_the_reference_flight():
    log = simulate_flight(duration_s=600.0, seed=3, with_truth=True)
    ref = reference_flight(600.0, seed=3)
    assert log.imu.t.size == 60_001 and log.gnss.t.size == 6001
    np.testing.assert_array_equal(log.truth.alt_m, ref.h)
    noise = log.imu.dv - ref.dv - log.truth.accel_err * DT
    assert chi2_ok(np.mean(noise**2), 1e-3**2 * DT, noise.size)


def test_written_log_reads_back_valid_with_truth(tmp_path):
    from navhealth.flightlog import read_flightlog, write_flightlog

    log = simulate_flight(TRAJ, seed=1, with_truth=True, faults=["accel_x:step:5:1e-2"])
    write_flightlog(tmp_path / "sim.zip", log)
    back = read_flightlog(tmp_path / "sim.zip")
    np.testing.assert_array_equal(back.imu.dv, log.imu.dv)
    np.testing.assert_array_equal(back.gnss.sigma_pos, log.gnss.sigma_pos)
    np.testing.assert_array_equal(back.truth.accel_err, log.truth.accel_err)
    np.testing.assert_array_equal(back.air.baro_alt_m, log.air.baro_alt_m)
    assert back.manifest.initial == log.manifest.initial
