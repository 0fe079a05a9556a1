"""True IMU errors from a different model than the filter's: levels, the random walk's growth,
and that the default flights are unchanged."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from navhealth.sensor_model import default_model
from navhealth.simulation import MISMATCH_LEVELS, ImuMismatch, parse_imu_mismatch
from navhealth.simulation.flight import simulate_flight
from navhealth.simulation.imu_mismatch import DEG_PER_H_PER_G, bias_random_walk
from navhealth.simulation.trajectory import Trajectory, reference_flight


@pytest.fixture(scope="module")
def tr() -> Trajectory:
    return reference_flight(600.0, seed=4)


def test_levels_parse_and_off_is_unchanged(tr: Trajectory) -> None:
    assert set(MISMATCH_LEVELS) == {"none", "moderate", "strong"}
    strong_g = parse_imu_mismatch("strong+g")
    assert strong_g.g_sensitivity == DEG_PER_H_PER_G and strong_g.tau_factor == 2.0
    with pytest.raises(ValueError, match="--imu-mismatch"):
        parse_imu_mismatch("severe")
    base = simulate_flight(tr, seed=4, with_truth=True)
    off = simulate_flight(tr, seed=4, with_truth=True, imu_mismatch="none")
    assert np.array_equal(base.imu.dv, off.imu.dv) and np.array_equal(
        base.imu.dtheta, off.imu.dtheta
    )
    on = simulate_flight(tr, seed=4, with_truth=True, imu_mismatch="moderate")
    assert not np.array_equal(base.imu.dv, on.imu.dv)
    # every other draw is shared: GNSS and baro are the same
    assert np.array_equal(base.gnss.lat_deg, on.gnss.lat_deg)


def test_random_walk_grows_as_k_sqrt_t() -> None:
    """Var beta(t) = K^2 t, and increments over disjoint spans are independent: 2000 paths
    (seeds 9000-9001 for the two blocks of 1000), chi-square 99.9 % bounds on the sample
    variance at 100, 400 and 900 s and on the increment from 400 to 900 s."""
    dt, K, n = 0.1, 1e-5, 9001
    paths = np.array(
        [
            bias_random_walk(n, dt, K, np.random.default_rng([9000 + r // 1000, r]))
            for r in range(2000)
        ]
    )
    dof = paths.shape[0]
    lo, hi = chi2.ppf(0.0005, dof) / dof, chi2.ppf(0.9995, dof) / dof
    for t in (100.0, 400.0, 900.0):
        ratio = paths[:, int(round(t / dt))].var() / (K * K * t)  # mean 0 known: var about 0
        assert lo < ratio < hi, (t, ratio)
    inc = paths[:, 9000] - paths[:, 4000]
    assert lo < inc.var() / (K * K * 500.0) < hi
    assert abs(np.corrcoef(inc, paths[:, 4000])[0, 1]) < 4.0 / np.sqrt(dof)


def test_flight_truth_carries_the_stated_random_walk(tr: Trajectory) -> None:
    """A flight with only the random walk on differs from the same seed without it by
    exactly ``beta(t) dt`` per increment, with ``K = rw_per_sqrt_h * sigma / 60``."""
    spec = ImuMismatch(rw_per_sqrt_h=1.0)
    a = simulate_flight(tr, seed=4, with_truth=True, imu_mismatch=spec)
    b = simulate_flight(tr, seed=4, with_truth=True)
    model = default_model()
    diff = np.hstack([a.truth.accel_err - b.truth.accel_err, a.truth.gyro_err - b.truth.gyro_err])
    sig = [model.axis(s).bias_sigma for s in ("accel_x", "accel_y", "accel_z")]
    sig += [model.axis(s).bias_sigma for s in ("gyro_x", "gyro_y", "gyro_z")]
    # the walk starts at zero and its one-hour standard deviation is sigma: z-scores at the
    # end of the flight (600 s) are N(0, 1) per axis
    z = diff[-1] / (np.array(sig) * np.sqrt(600.0 / 3600.0))
    assert np.all(diff[0] == 0.0)
    assert np.all(np.abs(z) < 4.0)
    # its steps are white with variance K^2 dt (per axis, 60000 steps: +-3 % at 4 sd)
    steps = np.diff(diff, axis=0)
    ratio = steps.var(axis=0) / ((np.array(sig) / 60.0) ** 2 * 0.01)
    assert np.all(np.abs(ratio - 1.0) < 4.0 * np.sqrt(2.0 / steps.shape[0]))


def test_misalignment_couples_axes_and_scale_factor_scales(tr: Trajectory) -> None:
    """In the stationary alignment the accelerometer sees only gravity (-g on z): the
    mismatch's accelerometer error there is ``M[:, 2] (-g) + s * (-g)`` on z — constant in
    time on every axis, and of the stated size."""
    spec = ImuMismatch(scale_factor_ppm=300.0, misalignment_rad=5e-4)
    a = simulate_flight(tr, seed=4, with_truth=True, imu_mismatch=spec)
    b = simulate_flight(tr, seed=4, with_truth=True)
    k = slice(10, 5000)  # alignment (stationary)
    d = a.truth.accel_err[k] - b.truth.accel_err[k]
    assert np.ptp(d, axis=0).max() < 1e-9  # constant: driven by the constant gravity
    g = -float(np.mean(tr.f_b[k, 2]))
    assert np.all(np.abs(d[0]) < 4.0 * 5e-4 * g) and np.all(np.abs(d[0, :2]) > 1e-8)
