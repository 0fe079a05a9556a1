"""Tolerances know the profile and model they were calibrated for (issue 14 item 4).

A calibration records its IMU/GNSS rates, trajectory class and the model's fingerprint; a
flight outside it is judged with a visible warning, or with a calibration made for it and
kept in the cache. The packaged mid-grade calibration must describe the mid-grade preset.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from navhealth.cli import _summary_table
from navhealth.cycle import analyze_flight
from navhealth.diagnostics.calibration import calibrate
from navhealth.diagnostics.calibration_cache import CalibrationCache
from navhealth.diagnostics.profile import (
    FlightProfile,
    model_fingerprint,
    profile_mismatches,
)
from navhealth.diagnostics.tolerances import _packaged, tolerances_for
from navhealth.sensor_model import SENSORS, preset
from navhealth.simulation import simulate_flight

MID = preset("mid-grade")


def test_packaged_calibration_records_the_preset_it_was_made_for():
    block = _packaged("mid-grade")
    rec = block["calibrated_for"]
    assert rec["model_fingerprint"] == model_fingerprint(MID)
    assert (rec["imu_hz"], rec["gnss_hz"], rec["kind"]) == (100.0, 10.0, "maneuvering")


def test_fingerprint_follows_the_numbers_not_the_name():
    assert model_fingerprint(MID) == model_fingerprint(MID.model_copy(update={"name": "x"}))
    tuned = MID.with_taus({"gyro_x": 1000.0})
    assert model_fingerprint(tuned) != model_fingerprint(MID)
    other = preset("tactical")
    assert model_fingerprint(other) != model_fingerprint(MID)


def test_profile_of_a_log_measures_its_rates():
    log = simulate_flight(duration_s=600.0, seed=3, imu_hz=200.0, gnss_hz=5.0)
    p = FlightProfile.of_log(log)
    assert p.imu_hz == pytest.approx(200.0, rel=1e-6)
    assert p.gnss_hz == pytest.approx(5.0, rel=1e-6)
    assert p.kind == "unknown"
    assert p.key() == "imu200-gnss5-unknown"
    assert p.calibration_profile().key() == "imu200-gnss5-maneuvering"


@pytest.mark.parametrize(
    ("flight", "expect"),
    [
        (FlightProfile(100.0, 10.0), []),
        (FlightProfile(99.5, 10.04), []),  # stamps a little off nominal: the same profile
        (FlightProfile(100.0, 1.0), ["GNSS at 1 Hz"]),
        (FlightProfile(400.0, 10.0), ["IMU at 400 Hz"]),
        (FlightProfile(100.0, 20.0, "helicopter"), ["GNSS at 20 Hz", "helicopter"]),
    ],
)
def test_profile_mismatches_name_every_departure(flight, expect):
    rec = {"imu_hz": 100.0, "gnss_hz": 10.0, "kind": "maneuvering", "model_fingerprint": "f"}
    found = profile_mismatches(rec, flight, "f")
    assert len(found) == len(expect)
    for text, word in zip(found, expect, strict=True):
        assert word in text


def test_model_mismatch_and_missing_record_are_departures():
    rec = {"imu_hz": 100.0, "gnss_hz": 10.0, "kind": "maneuvering", "model_fingerprint": "a"}
    assert "sensor model differs" in profile_mismatches(rec, FlightProfile(100, 10), "b")[0]
    assert profile_mismatches(None, FlightProfile(100, 10), "b")


def test_no_silent_reuse_for_a_1hz_flight():
    at10 = tolerances_for(MID, FlightProfile(100.0, 10.0))
    assert at10["applies"] is True and at10["warnings"] == []
    at1 = tolerances_for(MID, FlightProfile(100.0, 1.0))
    assert at1["applies"] is False
    assert any("GNSS at 1 Hz" in w for w in at1["warnings"])
    tuned = tolerances_for(MID.with_taus({"gyro_x": 1000.0}), FlightProfile(100.0, 10.0))
    assert tuned["applies"] is False
    assert any("sensor model differs" in w for w in tuned["warnings"])


def test_calibration_for_a_profile_is_cached_and_then_applies(tmp_path):
    """A small calibration (10 flights of 10 min at 1 Hz GNSS, 50 Hz IMU) is recorded for that
    profile, kept in the cache, chosen for a flight of that profile and no other, and the
    report of such a flight then carries no warning; one analysed before it carries one."""
    prof = FlightProfile(50.0, 1.0, "maneuvering")
    tol = calibrate(MID, flight_hours=10, profile=prof, flight_s=600.0, seed0=910_000)
    rec = tol["calibrated_for"]
    assert (rec["imu_hz"], rec["gnss_hz"]) == (50.0, 1.0)
    assert rec["model_fingerprint"] == model_fingerprint(MID)
    assert tol["calibration"]["flights"] == 10
    assert tol["calibration"]["flight_hours"] == pytest.approx(10 / 6, abs=1e-3)
    for s in SENSORS:
        thr = tol["sensors"][s]
        assert np.isfinite(thr["failed"]) and thr["failed"] > thr["degraded"] > 0

    cache = CalibrationCache(tmp_path / "cal")
    log = simulate_flight(duration_s=600.0, seed=77, imu_hz=50.0, gnss_hz=1.0)
    before = analyze_flight(log, MID, calibrations=cache).to_json()
    assert before["tolerances"]["sensors"]["applies"] is False
    assert any("GNSS at 1 Hz" in w for w in before["warnings"])
    assert "WARNING: tolerances" in _summary_table(before)
    assert before["flight_profile"]["gnss_hz"] == pytest.approx(1.0)

    path = cache.put(model_fingerprint(MID), prof, tol)
    assert json.loads(path.read_text())["calibrated_for"] == rec
    after = analyze_flight(log, MID, calibrations=cache).to_json()
    used = after["tolerances"]["sensors"]
    assert used["applies"] is True and after["warnings"] == []
    assert used["source"].startswith("cached calibration")
    assert used["sensors"]["gyro_z"]["failed"] == pytest.approx(tol["sensors"]["gyro_z"]["failed"])
    assert "WARNING" not in _summary_table(after)
    # a 10 Hz flight still takes the packaged calibration, not the 1 Hz one
    at10 = tolerances_for(MID, FlightProfile(100.0, 10.0), cache)
    assert at10["source"].startswith("packaged")


def test_damaged_cache_file_is_treated_as_absent(tmp_path):
    cache = CalibrationCache(tmp_path)
    prof = FlightProfile(100.0, 1.0, "maneuvering")
    cache.path(model_fingerprint(MID), prof).write_text("{not json")
    assert cache.get(model_fingerprint(MID), prof) is None
    assert tolerances_for(MID, FlightProfile(100.0, 1.0), cache)["applies"] is False


def test_tuned_model_is_judged_under_the_last_calibrated_version_until_it_has_its_own(tmp_path):
    """A tuned model's flight at a profile only its prior has a calibration for takes the
    prior's (``earlier``), says so in ``tolerance_source``, and takes its own once cached.
    The cached blocks are the packaged mid-grade one re-labelled for 1 Hz GNSS: this tests the
    choice among blocks, not the calibration."""
    from navhealth.diagnostics.tolerances import tolerance_source

    prof = FlightProfile(100.0, 1.0, "maneuvering")
    tuned = MID.with_taus({"gyro_x": 1000.0})
    fp_mid, fp_tuned = model_fingerprint(MID), model_fingerprint(tuned)
    cache = CalibrationCache(tmp_path / "cal")

    def block_for(fp: str, scale: float) -> dict:
        b = json.loads(json.dumps(_packaged("mid-grade")))
        b["calibrated_for"] = dict(prof.to_json(), model_fingerprint=fp)
        for thr in b["sensors"].values():
            thr["failed"] *= scale
        return b

    cache.put(fp_mid, prof, block_for(fp_mid, 2.0))
    without = tolerances_for(tuned, prof, cache)  # no earlier model: nothing for 1 Hz
    assert without["applies"] is False
    assert tolerance_source(without, tuned, prof)["model_fingerprint"] == fp_mid
    assert not without["source"].startswith("cached")  # the packaged 10 Hz one, warned

    prior = tolerances_for(tuned, prof, cache, [MID])
    src = tolerance_source(prior, tuned, prof)
    assert prior["source"].startswith("cached calibration of an earlier model")
    assert prior["sensors"]["gyro_x"]["failed"] == pytest.approx(
        2.0 * _packaged("mid-grade")["sensors"]["gyro_x"]["failed"]
    )
    assert src == {
        "model_fingerprint": fp_mid,
        "profile": prof.key(),
        "flight_model_fingerprint": fp_tuned,
        "flight_profile": prof.key(),
        "calibrated": False,
        "note": src["note"],
    }
    assert "last calibrated model" in src["note"] and "sensor model differs" in prior["warnings"][0]

    cache.put(fp_tuned, prof, block_for(fp_tuned, 3.0))
    own = tolerances_for(tuned, prof, cache, [MID])
    assert own["applies"] is True and own["warnings"] == []
    assert tolerance_source(own, tuned, prof)["calibrated"] is True
    assert own["sensors"]["gyro_x"]["failed"] == pytest.approx(
        3.0 * _packaged("mid-grade")["sensors"]["gyro_x"]["failed"]
    )
