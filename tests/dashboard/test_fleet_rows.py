"""The fleet overview over a synthetic organisation (rows written straight into a migrated
database, no analysis): every unacknowledged advisory of a tail is counted, rows come worst
first (condition, then hours to the nearest limit), and the nearest limit is the sensor
prognosis's (the nearer of F_S and bias), with flights another sensor explains left out."""

from __future__ import annotations

import re
from datetime import datetime, timedelta

import pytest
from fastapi.testclient import TestClient

from navhealth.dashboard.fleet_queries import fleet_rows
from navhealth.db import make_engine, make_sessionmaker
from navhealth.fleet import service as fleet
from navhealth.fleet.models import Aircraft
from navhealth.flights.models import (
    Advisory,
    AdvisoryAction,
    Flight,
    FlightResult,
    MetricValue,
)
from navhealth.main import create_app
from navhealth.sensor_model import default_model

from .helpers import login, make_org, settings_for

T0 = datetime(2026, 10, 1, 8, 0, 0)
TOL = {"tolerances.F_S_degraded": 9.8, "tolerances.F_S_failed": 13.0}
#: worst first: condition, then hours to the nearest limit (G's is its bias's, 2 h)
ORDER = ["D-FAIL", "E-DEG", "C-FAST", "G-BIAS", "A-SLOW", "B-FLAT", "F-NONE"]


def _flight(s, org_id, ac, i, *, condition, fs, state="serviceable", affected_by=None, bias=None):
    f = Flight(
        org_id=org_id,
        aircraft_id=ac.id,
        tail=ac.tail,
        flight_id=f"{ac.tail}-{i:04d}",
        start_utc=T0 + timedelta(days=i),
        duration_s=3600.0,
        sha256=f"{ac.tail}-{i}".ljust(64, "0"),
        size_bytes=1,
        format="navhealth-v1",
        status="analyzed",
        condition=condition,
    )
    s.add(f)
    s.flush()
    s.add(
        FlightResult(
            flight_id=f.id,
            kind="sensor",
            name="accel_x",
            state=state,
            data={"state": state, "F_S_max": fs, "affected_by": affected_by},
        )
    )
    metrics = {"F_S_max": fs, **TOL, **({} if bias is None else {"bias_mean": bias})}
    for metric, value in metrics.items():
        s.add(
            MetricValue(
                flight_id=f.id,
                aircraft_id=ac.id,
                subject="accel_x",
                metric=metric,
                value=value,
                start_utc=f.start_utc,
            )
        )
    return f


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    settings = settings_for(tmp_path_factory.mktemp("fleetrows"))
    org_id, _ = make_org(settings.database_url, {"f-viewer": "viewer"})
    engine = make_engine(settings.database_url)
    with make_sessionmaker(engine).begin() as s:
        tails = {}
        for tail in ("A-SLOW", "B-FLAT", "C-FAST", "D-FAIL", "E-DEG", "F-NONE", "G-BIAS"):
            tails[tail] = Aircraft(org_id=org_id, tail=tail)
            s.add(tails[tail])
        s.flush()
        # A: F_S = hours flown (1 per hour) -> 4.8 h from 5 to the degraded 9.8; a smeared
        # flight far beyond the failed line in between is another sensor's fault
        for i, v in enumerate([1.0, 2.0, 3.0, 4.0]):
            _flight(s, org_id, tails["A-SLOW"], i, condition="serviceable", fs=v)
        _flight(s, org_id, tails["A-SLOW"], 4, condition="failed", fs=900.0, affected_by="gyro_y")
        # the smeared flight takes an hour: the next one ends 6 h in, at F_S 6 -> 3.8 h to go
        _flight(s, org_id, tails["A-SLOW"], 5, condition="serviceable", fs=6.0)
        for i, v in enumerate([2.0, 2.1, 1.9, 2.0, 2.05]):
            _flight(s, org_id, tails["B-FLAT"], i, condition="serviceable", fs=v)
        # C: 2 per hour, 2..8 -> 0.9 h from 8 to 9.8
        for i, v in enumerate([2.0, 4.0, 6.0, 8.0]):
            _flight(s, org_id, tails["C-FAST"], i, condition="serviceable", fs=v)
        d = [
            _flight(s, org_id, tails["D-FAIL"], i, condition=c, fs=v, state=c)
            for i, (v, c) in enumerate([(20.0, "failed"), (2.0, "serviceable"), (30.0, "failed")])
        ]
        advs = [
            Advisory(flight_id=d[0].id, sensor="accel_x", severity="high", text="one"),
            Advisory(flight_id=d[0].id, sensor="accel_x", severity="high", text="two"),
            Advisory(flight_id=d[2].id, sensor="accel_x", severity="high", text="three"),
        ]
        s.add_all(advs)
        s.flush()
        s.add(AdvisoryAction(advisory_id=advs[1].id, kind="acknowledge"))
        _flight(s, org_id, tails["E-DEG"], 0, condition="degraded", fs=11.0, state="degraded")
        # G: F_S flat, the bias rising 0.5 sigma an hour to 2 sigma at 5 h: 2 h to the model's
        # 3 sigma (the limit is of the aircraft's current model version)
        fleet.add_model_version(s, aircraft=tails["G-BIAS"], model=default_model().to_dict(),
                                source="manual")  # fmt: skip
        sigma = default_model().axis("accel_x").bias_sigma
        for i in range(5):
            _flight(s, org_id, tails["G-BIAS"], i, condition="serviceable",
                    fs=(2.0, 2.1, 1.9, 2.0, 2.05)[i], bias=0.5 * i * sigma)  # fmt: skip
    yield {"settings": settings, "org_id": org_id, "engine": engine}
    engine.dispose()


def test_rows_worst_first_with_every_open_advisory_and_the_nearest_limit(synthetic):
    with make_sessionmaker(synthetic["engine"])() as s:
        rows = fleet_rows(s, org_id=synthetic["org_id"])
    by_tail = {r["tail"]: r for r in rows}
    assert [r["tail"] for r in rows] == ORDER
    # three advisories on two flights, one acknowledged: two open (the latest flight has one)
    assert by_tail["D-FAIL"]["open_advisories"] == 2
    assert by_tail["A-SLOW"]["open_advisories"] == 0
    c = by_tail["C-FAST"]["due"]
    assert c["limit"] == "degraded" and c["sensor"] == "accel_x" and c["status"] == "to_limit"
    assert c["hours"] == pytest.approx(0.9, rel=1e-9)
    a = by_tail["A-SLOW"]["due"]
    # the line through (1,1) (2,2) (3,3) (4,4) (6,6): the smeared flight (hour 5) left out
    assert a["hours"] == pytest.approx(3.8, rel=1e-9) and a["hours_text"] == "3.8"
    assert by_tail["B-FLAT"]["due"] is None  # no significant rise
    assert by_tail["D-FAIL"]["due"]["status"] == "beyond"
    assert by_tail["F-NONE"]["due"] is None and by_tail["F-NONE"]["condition"] is None
    g = by_tail["G-BIAS"]["due"]  # the bias crosses, F_S does not: the bias is the due
    assert g["statistic"] == "bias_mean" and g["sensor"] == "accel_x" and g["limit"] == "bias"
    assert g["status"] == "to_limit" and g["hours"] == pytest.approx(2.0, rel=1e-9)
    assert all(by_tail[t]["due"]["statistic"] == "F_S_max" for t in ("A-SLOW", "C-FAST"))


def test_fleet_page_shows_the_order_counts_and_hours(synthetic):
    app = create_app(synthetic["settings"])
    with TestClient(app) as client:
        login(client, "f-viewer")
        html = client.get("/").text
    order = re.findall(r'data-tail="([^"]+)"', html)
    assert order == ORDER
    row = re.search(r'data-tail="C-FAST">(.*?)</tr>', html, re.S).group(1)
    assert "≈ 0.9 h to degraded (accel_x)" in row
    row = re.search(r'data-tail="G-BIAS">(.*?)</tr>', html, re.S).group(1)
    assert "≈ 2.0 h to ±3σ bias (accel_x)" in row
    row = re.search(r'data-tail="D-FAIL">(.*?)</tr>', html, re.S).group(1)
    assert "<strong>2</strong>" in row and "beyond failed (accel_x)" in row
