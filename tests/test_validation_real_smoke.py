"""Fast smoke/regression checks of the real-data validation (docs/validation-real.md).

Skips when ../shared/data is absent. The numeric bounds are **regression guards** (about 1.5 x
the values measured by ``make validate-real`` for the same seed and outage placement), not
accuracy claims. The 181.BIN checks use the autopilot's own ERR events, read with pymavlink
independently of the reader, as the evidence.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "validation_real"))

import vr_common  # noqa: E402

pytestmark = pytest.mark.skipif(
    not vr_common.have_data(), reason=f"real data not present in {vr_common.DATA}"
)

# measured by make validate-real (drive, placement DRIVE_SETS[0], noise seed 21,
# mems-consumer-tuned): max horizontal error inside each outage [m]
MEASURED_DRIVE = {
    # outage (start, end): (filter max, smoother max)
    (80.0, 90.0): (2.30, 1.30),
    (150.0, 180.0): (98.87, 1.54),
}
GUARD = 1.5


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    import study_rtklib

    return study_rtklib.load("drive", tmp_path_factory.mktemp("drive"))


def test_drive_outage_errors_regression_guard(drive):
    from study_rtklib import DRIVE_SETS, SP_SIGMA_POS, SP_SIGMA_VEL, outage_errors

    from navhealth.sensor_model import load_model

    outages = DRIVE_SETS[0]
    log = vr_common.degrade_gnss(
        drive.log,
        drive.ref,
        seed=21,
        outages=outages,
        sigma_pos=SP_SIGMA_POS,
        sigma_vel=SP_SIGMA_VEL,
    )
    # the degraded log really is 1 Hz with the outages cut out
    dt = np.diff(log.gnss.t)
    assert np.median(dt) == pytest.approx(1.0, abs=0.01)
    for a, b in outages:
        assert not ((log.gnss.t >= a) & (log.gnss.t < b)).any()
    res = outage_errors(drive, log, load_model("mems-consumer-tuned"), outages)
    by = {(r["start"], r["start"] + r["dur"]): r for r in res}
    for key, (f_meas, s_meas) in MEASURED_DRIVE.items():
        r = by[key]
        assert r["f_max"] < GUARD * f_meas, (key, r["f_max"])
        assert r["s_max"] < GUARD * s_meas, (key, r["s_max"])
        # the smoother uses the fixes after the outage: never worse than the filter here
        assert r["s_max"] <= r["f_max"]


@pytest.fixture(scope="module")
def ardupilot181():
    import study_glitch181 as g

    from navhealth.flightlog import read_any

    log = read_any(g.LOG)
    t0 = float(log.manifest.extra["file_clock_start_s"])
    ev = g.autopilot_events(g.LOG)
    intervals = g.glitch_intervals(ev["err"], t0 + log.duration_s)
    return g, log, t0, intervals


def test_181_err_events_as_in_source_md(ardupilot181):
    _, _, _, intervals = ardupilot181
    # SOURCE.md: ERR GPS glitch x16 / cleared x15, suspect epochs 91.9-159.6 s
    assert len(intervals) == 16
    assert intervals[0][0] == pytest.approx(91.9, abs=0.2)


def test_181_gnss_flagged_at_the_autopilots_glitch_without_imu_blame(ardupilot181):
    """Configuration D of the study (vel sigma 0.5 m/s, robust='reject')."""
    g, log, t0, intervals = ardupilot181
    from navhealth.cycle import CycleOptions, analyze_flight
    from navhealth.estimation import FilterOptions
    from navhealth.sensor_model import load_model

    model = g.with_vel_sigma(load_model("mems-consumer"), 0.5)
    rep = analyze_flight(log, model, CycleOptions(filter=FilterOptions(robust="reject")))
    v = g.verdict(rep, intervals, t0)
    assert v["gnss_state"] == "failed"
    assert v["imu_blamed"] == []
    assert abs(v["pos_onset"] + t0 - intervals[0][0]) <= 10.0
    assert v["frac_in_fault"] > 0.9
    assert v["intervals_hit"] == f"{len(intervals)} of {len(intervals)}"


def test_181_default_options_do_not_blame_an_imu_sensor(ardupilot181):
    """Fixed after docs/validation-real.md section 2: position glitches in the violation span
    attribute the sensors' statistics to the GNSS (diagnostics.decision.attribute_to_aiding)."""
    g, log, t0, intervals = ardupilot181
    from navhealth.cycle import analyze_flight
    from navhealth.sensor_model import load_model

    v = g.verdict(analyze_flight(log, load_model("mems-consumer")), intervals, t0)
    assert v["imu_blamed"] == [] and v["gnss_state"] == "failed"


def test_px4_sample_log_end_to_end_and_indoor_log_refused():
    """docs/validation-real.md section 4: the 6.5 s pyulog sample runs through the cycle (no
    sensor statistics possible: shorter than one window); the no-fix indoor log is refused."""
    import study_px4 as p

    a = p.analyse(p.LOGS[0])
    assert a["T"] == pytest.approx(6.5, abs=0.1) and a["n_gnss"] == 32
    assert a["summary"]["state"] == "serviceable"
    assert all(v["F_S_max"] is None for v in a["sensors"].values())  # T < window
    assert all(v["identified"] != "identified" for v in a["sensors"].values())  # T << 2 tau
    c = p.analyse(p.LOGS[2])
    assert "lacks usable GNSS fixes" in c["error"]


def test_ansfl_unit1_path1_gyro_biases_match_truth_implied():
    """docs/validation-real.md section 5 (path 1, unit 1): the cycle's horizontal gyro biases
    agree with the DJI-record-implied ones within 2 combined sigma."""
    import study_ansfl as a

    r = a.compare(1, 1, a.model_for_ansfl())
    assert r["T"] == pytest.approx(24.0, abs=0.1)
    for s in ("gyro_x", "gyro_y"):
        assert abs(r["rows"][s]["z"]) <= 2.0, (s, r["rows"][s])
        assert r["rows"][s]["sigma_ratio"] < 0.5  # observed, not the prior
