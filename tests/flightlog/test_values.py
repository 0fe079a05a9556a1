"""CSV and value problems: each names the problem, member, line and column."""

from __future__ import annotations

import json

import numpy as np
from conftest import find, problems_of
from factories import (
    GNSS_HEADER,
    IMU_HEADER,
    csv_text,
    gnss_rows,
    imu_rows,
    make_zip,
    manifest_doc,
)

from navhealth.flightlog import FlightLogError, Problem, read_flightlog


def log_with(imu=None, gnss=None, imu_header=IMU_HEADER, gnss_header=GNSS_HEADER, **members):
    m = {
        "manifest.json": json.dumps(members.pop("manifest", manifest_doc())),
        "imu.csv": csv_text(imu_header, imu if imu is not None else imu_rows()),
        "gnss.csv": csv_text(gnss_header, gnss if gnss is not None else gnss_rows()),
    }
    m.update({k.replace("_", "."): v for k, v in members.items()})
    return make_zip(m)


def test_duplicate_missing_and_extra_columns():
    header = ["t", "dvx", "dvx", "dvz", "dthx", "dthy", "dthz"]
    probs = problems_of(log_with(imu_header=header))
    find(probs, "duplicate column", member="imu.csv", line=1, column="dvx")
    find(probs, "missing column", member="imu.csv", line=1, column="dvy")
    rows = [r + ["1"] for r in gnss_rows()]
    probs = problems_of(log_with(gnss=rows, gnss_header=GNSS_HEADER + ["hdop"]))
    find(probs, "unexpected column", member="gnss.csv", line=1, column="hdop")
    rows = [r + ["1", "1"] for r in gnss_rows()]
    probs = problems_of(log_with(gnss=rows, gnss_header=GNSS_HEADER + ["sn", "se"]))
    find(probs, "all together or not at all", member="gnss.csv", line=1, column="sd")


def test_non_numeric_cells_every_one_reported():
    rows = imu_rows()
    rows[10][2] = "abc"
    rows[20][2] = ""
    rows[30][5] = "1_0"
    probs = problems_of(log_with(imu=rows))
    p = find(probs, "not a number ('abc')", member="imu.csv", line=12, column="dvy")
    assert str(p) == "imu.csv line 12, column dvy: not a number ('abc')"
    find(probs, "empty value", member="imu.csv", line=22, column="dvy")
    find(probs, "not a number ('1_0')", member="imu.csv", line=32, column="dthy")


def test_wrong_number_of_fields_and_empty_line():
    rows = imu_rows()
    rows[3] = rows[3][:5]
    rows[7] = []
    probs = problems_of(log_with(imu=rows))
    find(probs, "expected 7 values (as in the header), found 5", member="imu.csv", line=5)
    find(probs, "empty line", member="imu.csv", line=9)


def test_nan_and_infinite_values():
    rows = gnss_rows()
    rows[4][4] = "nan"
    rows[6][1] = "-inf"
    rows[8][2] = "1e999"
    probs = problems_of(log_with(gnss=rows))
    find(probs, "not finite (nan)", member="gnss.csv", line=6, column="vn")
    find(probs, "not finite (-inf", member="gnss.csv", line=8, column="lat_deg")
    find(probs, "not finite (inf", member="gnss.csv", line=10, column="lon_deg")


def test_duplicated_and_decreasing_time():
    rows = imu_rows()
    rows[50][0] = rows[49][0]
    rows[100][0] = "0.5"
    g = gnss_rows()
    g[3][0] = g[2][0]
    probs = problems_of(log_with(imu=rows, gnss=g))
    find(probs, "duplicated time 0.5 (same as line 51)", member="imu.csv", line=52, column="t")
    find(probs, "is not after", member="imu.csv", line=102, column="t")
    find(probs, "duplicated time", member="gnss.csv", line=5, column="t")


def test_imu_gap_over_five_periods():
    rows = imu_rows()
    del rows[200:206]  # 7 periods between two rows
    probs = problems_of(log_with(imu=rows))
    p = find(
        probs,
        "gap of 0.07 s (7.0 nominal periods) since line 201",
        member="imu.csv",
        line=202,
        column="t",
    )
    assert p.line == 202
    rows = imu_rows()
    del rows[200:204]  # 5 periods: allowed
    read_flightlog(log_with(imu=rows))


def test_implausible_imu_and_gnss_values():
    rows = imu_rows()
    rows[40][1] = "2.5"  # dv 2.5 m/s in 0.01 s: 250 m/s^2
    rows[41][6] = "0.3"  # 30 rad/s
    g = gnss_rows()
    g[1][1] = "91.0"
    g[2][2] = "-180.5"
    g[3][3] = "31000"
    g[4][3] = "-600"
    probs = problems_of(log_with(imu=rows, gnss=g))
    find(
        probs,
        "implausible specific force |s| = 250",
        member="imu.csv",
        line=42,
        column="dvx,dvy,dvz",
    )
    find(probs, "implausible angular rate", member="imu.csv", line=43, column="dthx,dthy,dthz")
    find(probs, "implausible value 91.0 deg", member="gnss.csv", line=3, column="lat_deg")
    find(probs, "implausible value -180.5", member="gnss.csv", line=4, column="lon_deg")
    find(probs, "implausible value 31000.0 m", member="gnss.csv", line=5, column="alt_m")
    find(probs, "implausible value -600.0 m", member="gnss.csv", line=6, column="alt_m")


def test_gnss_outside_imu_span_and_air_checks():
    g = gnss_rows(n=60)  # IMU ends at 5.0 s; the last fixes are at 5.1 ... 6.0 s
    air = csv_text(["t", "baro_alt_m", "tas_mps"], [["1.0", "40000", "10"], ["2.0", "0", "-1"]])
    probs = problems_of(log_with(gnss=g, air_csv=air))
    find(probs, "lies outside the IMU span", member="gnss.csv", line=53, column="t")
    find(probs, "implausible value 40000.0 m", member="air.csv", line=2, column="baro_alt_m")
    find(probs, "implausible value -1.0 m/s", member="air.csv", line=3, column="tas_mps")


def test_per_check_cap_and_error_rendering():
    rows = imu_rows()
    for r in rows[:300]:
        r[3] = "x"
    err = None
    try:
        read_flightlog(log_with(imu=rows))
    except FlightLogError as exc:
        err = exc
    assert err is not None
    dvz = [p for p in err.problems if p.column == "dvz"]
    assert len(dvz) == 21  # 20 one by one, then the summary
    assert "… and 280 more lines with values that are not numbers (last: line 301)" in (
        dvz[-1].message
    )
    text = str(err)
    assert text.splitlines()[0].endswith(f"{len(err.problems)} problems")
    assert "  - imu.csv line 2, column dvz: not a number ('x')" in text
    assert err.to_json()[0] == {
        "member": "imu.csv",
        "line": 2,
        "column": "dvz",
        "message": "not a number ('x')",
    }
    many = FlightLogError([Problem("imu.csv", i, "t", "bad") for i in range(250)])
    assert str(many).splitlines()[-1] == "  … and 50 more"
    assert len(str(many).splitlines()) == 202


def test_many_problems_in_many_members_all_reported():
    doc = manifest_doc(tail=5, start_utc="yesterday")
    rows = imu_rows()
    rows[5][1] = "zz"
    rows[60][0] = rows[59][0]
    g = gnss_rows()
    g[2][4] = "inf"
    probs = problems_of(log_with(imu=rows, gnss=g, manifest=doc, notes_txt="x"))
    find(probs, "must be a string", member="manifest.json", column="tail")
    find(probs, "is not an ISO 8601 UTC time", member="manifest.json", column="start_utc")
    find(probs, "not a number ('zz')", member="imu.csv", line=7, column="dvx")
    find(probs, "duplicated time", member="imu.csv", line=62, column="t")
    find(probs, "not finite (inf)", member="gnss.csv", line=4, column="vn")
    find(probs, "unexpected member", member="notes.txt")


def test_truth_must_be_at_imu_epochs():
    header = [
        "t",
        "lat_deg",
        "lon_deg",
        "alt_m",
        "vn",
        "ve",
        "vd",
        "roll_deg",
        "pitch_deg",
        "heading_deg",
        "accel_x",
        "accel_y",
        "accel_z",
        "gyro_x",
        "gyro_y",
        "gyro_z",
    ]
    base = ["55.75", "37.6", "180", "0", "0", "0", "0", "0", "30"] + ["0"] * 6
    truth = csv_text(header, [["0.01"] + base, ["0.015"] + base, ["0.03"] + base])
    probs = problems_of(log_with(truth_csv=truth))
    find(probs, "is not an IMU epoch", member="truth.csv", line=3, column="t")
    assert len([p for p in probs if p.member == "truth.csv"]) == 1


def test_reported_arrays_are_float64_and_contiguous():
    log = read_flightlog(log_with())
    for a in (log.imu.t, log.imu.dv, log.imu.dtheta, log.gnss.v_n, log.gnss.lat_deg):
        assert a.dtype == np.float64 and a.flags.c_contiguous
