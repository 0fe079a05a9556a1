"""Scale-factor change on an IMU axis (issue 14 item 2): simulated, fitted and reported.

Flights as in ``test_fault_hypotheses.py`` (20 min, seed 33, onset 500 s, mid-grade).
"""

from __future__ import annotations

import numpy as np
import pytest

from navhealth.cycle import analyze_flight
from navhealth.diagnostics.fault_shapes import correct_log, fit_scale, output_rate
from navhealth.sensor_model import SENSORS, default_model
from navhealth.simulation import simulate_flight


@pytest.fixture(scope="module")
def model():
    return default_model()


def _states(doc):
    return {
        s: (doc["sensors"][s]["state"], (doc["sensors"][s]["fault"] or {}).get("kind"))
        for s in SENSORS
    }


def test_correct_log_undoes_an_injected_scale_change_exactly():
    """Dividing the increments after the onset by 1 + k gives back the fault-free flight."""
    clean = simulate_flight(duration_s=600.0, seed=42)
    faulty = simulate_flight(duration_s=600.0, seed=42, faults=["gyro_x:scale:50.003:0.02"])
    fixed = correct_log(faulty, "gyro_x", "scale", 50.003, 0.02)
    np.testing.assert_allclose(fixed.imu.dtheta, clean.imu.dtheta, rtol=1e-14, atol=0.0)
    np.testing.assert_array_equal(fixed.imu.dv, clean.imu.dv)


def test_output_rate_is_the_interval_mean_of_the_increments():
    log = simulate_flight(duration_s=600.0, seed=42)
    t = np.arange(1.0, 599.0, 0.1)
    got = output_rate(log, "accel_z", t, 0.1)
    # filter epochs on IMU epochs: each interval holds exactly ten whole increments
    k = np.searchsorted(log.imu.t, t - 1e-9)
    ref = np.array([log.imu.dv[j - 9 : j + 1, 2].sum() / 0.1 for j in k])
    np.testing.assert_allclose(got, ref, rtol=1e-9)


def test_fit_scale_matches_a_brute_force_least_squares():
    """The suffix-sum fit of y = c x after t0 against an explicit fit at every onset."""
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 300.0, 1.0)
    x = 1.0 + np.sin(0.1 * t) + 0.3 * rng.standard_normal(t.size)
    k_true = 0.05
    y = np.where(t >= 120, k_true / (1 + k_true) * x, 0.0) + rng.normal(0.0, 0.005, t.size)
    best = (np.inf, None, None)
    for t0 in t[t <= t[-1] - 30.0]:
        r = np.where(t >= t0, x, 0.0)
        c = float(r @ y / (r @ r))
        best = min(best, (float(np.sum((y - c * r) ** 2)), t0, c), key=lambda b: b[0])
    t0, k, sse = fit_scale(t, y, x)
    assert t0 == best[1] and sse == pytest.approx(best[0], rel=1e-9)
    assert k == pytest.approx(best[2] / (1 - best[2]), rel=1e-9)
    assert t0 == 120.0 and k == pytest.approx(k_true, rel=0.02)


def test_horizontal_accelerometer_scale_change_is_named_and_sized(model):
    """accel_x scale +2 % at 500 s (its output: 0.36 m/s^2 mean, 0.86 m/s^2 spread on this
    flight): accel_x failed with a scale fault of 2 % (measured 1.929 %) dated within 30 s
    (500.8 s); 20000 ppm is beyond the recalibration bound (1000 ppm): replace."""
    log = simulate_flight(duration_s=1200.0, seed=33, faults=["accel_x:scale:500:0.02"])
    doc = analyze_flight(log, model).to_json()
    assert doc["summary"]["failed"] == ["accel_x"], _states(doc)
    fault = doc["sensors"]["accel_x"]["fault"]
    assert fault["kind"] == "scale" and fault["unit"] == "1", fault
    assert fault["magnitude"] == pytest.approx(0.02, rel=0.1), fault
    assert fault["magnitude_ppm"] == pytest.approx(fault["magnitude"] * 1e6)
    assert abs(fault["onset_s"] - 500.0) <= 30.0, fault
    advice = next(a["text"] for a in doc["advisories"] if a["sensor"] == "accel_x")
    assert "scale factor changed by" in advice and "replace the IMU" in advice
    for s in SENSORS:
        if s != "accel_x":
            assert doc["sensors"][s]["state"] == "serviceable", _states(doc)


def test_vertical_accelerometer_scale_change_is_not_taken_for_a_step(model):
    """On the vertical axis a scale change is nearly a bias (k g, 0.02 m/s^2 here in level
    flight): the turns' load factor tells it from a step. accel_z +0.2 % at 500 s: a scale
    fault of 0.2 % (measured 0.192 %, onset 500.0 s). A 20-sigma accel_z step stays a step
    (``test_cycle_faults.test_step_on_each_axis_is_localized``: measured 20.8 sigma)."""
    log = simulate_flight(duration_s=1200.0, seed=33, faults=["accel_z:scale:500:0.002"])
    doc = analyze_flight(log, model).to_json()
    assert doc["summary"]["failed"] == ["accel_z"], _states(doc)
    fault = doc["sensors"]["accel_z"]["fault"]
    assert fault["kind"] == "scale", fault
    assert fault["magnitude"] == pytest.approx(0.002, rel=0.1), fault
    assert abs(fault["onset_s"] - 500.0) <= 30.0, fault


@pytest.mark.slow
def test_small_gyro_scale_change_is_a_recalibration(model):
    """gyro_z scale +500 ppm (2.4e-2 rad/s rms yaw rate: about 25 bias sigmas): gyro_z failed
    with a scale fault of 500 ppm (measured 484 ppm, onset 500.3 s), within the 1000 ppm
    bound: recalibrate."""
    log = simulate_flight(duration_s=1200.0, seed=33, faults=["gyro_z:scale:500:500ppm"])
    doc = analyze_flight(log, model).to_json()
    assert doc["summary"]["failed"] == ["gyro_z"], _states(doc)
    fault = doc["sensors"]["gyro_z"]["fault"]
    assert fault["kind"] == "scale", fault
    assert fault["magnitude"] == pytest.approx(500e-6, rel=0.15), fault
    assert abs(fault["onset_s"] - 500.0) <= 30.0, fault
    advice = next(a["text"] for a in doc["advisories"] if a["sensor"] == "gyro_z")
    assert "recalibrate the IMU" in advice and "scale factor" in advice
