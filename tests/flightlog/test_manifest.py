"""Manifest problems, each named with its key; the stationary-start rule; rate inference."""

from __future__ import annotations

import copy
import json

import pytest
from conftest import find, problems_of
from factories import IMU_HEADER, csv_text, good_members, imu_rows, make_zip, manifest_doc

from navhealth.flightlog import read_flightlog

M = "manifest.json"


def with_manifest(doc) -> bytes:
    text = doc if isinstance(doc, str) else json.dumps(doc)
    return make_zip(good_members(manifest_json=text))


def nested(path: str, value=None, delete=False):
    doc = copy.deepcopy(manifest_doc())
    section, key = path.split(".")
    if delete:
        del doc[section][key]
    else:
        doc[section][key] = value
    return doc


@pytest.mark.parametrize(
    "key", ["format", "version", "tail", "flight_id", "start_utc", "imu", "initial"]
)
def test_missing_required_top_level_key(key):
    find(
        problems_of(with_manifest(manifest_doc(**{key: None}))),
        "required key is missing",
        member=M,
        column=key,
    )


@pytest.mark.parametrize(
    "path", ["imu.kind", "initial.lat_deg", "initial.lon_deg", "initial.alt_m"]
)
def test_missing_required_nested_key(path):
    find(
        problems_of(with_manifest(nested(path, delete=True))),
        "required key is missing",
        member=M,
        column=path,
    )


@pytest.mark.parametrize(
    ("doc", "column", "text"),
    [
        (manifest_doc(tail=42), "tail", "must be a string, got an integer"),
        (manifest_doc(flight_id=" "), "flight_id", "must not be empty"),
        (manifest_doc(version="1"), "version", "must be the integer 1"),
        (manifest_doc(version=True), "version", "must be the integer 1"),
        (manifest_doc(imu=[1]), "imu", "must be an object"),
        (nested("imu.rate_hz", "100"), "imu.rate_hz", "must be a number, got a string"),
        (nested("imu.rate_hz", -5), "imu.rate_hz", "must be positive"),
        (nested("imu.kind", "quaternions"), "imu.kind", "unknown IMU kind 'quaternions'"),
        (nested("imu.frame", "NED"), "imu.frame", "unsupported frame"),
        (nested("initial.lat_deg", 95.0), "initial.lat_deg", "outside the plausible range"),
        (nested("initial.alt_m", 40000), "initial.alt_m", "outside the plausible range"),
        (nested("initial.vn", None), "initial.vn", None),
        (nested("gnss.lever_arm_m", [0, 0]), "gnss.lever_arm_m", "list of 3 finite numbers"),
        (manifest_doc(height_reference="geoid"), "height_reference", "not supported"),
        (manifest_doc(sensor_model={"accel": {}}), "sensor_model", "gyro"),
    ],
)
def test_wrong_types_and_values(doc, column, text):
    if text is None:  # null for an optional key is accepted
        read_flightlog(with_manifest(doc))
        return
    find(problems_of(with_manifest(doc)), text, member=M, column=column)


def test_unknown_format_and_unsupported_version():
    find(
        problems_of(with_manifest(manifest_doc(format="px4.ulog"))),
        "unknown format 'px4.ulog'",
        member=M,
        column="format",
    )
    find(
        problems_of(with_manifest(manifest_doc(version=2))),
        "unsupported version 2",
        member=M,
        column="version",
    )


@pytest.mark.parametrize(
    "value",
    [
        "2026-12-01 08:00:00Z",
        "2026-12-01T08:00:00",
        "2026-12-01T08:00:00+03:00",
        "2026-13-01T08:00:00Z",
        "2026-02-30T08:00:00Z",
        "1.7e9",
    ],
)
def test_bad_start_utc(value):
    find(
        problems_of(with_manifest(manifest_doc(start_utc=value))),
        repr(value),
        member=M,
        column="start_utc",
    )


def test_good_start_utc_variants():
    for value in ("2026-12-01T08:00:00.125Z", "2026-12-01T08:00:00+00:00"):
        assert read_flightlog(with_manifest(manifest_doc(start_utc=value))).manifest.start_utc == (
            value
        )


def test_invalid_json_duplicate_keys_and_nan():
    find(
        problems_of(with_manifest('{"format":\n "navhealth.flightlog",,}')),
        "not valid JSON",
        member=M,
        line=2,
    )
    text = json.dumps(manifest_doc())[:-1] + ', "tail": "X"}'
    find(problems_of(with_manifest(text)), "duplicate key", member=M, column="tail")
    text = json.dumps(manifest_doc()).replace('"alt_m": 180.0', '"alt_m": NaN')
    find(problems_of(with_manifest(text)), "NaN is not valid JSON", member=M)
    find(problems_of(with_manifest("[1, 2]")), "must be a JSON object", member=M, column=None)


def test_partial_attitude():
    doc = nested("initial.heading_deg", delete=True)
    find(
        problems_of(with_manifest(doc)),
        "together (missing heading_deg)",
        member=M,
        column="initial.heading_deg",
    )


def no_attitude(doc):
    for k in ("roll_deg", "pitch_deg", "heading_deg"):
        del doc["initial"][k]
    return doc


def test_without_attitude_a_stationary_start_is_accepted():
    log = read_flightlog(with_manifest(no_attitude(manifest_doc())))
    assert not log.manifest.initial.has_attitude


def test_without_attitude_a_moving_start_is_a_problem():
    rows = imu_rows()
    for r in rows[:150]:
        r[6] = repr(0.05 * 0.01)  # yawing at 0.05 rad/s
    members = good_members(
        manifest_json=json.dumps(no_attitude(manifest_doc())), imu_csv=csv_text(IMU_HEADER, rows)
    )
    p = find(
        problems_of(make_zip(members)),
        "initial attitude missing and the log does not begin stationary",
        member="imu.csv",
        line=2,
    )
    assert "|mean omega|" in p.message
    rows = imu_rows()
    for r in rows[:300]:
        r[1] = repr(3.0 * 0.01)  # accelerating at 3 m/s^2
    members["imu.csv"] = csv_text(IMU_HEADER, rows)
    p = find(problems_of(make_zip(members)), "does not begin stationary", member="imu.csv")
    assert "||mean f| - g|" in p.message
    # the same motion with an attitude in the manifest is fine
    read_flightlog(make_zip(good_members(imu_csv=members["imu.csv"])))


def test_rate_inferred_when_absent_and_checked_when_present():
    log = read_flightlog(with_manifest(nested("imu.rate_hz", delete=True)))
    assert log.manifest.imu_rate_hz == pytest.approx(100.0, rel=1e-9)
    find(
        problems_of(with_manifest(nested("imu.rate_hz", 50))),
        "disagrees with imu.csv",
        member=M,
        column="imu.rate_hz",
    )


def test_unknown_keys_are_kept():
    doc = manifest_doc(operator="ACME")
    doc["imu"]["temperature_c"] = 21.5
    m = read_flightlog(with_manifest(doc)).manifest
    assert m.extra == {"operator": "ACME", "imu": {"temperature_c": 21.5}}
