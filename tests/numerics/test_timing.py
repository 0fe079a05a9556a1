"""Measurements at their own time, lever arms and latency (issue 13, items 1, 2 and 5).

Bands: a healthy filter's sequential scalar innovations are independent with beta ~ chi2(1)
each, so a channel's mean beta over N updates lies in chi2(N) / N. The bands below are the
two-sided 99.9 % family-wise quantiles (Bonferroni over the six GNSS channels) for the N of
each channel, not widened.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.stats import chi2

from navhealth.estimation import FilterOptions, run_forward, smooth
from navhealth.estimation.epochs import BARO_SHARE_S, epoch_grid
from navhealth.flightlog.log import FlightLog, ImuData
from navhealth.sensor_model import default_model
from navhealth.simulation import reference_flight, simulate_flight

SKIP = 100  # epochs of initial transient left out (the start state is exact, P0 is not)
FAMILY_ALPHA = 1e-3


@pytest.fixture(scope="module")
def traj():
    return reference_flight(600.0, seed=31)


def beta_band(N: np.ndarray, channels: int = 6) -> tuple[np.ndarray, np.ndarray]:
    a = FAMILY_ALPHA / channels
    return chi2.ppf(a / 2, N) / N, chi2.ppf(1 - a / 2, N) / N


def mean_beta(rec) -> tuple[np.ndarray, np.ndarray]:
    b = rec.beta[SKIP:, :6].astype(float)
    ok = np.isfinite(b)
    return np.nanmean(b, axis=0), ok.sum(axis=0)


# --- the epoch grid ----------------------------------------------------------------------------


def test_epoch_grid_puts_every_measurement_at_an_epoch():
    t = np.arange(0, 20001) / 100.0  # 200 s at 100 Hz
    rng = np.random.default_rng(5)
    for hz, phase in ((10.0, 0.0), (10.0, 0.0137), (20.0, 0.004), (1.0, 0.53)):
        g = phase + np.arange(int(199 * hz)) / hz + 0.002 * rng.standard_normal(int(199 * hz))
        g.sort()
        grid = epoch_grid(t, 0.1, g)
        assert np.all(grid.gnss_ep < len(grid.t))  # every fix is used ...
        assert len(np.unique(grid.gnss_ep)) == len(g)  # ... at an epoch of its own ...
        # ... at its own time (a fix before the first IMU sample: at epoch 0)
        np.testing.assert_allclose(grid.t[grid.gnss_ep], np.maximum(g, 0.0), atol=1e-6)
        assert np.all(np.diff(grid.t) > 0)
        k = grid.k
        assert np.all((t[np.maximum(k - 1, 0)] < grid.t) | (k == 0)) and np.all(grid.t <= t[k])
        # filler only where the fixes are sparse: no step longer than 1.5 filter_dt
        assert np.diff(grid.t).max() <= 0.15 + 1e-9
        if hz == 10.0:  # and about the old number of epochs at 10 Hz
            assert abs(len(grid.t) - 2001) <= 2
    # fixes on the old grid give the old grid exactly
    grid = epoch_grid(t, 0.1, t[::10].copy())
    np.testing.assert_array_equal(grid.k, np.arange(0, 20001, 10))


def test_epoch_grid_baro_shares_or_gets_its_own_epoch():
    t = np.arange(0, 1001) / 100.0
    g = 0.013 + np.arange(99) / 10.0
    near = g[:50] + 0.5 * BARO_SHARE_S  # shares the GNSS epoch
    far = g[50:] + 0.03  # its own epoch
    grid = epoch_grid(t, 0.1, g, np.concatenate([near, far]))
    assert np.array_equal(grid.air_ep[:50], grid.gnss_ep[:50])
    np.testing.assert_allclose(grid.t[grid.air_ep[50:]], far, atol=1e-6)
    with pytest.raises(ValueError, match="GNSS times must not decrease"):
        epoch_grid(t, 0.1, g[::-1])


# --- (a) a fix between IMU samples = the same fix on a grid that holds its time ----------------


def _split_imu(log: FlightLog, times: np.ndarray) -> FlightLog:
    """The oracle: an IMU record with a sample inserted at each time, increments split in time."""
    t, dv, dth = log.imu.t, log.imu.dv, log.imu.dtheta
    k = np.searchsorted(t, times, "left")
    inside = (k > 0) & (k < len(t)) & (np.abs(t[np.minimum(k, len(t) - 1)] - times) > 1e-6)
    inside &= np.abs(times - t[np.maximum(k - 1, 0)]) > 1e-6
    k, times = k[inside], times[inside]
    frac1 = (times - t[k - 1]) / (t[k] - t[k - 1])
    frac2 = (t[k] - times) / (t[k] - t[k - 1])
    t_new = np.insert(t, k, times)
    dv_new = dv.copy()
    dth_new = dth.copy()
    dv_new[k] = dv[k] * frac2[:, None]
    dth_new[k] = dth[k] * frac2[:, None]
    dv_new = np.insert(dv_new, k, dv[k] * frac1[:, None], axis=0)
    dth_new = np.insert(dth_new, k, dth[k] * frac1[:, None], axis=0)
    return dataclasses.replace(log, imu=ImuData(t=t_new, dv=dv_new, dtheta=dth_new))


def _close(a, b, rel=1e-9, floor_frac=1e-9):
    """|a - b| <= rel |b| + floor, the floor floor_frac of each column's largest |b|."""
    a = np.asarray(a, float).reshape(len(a), -1)
    b = np.asarray(b, float).reshape(len(b), -1)
    floor = floor_frac * np.max(np.abs(b), axis=0, keepdims=True)
    excess = np.abs(a - b) - (rel * np.abs(b) + floor)
    where = np.unravel_index(excess.argmax(), a.shape)
    assert np.all(excess <= 0), f"max excess {excess.max():.3g} at {where}"


def test_fix_between_imu_samples_equals_oracle_grid(traj):
    """Async fixes (phase + jitter, lever arm) equal the same fixes on a grid holding their times.

    The oracle record has an IMU sample at every fix time, the interval's increments divided
    in proportion to time; its filter then needs no split. Compared: the navigation solution,
    every innovation and variance, and the smoother's corrections.
    """
    log = simulate_flight(traj, seed=31, gnss_phase_s=0.0043, gnss_jitter_s=0.002,
                          lever_arm_m=(8.0, -2.0, -1.5), with_baro=False)  # fmt: skip
    model = default_model()
    opts = FilterOptions()
    rec = run_forward(log, model, opts)
    oracle = run_forward(_split_imu(log, log.gnss.t.copy()), model, opts)
    assert rec.n_epochs == oracle.n_epochs
    split = ~np.isin(rec.t, log.imu.t)
    assert split.sum() > 0.9 * len(log.gnss.t)  # the fixes really fall between IMU samples
    np.testing.assert_allclose(rec.t, oracle.t, rtol=0, atol=1e-12)
    used = rec.used[:, 0] == 1
    assert used.sum() == len(log.gnss.t)
    np.testing.assert_allclose(rec.t_meas[used, 0], rec.t[used], atol=1e-6)  # lag ~ 0
    _close(rec.nav, oracle.nav)
    _close(rec.lever_n, oracle.lever_n)
    _close(np.nan_to_num(rec.nu), np.nan_to_num(oracle.nu))
    _close(rec.lin, oracle.lin)
    a, b = smooth(rec), smooth(oracle)
    _close(a.d, b.d)
    _close(a.dP_diag, b.dP_diag, rel=2**-23)  # stored in float32


def test_split_mechanization_keeps_closure(traj):
    """Mechanizing through arbitrary split points stays within the closure bounds of
    tests/kinematics (0.5 m, 2 mm/s, 5 arcsec over the flight) and next to the unsplit run."""
    from navhealth.estimation._span_kernels import mechanize_span
    from navhealth.kinematics import attitude_error_rad, ned_offset_m

    t, dv, dth = traj.t, traj.dv, traj.dtheta
    rng = np.random.default_rng(77)
    ends = np.sort(rng.uniform(t[0], t[-1], 6000))
    ends = np.append(ends, t[-1])
    nav = np.concatenate([[traj.lat[0], traj.lon[0], traj.h[0]], traj.v_n[0], traj.q_nb[0]])
    est = np.zeros(6)
    w = [np.zeros(3) for _ in range(6)]
    hp = np.zeros(1)
    C = np.zeros((3, 3))
    acc = np.zeros(9)
    k_prev, t_prev = 0, t[0]
    out = []
    for i, te in enumerate(ends):
        k = int(np.searchsorted(t, te, "left"))
        mechanize_span(nav, t, dv, dth, k_prev, t_prev, k, te, est, -1, -1, i == 0,
                       w[0], w[1], w[2], w[3], hp, w[4], w[5], C, acc)  # fmt: skip
        out.append(nav.copy())
        k_prev, t_prev = k, te
    out = np.array(out)
    from navhealth.simulation.sampling import state_at

    st = state_at(traj, ends)
    dp = ned_offset_m(out[:, 0], out[:, 1], out[:, 2], st.lat, st.lon, st.h)
    assert np.linalg.norm(dp, axis=1).max() < 0.5
    assert np.linalg.norm(out[:, 3:6] - st.v_n, axis=1).max() < 2e-3
    q_true = traj.q_nb[-1]
    assert attitude_error_rad(out[-1, 6:10], q_true) < 5.0 * np.pi / (180 * 3600)


# --- lever arm and latency ---------------------------------------------------------------------


def test_lever_rows_match_finite_differences():
    """build_h's attitude columns of both GNSS blocks = d z / d phi of the nonlinear lever terms."""
    from navhealth.estimation._ins_kernels import _lever_terms, build_h, omega_in_n
    from navhealth.kinematics.rotations import quat_to_dcm, rotvec_to_quat

    rng = np.random.default_rng(3)
    C_true = quat_to_dcm(rotvec_to_quat(rng.normal(size=3)))
    w = rng.normal(0, 0.5, 3)
    lever = np.array([10.0, -3.0, 2.0])
    ci = np.zeros(9, np.int64)
    ci[0] = 15
    terms = np.zeros(6)
    # omega_in = 0: H neglects how C_bn omega_in_n moves with the attitude (at most
    # |omega_in| |l| = 1e-3 m/s per rad of attitude error at 10 m); checked separately below
    _lever_terms(C_true, w, np.zeros(3), lever, terms)
    H = np.zeros((6, 15))
    for j in range(6):
        build_h(j, terms, ci, H[j])
    eps = 1e-6
    for a in range(3):
        phi = np.zeros(3)
        phi[a] = eps
        # computed attitude for an attitude error phi: C_true = (I + [phi x]) C_computed
        C_c = quat_to_dcm(rotvec_to_quat(-phi)) @ C_true
        t_c = np.zeros(6)
        _lever_terms(C_c, w, np.zeros(3), lever, t_c)
        # z = (INS + terms(C_computed)) - (true + terms(C_true)) with no other error
        dz = (t_c - terms) / eps
        np.testing.assert_allclose(H[:, 6 + a], dz, rtol=1e-5, atol=1e-9)
    # the velocity term: C_nb (omega_nb x l), omega_nb = omega_ib - C_bn (omega_ie + omega_en)
    lat, h, vn, ve = 0.9, 3000.0, 150.0, -80.0
    w_in = np.zeros(3)
    omega_in_n(lat, h, vn, ve, w_in)
    from navhealth.kinematics.earth import earth_rate_n, transport_rate_n

    w_ref = earth_rate_n(lat) + transport_rate_n(lat, h, np.array([vn, ve, 0.0]))
    np.testing.assert_allclose(w_in, w_ref, rtol=1e-13)
    _lever_terms(C_true, w, w_in, lever, terms)
    np.testing.assert_allclose(
        terms[3:], C_true @ np.cross(w - C_true.T @ w_ref, lever), rtol=1e-12
    )
    np.testing.assert_allclose(terms[:3], C_true @ lever, rtol=1e-13)


def test_lever_arm_flight_with_and_without_the_lever_term(traj):
    """A 10 m lever arm: consistent with the lever terms, grossly inconsistent without them."""
    lever = (10.0, 1.0, -1.0)
    log = simulate_flight(traj, seed=32, lever_arm_m=lever, with_baro=False)
    model = default_model()
    m, N = mean_beta(run_forward(log, model))
    lo, hi = beta_band(N)
    assert np.all((m > lo) & (m < hi)), (m, lo, hi)
    no_lever = dataclasses.replace(log.manifest, lever_arm_m=(0.0, 0.0, 0.0))
    m0, N0 = mean_beta(run_forward(dataclasses.replace(log, manifest=no_lever), model))
    lo0, hi0 = beta_band(N0)
    # The position misfit C_nb l varies slowly and the filter follows the antenna (position
    # beta stays near 1); the velocity misfit C_nb (omega x l) in turns and rolls does not.
    assert np.all(m0[3:6] > hi0[3:6]), (m0, hi0)


@pytest.mark.parametrize(("imu_hz", "gnss_hz"), [(100.0, 10.0), (50.0, 20.0), (200.0, 5.0)])
def test_async_gnss_consistent_and_every_fix_used(imu_hz, gnss_hz):
    """Fixes 10 ms off the IMU grid with 2 ms jitter (and a non-integer rate ratio)."""
    tr = reference_flight(600.0, seed=33, imu_hz=imu_hz)
    log = simulate_flight(tr, seed=33, imu_hz=imu_hz, gnss_hz=gnss_hz, gnss_phase_s=0.01,
                          gnss_jitter_s=0.002, with_baro=False)  # fmt: skip
    rec = run_forward(log, default_model())
    n_used = int(np.sum(rec.used[:, 3] == 1))
    assert n_used == len(log.gnss.t)  # every fix has its own epoch and updates the state
    m, N = mean_beta(rec)
    lo, hi = beta_band(N)
    assert np.all((m > lo) & (m < hi)), (m, lo, hi)


def test_known_latency_is_applied(traj):
    """Fixes stamped 0.1 s late: consistent when the manifest declares it, not otherwise."""
    model = default_model()
    log = simulate_flight(traj, seed=34, gnss_latency_s=0.1, with_baro=False)
    assert log.manifest.gnss_latency_s == 0.1
    rec = run_forward(log, model)
    m, N = mean_beta(rec)
    lo, hi = beta_band(N)
    assert np.all((m > lo) & (m < hi)), (m, lo, hi)
    np.testing.assert_allclose(rec.t_meas[rec.used[:, 0] == 1, 0], log.gnss.t - 0.1, atol=1e-9)
    late = simulate_flight(traj, seed=34, gnss_latency_s=0.1, gnss_latency_declared=False,
                           with_baro=False)  # fmt: skip
    m1, N1 = mean_beta(run_forward(late, model))
    assert np.any(m1 > beta_band(N1)[1])


def test_two_sample_corrections_across_unequal_steps_are_exact():
    """Coning and sculling with steps of unequal length (closed-form coning motion).

    Rates linear in time, w = a + b t and f = c + e t with a x b != 0 (coning) and a x e != 0
    (sculling); exact increments over arbitrary sub-intervals. The rescaled two-sample
    corrections of mechanize_span keep the uniform grid's third-order accuracy; the same
    steps with the previous increments used as they are do not.
    """
    from navhealth.estimation._span_kernels import mechanize_span
    from navhealth.kinematics._kernels import strapdown_step
    from navhealth.kinematics.rotations import attitude_error_rad

    a, b = np.array([0.5, 0.0, 0.2]), np.array([0.0, 2.0, 0.0])  # rad/s, rad/s^2
    c, e = np.array([1.0, 0.5, -9.8]), np.array([0.0, 0.0, 3.0])  # m/s^2, m/s^3

    def increments(t):
        t0, t1 = t[:-1], t[1:]
        q = ((t1**2 - t0**2) / 2)[:, None]
        return c * (t1 - t0)[:, None] + e * q, a * (t1 - t0)[:, None] + b * q

    nav0 = np.array([0.9, 0.3, 100.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])

    def plain(pts, h0):  # strapdown_step with the previous increments as they are
        dv, dth = increments(np.concatenate([[pts[0] - h0], pts]))
        nav = nav0.copy()
        for k in range(1, len(pts)):
            strapdown_step(nav, dv[k], dth[k], dv[k - 1], dth[k - 1], pts[k] - pts[k - 1])
        return nav

    def span(pts, h0):
        dv, dth = increments(np.concatenate([[pts[0] - h0], pts]))
        nav = nav0.copy()
        w = [np.zeros(3) for _ in range(6)]
        mechanize_span(nav, pts, dv, dth, 0, pts[0], len(pts) - 1, pts[-1], np.zeros(6), -1, -1,
                       True, w[0], w[1], w[2], w[3], np.zeros(1), w[4], w[5], np.zeros((3, 3)),
                       np.zeros(9))  # fmt: skip
        return nav

    h = 0.01
    grid = np.arange(101) * h
    ref = plain(np.arange(6401) * h / 64, h / 64)
    cuts = np.random.default_rng(1).uniform(grid[1], grid[-1], 50)
    pts = np.sort(np.concatenate([grid, cuts]))
    uniform, scaled, unscaled = plain(grid, h), span(pts, h), plain(pts, h)

    def err(nav):
        return attitude_error_rad(nav[6:10], ref[6:10]), np.abs(nav[3:6] - ref[3:6]).max()

    (au, vu), (as_, vs), (an, vn) = err(uniform), err(scaled), err(unscaled)
    assert as_ < 2 * au + 1e-12 and vs < 2 * vu + 1e-9  # as accurate as the uniform grid
    assert an > 1000 * as_ and vn > 10 * vs  # and the rescaling is what makes it so
