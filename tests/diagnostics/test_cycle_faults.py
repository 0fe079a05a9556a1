"""The unified cycle on simulated faulty flights (issue 4 acceptance, single cases).

Monte-Carlo rates (false alarms, sensitivity, identification coverage) are in make validate.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from navhealth.cycle import analyze_flight
from navhealth.diagnostics.decision import CAUSAL_NOTE
from navhealth.estimation.consistency import true_state
from navhealth.flightlog.units import with_unit_warnings
from navhealth.sensor_model import SENSORS, default_model
from navhealth.simulation import simulate_flight

GYROS = ("gyro_x", "gyro_y", "gyro_z")


@pytest.fixture(scope="module")
def model():
    return default_model()


def test_paper_case_accelerometer_step_is_localized(model):
    """1 h flight, accel_x steps by 20 sigma at 500 s: accel_x failed, the gyros are not."""
    log = simulate_flight(duration_s=3600.0, seed=500, faults=["accel_x:step:500:20sigma"])
    doc = analyze_flight(log, model).to_json()
    ax = doc["sensors"]["accel_x"]
    assert ax["state"] == "failed"
    # first violation: a causal alarm, so never before the step; the onset estimate is at most
    # a few filter epochs off the step and never after the first violation
    assert 500.0 <= ax["first_violation_s"] <= 560.0
    assert abs(ax["onset_s"] - 500.0) <= 5.0
    assert ax["onset_s"] <= ax["first_violation_s"]
    assert all(doc["sensors"][g]["state"] != "failed" for g in GYROS)
    # the forward velocity channels' windowed F leaves its tolerance within 60 s after 500 s
    first = [doc["channels"][c]["first_violation_s"] for c in ("gnss_vel_n", "gnss_vel_e")]
    assert any(o is not None and 500.0 <= o <= 560.0 for o in first), first
    for c in ("gnss_vel_n", "gnss_vel_e"):
        ch = doc["channels"][c]
        if ch["first_violation_s"] is not None:
            assert ch["onset_s"] < ch["first_violation_s"]  # the window's start and its end
    assert doc["summary"]["failed"] == ["accel_x"]
    assert any(a["sensor"] == "accel_x" and a["severity"] == "high" for a in doc["advisories"])


@pytest.mark.parametrize("sensor", SENSORS)
def test_step_on_each_axis_is_localized(model, sensor):
    """A 20-sigma step on any one IMU axis blames that axis and no other, as a step (not a
    scale change, which on accel_z is nearly a bias)."""
    log = simulate_flight(duration_s=1200.0, seed=33, faults=[f"{sensor}:step:500:20sigma"])
    doc = analyze_flight(log, model).to_json()
    assert doc["summary"]["failed"] == [sensor], {
        s: (doc["sensors"][s]["state"], doc["sensors"][s]["F_S_max"]) for s in SENSORS
    }
    assert doc["sensors"][sensor]["fault"]["kind"] == "step", doc["sensors"][sensor]["fault"]
    for other in SENSORS:
        if other != sensor and doc["sensors"][other]["state"] != "serviceable":
            pytest.fail(f"{other} is {doc['sensors'][other]['state']} for a {sensor} fault")


@pytest.mark.parametrize("gyro", GYROS)
def test_gyro_step_is_dated_causally(model, gyro):
    """A 20-sigma gyro step at 500 s: dated by the forward estimate leaving its envelope.

    The smoother sees the step minutes early, so the backward crossing precedes it; the causal
    date does not. Measured on this flight (seed 33): first violation 125-200 s after the
    step, onset 38-118 s after it. The onset is where the estimate's excursion left its
    1.5-sigma envelope, and a gyro step takes tens of seconds to lift the estimate out of it
    (on the sensitivity study's 9 flights with 20-sigma gyro steps: 12-105 s).
    """
    log = simulate_flight(duration_s=1200.0, seed=33, faults=[f"{gyro}:step:500:20sigma"])
    entry = analyze_flight(log, model).to_json()["sensors"][gyro]
    assert entry["state"] == "failed"
    (note,) = [e for e in entry["evidence"] if e.get("note") == CAUSAL_NOTE]
    assert note["backward_first_violation_s"] < 500.0  # the smoother's early view
    assert entry["first_violation_s"] in note["estimate_alarms_s"]
    assert 500.0 <= entry["first_violation_s"] <= 740.0
    assert 480.0 <= entry["onset_s"] <= min(entry["first_violation_s"], 650.0)


def test_healthy_flight_has_no_finding(model):
    log = simulate_flight(duration_s=1200.0, seed=34)
    doc = analyze_flight(log, model).to_json()
    assert doc["summary"] == {"state": "serviceable", "failed": [], "degraded": [], "glitches": 0}
    assert doc["advisories"] == []
    for name, entry in {**doc["sensors"], **doc["channels"]}.items():
        assert entry["first_violation_s"] is None and entry["onset_s"] is None, name


def test_gnss_outlier_bursts_are_glitches_not_failures(model):
    """50 m GNSS outlier bursts: listed as glitches within 1 s, no sensor failed, position kept."""
    bursts = (300.0, 800.0)
    log = simulate_flight(
        duration_s=1200.0, seed=35, with_truth=True,
        faults=[f"gnss_pos:spikes:{t}:50:1" for t in bursts],
    )  # fmt: skip
    report = analyze_flight(log, model)
    doc = report.to_json()
    pos = {"gnss_pos_n", "gnss_pos_e", "gnss_pos_d"}
    for t in bursts:
        near = [g for g in doc["glitches"] if abs(g["t_s"] - t) <= 1.0 + 1.0]
        assert near and {g["channel"] for g in near} <= pos, (t, near)
        assert min(abs(g["t_s"] - t) for g in near) <= 1.0
    assert all(g["channel"] in pos for g in doc["glitches"])
    assert not any(doc["sensors"][s]["state"] == "failed" for s in SENSORS)
    X = true_state(report.smoothed.nav, report.smoothed.est, log.truth, report.record.k)
    assert np.max(np.linalg.norm(X[:, 0:3], axis=1)) <= 2.0
    assert doc["sensors"]["gnss"]["state"] == "degraded"  # glitching, so an advisory says so
    assert any(a["sensor"] == "gnss" for a in doc["advisories"])
    # the reader's unit warnings (issue 16) follow the tolerance warnings in the report
    warned = dataclasses.replace(report, log=with_unit_warnings(log, ["gyro: suggestive"]))
    assert warned.to_json()["warnings"] == [*doc["warnings"], "gyro: suggestive"]


def test_identification_fills_the_report(model):
    """Each sensor carries an identified block or null with a reason, and an ACF for pooling."""
    log = simulate_flight(duration_s=3600.0, seed=36)
    doc = analyze_flight(log, model).to_json()
    for s in SENSORS:
        entry = doc["sensors"][s]
        if entry["identified"] is None:
            assert entry["identified_reason"]
        else:
            ident = entry["identified"]
            assert ident["tau_s"] > 0 and ident["sigma"] > 0
            lo, hi = ident["tau_ci_s"]
            assert lo > 0 and (hi is None or hi > lo)
    assert any(doc["sensors"][s].get("acf") for s in SENSORS)
