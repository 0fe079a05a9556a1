"""Lever arm and receiver latency taken from autopilot parameters, and the notes saying so."""

from __future__ import annotations

import pytest
from _realdata import real

from navhealth.flightlog.readers._gnss_params import ardupilot_gnss, px4_gnss


def test_ardupilot_parameter_families_and_delay():
    g = ardupilot_gnss({"GPS_POS1_X": 0.25, "GPS_POS1_Y": -0.1, "GPS_POS1_Z": -0.3,
                        "GPS_DELAY_MS": 120})  # fmt: skip
    assert g.lever_arm_m == (0.25, -0.1, -0.3) and g.latency_s == pytest.approx(0.12)
    assert "GPS_POS1_X/GPS_POS1_Y/GPS_POS1_Z" in g.notes[0] and "GPS_DELAY_MS = 120" in g.notes[1]
    g = ardupilot_gnss({"GPS1_POS_X": 1.0, "GPS1_POS_Y": 0.0, "GPS1_POS_Z": 0.0,
                        "GPS1_DELAY_MS": 0})  # fmt: skip
    assert g.lever_arm_m == (1.0, 0.0, 0.0) and g.latency_s == 0.0
    assert "driver's default" in g.notes[1]
    g = ardupilot_gnss({})
    assert g.lever_arm_m == (0.0, 0.0, 0.0) and g.latency_s == 0.0
    assert "no ArduPilot antenna position" in g.notes[0]
    g = ardupilot_gnss({"GPS_POS_X": 500.0, "GPS_POS_Y": 0.0, "GPS_POS_Z": 0.0})
    assert g.lever_arm_m == (0.0, 0.0, 0.0) and "not used" in g.notes[0]


def test_px4_parameters():
    g = px4_gnss({"EKF2_GPS_POS_X": 0.1, "EKF2_GPS_POS_Y": 0.046000000089, "EKF2_GPS_POS_Z": 0.0,
                  "EKF2_GPS_DELAY": 110.0})  # fmt: skip
    assert g.lever_arm_m == (0.1, 0.046, 0.0) and g.latency_s == pytest.approx(0.11)
    assert "EKF2_GPS_DELAY = 110 ms" in g.notes[1]
    g = px4_gnss({"EKF2_GPS_DELAY": 5000.0})
    assert g.latency_s == 0.0 and "out of range" in g.notes[1]


def test_real_ulog_carries_its_parameters_into_the_manifest():
    from navhealth.cycle import source_notes
    from navhealth.flightlog.detect import read_any

    log = read_any(real("px4-ulog-rs/tests/fixtures/esc_status_log.ulg"))
    m = log.manifest
    assert m.lever_arm_m == (0.0, 0.046, 0.0)
    assert m.gnss_latency_s == pytest.approx(0.11)
    notes = source_notes(m)
    assert any("EKF2_GPS_POS_X" in n for n in notes) and any("EKF2_GPS_DELAY" in n for n in notes)


def test_v1_source_note_names_the_manifest():
    from navhealth.cycle import source_notes
    from navhealth.simulation import simulate_flight

    log = simulate_flight(duration_s=600.0, lever_arm_m=(1.0, 0.0, -0.5), gnss_latency_s=0.05)
    (note,) = source_notes(log.manifest)
    assert "[1.0, 0.0, -0.5]" in note and "0.05 s" in note and "manifest.json" in note
