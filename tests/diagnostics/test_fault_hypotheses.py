"""Every fault, its kind and size, GNSS or IMU by the evidence (issue 14 items 1-3).

The cycle on short faulty flights, and the hypothesis fits against closed forms.
"""

from __future__ import annotations

import numpy as np
import pytest

from navhealth.cycle import analyze_flight
from navhealth.diagnostics.fault_shapes import (
    correct_log,
    fault_signal_integral,
    fit_change,
    noise_change,
    stuck_onset,
)
from navhealth.diagnostics.gnss_hypotheses import GNSS_DRIFT_MIN_MPS, correct_gnss, gnss_drift
from navhealth.sensor_model import SENSORS, default_model
from navhealth.simulation import simulate_flight

IMU_UNITS = SENSORS


@pytest.fixture(scope="module")
def model():
    return default_model()


def _states(doc):
    return {
        s: (doc["sensors"][s]["state"], doc["sensors"][s]["secondary_to"],
            doc["sensors"][s]["affected_by"], (doc["sensors"][s]["fault"] or {}).get("kind"))
        for s in IMU_UNITS
    }  # fmt: skip


def test_two_simultaneous_steps_are_both_failed(model):
    """accel_x and gyro_z step by 20 sigma at 500 s: both failed, one secondary to the other.

    Before the re-test gyro_z (F_S 293 against 12.6) was relabelled serviceable, affected_by
    accel_x. The sensors the two faults smear into stay serviceable.
    """
    log = simulate_flight(
        duration_s=1200.0, seed=33,
        faults=["accel_x:step:500:20sigma", "gyro_z:step:500:20sigma"],
    )  # fmt: skip
    doc = analyze_flight(log, model).to_json()
    sensors = doc["sensors"]
    assert doc["summary"]["failed"] == ["accel_x", "gyro_z"], _states(doc)
    primary, second = (
        ("accel_x", "gyro_z") if sensors["gyro_z"]["secondary_to"] else ("gyro_z", "accel_x")
    )
    assert sensors[second]["secondary_to"] == primary
    assert sensors[primary]["secondary_to"] is None
    for s in ("accel_x", "gyro_z"):
        fault = sensors[s]["fault"]
        assert fault["kind"] == "step"
        assert 12.0 <= fault["magnitude_sigma"] <= 28.0, fault  # 20 sigma on a GM bias of 1
    for s in set(IMU_UNITS) - {"accel_x", "gyro_z"}:
        assert sensors[s]["state"] == "serviceable" and sensors[s]["secondary_to"] is None
    texts = {a["sensor"]: a["text"] for a in doc["advisories"]}
    assert f"with {primary} also failed" in texts[second]


def test_single_step_makes_no_secondary(model):
    """One 20-sigma accel_x step: the coupled sensors are cleared by it, none is secondary."""
    log = simulate_flight(duration_s=1200.0, seed=33, faults=["accel_x:step:500:20sigma"])
    doc = analyze_flight(log, model).to_json()
    assert doc["summary"]["failed"] == ["accel_x"], _states(doc)
    ax = doc["sensors"]["accel_x"]
    fault = ax["fault"]
    assert fault["kind"] == "step" and fault["unit"] == "m/s^2"
    assert abs(fault["onset_s"] - 500.0) <= 10.0
    # the injected 0.02 m/s^2 on top of the axis' Gauss-Markov bias (sigma 1e-3)
    assert fault["magnitude"] == pytest.approx(0.02, abs=0.004)
    assert "recalibrate" in next(a["text"] for a in doc["advisories"] if a["sensor"] == "accel_x")
    for s in IMU_UNITS:
        assert doc["sensors"][s]["secondary_to"] is None
        if s != "accel_x":
            assert doc["sensors"][s]["state"] == "serviceable"
            assert doc["sensors"][s]["affected_by"] in (None, "accel_x")


@pytest.mark.parametrize(
    ("spec", "unit", "kind"),
    [
        ("gyro_x:step:500:2000sigma", "gyro_x", "step"),
        ("accel_x:stuck:500", "accel_x", "stuck"),
        ("accel_x:noise:500:10", "accel_x", "noise"),
        ("gyro_y:ramp:500:2e-8", "gyro_y", "ramp"),
    ],
)
def test_each_fault_kind_is_named_on_the_right_unit(model, spec, unit, kind):
    """One size of each kind on one seed: the right unit failed, the right kind and onset."""
    log = simulate_flight(duration_s=1200.0, seed=33, faults=[spec])
    doc = analyze_flight(log, model).to_json()
    assert doc["summary"]["failed"] == [unit], _states(doc)
    fault = doc["sensors"][unit]["fault"]
    assert fault["kind"] == kind, fault
    assert abs(fault["onset_s"] - 500.0) <= 25.0, fault
    advice = next(a["text"] for a in doc["advisories"] if a["sensor"] == unit)
    assert "replace the IMU" in advice  # 2000 sigma, stuck, noisier, drifting: no recalibration
    if kind == "step":
        assert fault["magnitude_sigma"] == pytest.approx(2000.0, rel=0.02)
    elif kind == "noise":
        assert fault["magnitude"] == pytest.approx(10.0, rel=0.1)
    elif kind == "ramp":
        assert fault["magnitude"] == pytest.approx(2e-8, rel=0.25)
        assert fault["unit"] == "rad/s^2"


def test_fit_change_matches_a_brute_force_least_squares():
    """The suffix-sum change point against an explicit fit at every onset."""
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 300.0, 1.0)
    for kind, truth in (("step", np.where(t >= 120, 3.0, 0.0)),
                        ("ramp", np.where(t >= 120, 0.05 * (t - 120), 0.0))):  # fmt: skip
        y = truth + rng.normal(0.0, 0.3, t.size)
        best = (np.inf, None, None)
        for t0 in t[t <= t[-1] - 30.0]:
            x = np.where(t >= t0, 1.0 if kind == "step" else t - t0, 0.0)
            mag = float(x @ y / (x @ x))
            sse = float(np.sum((y - mag * x) ** 2))
            best = min(best, (sse, t0, mag), key=lambda b: b[0])
        t0, mag, sse = fit_change(t, y, kind)
        assert t0 == best[1] and sse == pytest.approx(best[0], rel=1e-9)
        assert mag == pytest.approx(best[2], rel=1e-9)
        assert abs(t0 - 120.0) <= 3.0


def test_fault_signal_integral_against_quadrature():
    dt = 0.01
    t = np.arange(0.0, 2.0, dt) + dt
    for kind, mag in (("step", 0.5), ("ramp", 0.2)):
        got = fault_signal_integral(t, dt, kind, 1.005, mag)
        fine = np.linspace(0.0, 1.0, 2001)
        ref = []
        for tk in t:
            s = tk - dt + fine * dt
            f = np.where(s >= 1.005, mag if kind == "step" else mag * (s - 1.005), 0.0)
            ref.append(np.trapezoid(f, s))
        np.testing.assert_allclose(got, ref, atol=mag * dt * 1e-3)


def test_raw_output_tests_on_healthy_and_faulty_flights():
    """Stuck and noise are read off the raw increments; a healthy axis shows neither."""
    healthy = simulate_flight(duration_s=600.0, seed=41)
    for s in IMU_UNITS:
        assert stuck_onset(healthy, s) is None
        _, factor = noise_change(healthy, s)
        assert 0.8 < factor < 1.25, (s, factor)
    stuck = simulate_flight(duration_s=600.0, seed=41, faults=["gyro_y:stuck:300"])
    assert stuck_onset(stuck, "gyro_y") == pytest.approx(300.0, abs=0.02)
    assert stuck_onset(stuck, "gyro_x") is None
    noisy = simulate_flight(duration_s=600.0, seed=41, faults=["gyro_z:noise:300:4"])
    t0, factor = noise_change(noisy, "gyro_z")
    assert abs(t0 - 300.0) <= 10.0 and factor == pytest.approx(4.0, rel=0.1)


def test_correct_log_removes_an_injected_step_exactly():
    clean = simulate_flight(duration_s=600.0, seed=42)
    faulty = simulate_flight(duration_s=600.0, seed=42, faults=["accel_y:step:50.003:0.02"])
    fixed = correct_log(faulty, "accel_y", "step", 50.003, 0.02)
    np.testing.assert_allclose(fixed.imu.dv, clean.imu.dv, atol=1e-12)


@pytest.mark.parametrize(
    ("spec", "channel", "size"),
    [("gnss_vel:step:500:0.08", "velocity", 0.08), ("gnss_pos:ramp:500:0.02", "position", 0.02)],
)
def test_gnss_fault_is_told_from_an_imu_fault_by_the_channels(model, spec, channel, size):
    """GNSS velocity bias (no outliers) and position drift: the GNSS failed, no IMU sensor.

    Before: the velocity bias failed accel_z ("replace the IMU"); the drift found nothing.
    The simulator biases all three NED axes by ``size``.
    """
    log = simulate_flight(duration_s=1200.0, seed=33, faults=[spec])
    doc = analyze_flight(log, model).to_json()
    assert doc["summary"]["failed"] == ["gnss"], _states(doc)
    g = doc["sensors"]["gnss"]
    assert g["fault"]["channel"] == channel and g["secondary_to"] is None
    np.testing.assert_allclose(g["fault"]["vector_ned"], [size] * 3, rtol=0.15)
    assert abs(g["fault"]["onset_s"] - 500.0) <= 10.0
    (adv,) = doc["advisories"]
    assert adv["sensor"] == "gnss" and "antenna" in adv["text"]
    for s in IMU_UNITS:
        assert doc["sensors"][s]["affected_by"] in (None, "gnss")


def test_gnss_channels_agree_on_healthy_flights():
    """D(t) = integral(v) - change(position) drifts by mm/s at most on healthy flights."""
    for seed in (41, 42, 43):
        log = simulate_flight(duration_s=1200.0, seed=seed)
        assert gnss_drift(log) is None
        assert gnss_drift(log, min_rate_mps=0.0).rate_mps.max() < GNSS_DRIFT_MIN_MPS / 2


def test_correct_gnss_removes_an_injected_velocity_bias_and_position_ramp():
    clean = simulate_flight(duration_s=600.0, seed=42)
    for spec, kind, rate in (("gnss_vel:step:300:0.1", "step", 0.1),
                             ("gnss_pos:ramp:300:0.05", "ramp", -0.05)):  # fmt: skip
        faulty = simulate_flight(duration_s=600.0, seed=42, faults=[spec])
        fixed = correct_gnss(faulty, kind, 300.0, np.full(3, rate))
        np.testing.assert_allclose(fixed.gnss.v_n, clean.gnss.v_n, atol=1e-9)
        np.testing.assert_allclose(fixed.gnss.alt_m, clean.gnss.alt_m, atol=1e-6)
        np.testing.assert_allclose(fixed.gnss.lat_deg, clean.gnss.lat_deg, atol=1e-11)
        np.testing.assert_allclose(fixed.gnss.lon_deg, clean.gnss.lon_deg, atol=1e-11)
