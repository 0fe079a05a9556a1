"""The aircraft page over real analysed flights draws each sensor point by its own F_S against
that flight's tolerance and the report's relation; a stored ``secondary_to`` is read from the
report entry by the page's JSON-path query (on the fixture's database, rolled back)."""

from __future__ import annotations

import html
import json
import re

from navhealth.dashboard.aircraft_queries import aircraft_view
from navhealth.dashboard.figures import STATE_COLOURS
from navhealth.db import make_engine, make_sessionmaker
from navhealth.fleet import service as fleet_service
from navhealth.flights.models import FlightResult

from .conftest import TAIL
from .helpers import login

AFFECTED = "explained by another sensor"


def _figures(page: str) -> dict[str, dict]:
    figs = [json.loads(html.unescape(m)) for m in re.findall(r'data-figure="([^"]*)"', page)]
    return {f["layout"]["title"]["text"]: f for f in figs}


def _reports(fleet) -> dict[str, dict]:
    hdr = {"Authorization": f"Bearer {fleet['key_a']}"}
    c = fleet["client"]
    out = {}
    for fid in fleet["flights"]:
        r = c.get(f"/api/v1/flights/{fid}/report", headers=hdr)
        assert r.status_code == 200
        out[fid] = r.json()
    return out


def test_trend_points_follow_their_own_statistic_and_relation(fleet):
    c = fleet["client"]
    login(c, "d-viewer")
    figs = _figures(c.get(f"/aircraft/{TAIL}").text)
    reports = _reports(fleet)
    seen_affected = seen_over = 0
    for sensor in ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z"):
        fig = figs[f"{sensor}: F_S max"]
        where = {}  # flight id -> (trace, index)
        for tr in fig["data"][1:]:
            for i, fid in enumerate(tr["customdata"]):
                where[fid] = (tr, i)
        for fid, rep in reports.items():
            entry = rep["sensors"][sensor]
            tr, i = where[fid]
            over = entry["F_S_max"] > entry["tolerances"]["F_S_failed"]
            if entry.get("affected_by"):
                seen_affected += 1
                assert tr["name"] == AFFECTED, (sensor, fid)
                assert f"affected by {entry['affected_by']}" in tr["text"][i]
                assert tr["marker"]["color"] != STATE_COLOURS["serviceable"]
            elif over:
                assert tr["name"] == "failed", (sensor, fid)
            if over:
                seen_over += 1
                assert tr["name"] != "serviceable", (sensor, fid, entry["state"])
        # the β_S trend draws the same flight the same way (the F_S verdict is the sensor's)
        beta = figs[f"{sensor}: β_S max"]
        names = {fid: tr["name"] for tr in beta["data"][1:] for fid in tr["customdata"]}
        assert names == {fid: tr["name"] for fid, (tr, _) in where.items()}
        # and carries no F_S tolerance line (not its tolerance)
        assert not [s for s in beta["layout"]["shapes"] if s.get("xref") == "paper"]
    # the fixture's 30 sigma step smears into other sensors (far beyond their failed lines)
    assert seen_affected >= 1 and seen_over >= 2


def test_secondary_to_is_read_from_the_stored_report_entry(fleet):
    engine = make_engine(fleet["settings"].database_url)
    try:
        with make_sessionmaker(engine)() as s:
            faulty = fleet["flights"][-1]
            row = s.query(FlightResult).filter_by(flight_id=faulty, name="gyro_z").one()
            # as the diagnosis will store a sensor failed in its own right behind a primary
            row.state = "failed"
            row.data = {
                **row.data,
                "state": "failed",
                "affected_by": None,
                "secondary_to": "accel_x",
            }
            s.flush()
            ac = fleet_service.get_aircraft(s, org_id=row_org(s, faulty), tail=TAIL)
            view = aircraft_view(s, aircraft=ac)
            gz = next(x for x in view["sensors"] if x["sensor"] == "gyro_z")
            p = next(p for p in gz["series"]["F_S_max"] if p["flight"] == faulty)
            assert p["relation"].kind == "secondary_to" and p["relation"].other == "accel_x"
            assert p["drawn"] == "failed" and p["level"] == "failed"
            assert gz["relation"].kind == "secondary_to"  # the latest flight's, for the table
            ay = next(x for x in view["sensors"] if x["sensor"] == "accel_y")
            q = next(p for p in ay["series"]["F_S_max"] if p["flight"] == faulty)
            assert q["relation"].kind == "affected_by" and q["drawn"] == "affected"
            s.rollback()
    finally:
        engine.dispose()


def row_org(session, flight_id: str) -> str:
    from navhealth.flights.models import Flight

    return session.get(Flight, flight_id).org_id


def test_flight_page_evidence_is_readable(fleet):
    c = fleet["client"]
    login(c, "d-viewer")
    page = c.get(f"/flights/{fleet['flights'][-1]}").text
    table = page[page.index('<table class="decisions">') :]
    table = table[: table.index("</table>")]
    cells = re.findall(r'<td class="evidence">(.*?)</td>', table, re.S)
    assert cells and any("(failed tolerance) at t = " in cell for cell in cells)
    for cell in cells:
        # no dump of raw floats: every number is short
        assert not re.search(r"\d+\.\d{4,}", cell), cell
        assert len(re.findall(r"\d+\.\d+", cell)) < 40, cell
    row = re.search(r'id="decision-gyro_y">(.*?)</tr>', table, re.S).group(1)
    assert "affected by accel_x" in row and "on its own statistic: failed" in row


def test_a_six_second_log_is_shown_as_insufficient_data_not_serviceable(fleet):
    from .helpers import short_flight_zip, upload, wait_jobs

    c = fleet["client"]
    job = upload(c, fleet["key_b"], short_flight_zip(6.0, tail="SHORT-1"))
    wait_jobs(c, fleet["key_b"], [job["job"]])
    login(c, "b-engineer")
    fleet_page = c.get("/").text
    row = re.search(r'data-tail="SHORT-1">(.*?)</tr>', fleet_page, re.S).group(1)
    assert "state-serviceable" in row and "insufficient data" in row
    page = c.get(f"/flights/{job['flight']}").text
    assert 'id="insufficient"' in page
    assert "shorter than the 120 s F_S window" in page
    row = re.search(r'id="decision-accel_x">(.*?)</tr>', page, re.S).group(1)
    assert "insufficient data" in row
    ac = c.get("/aircraft/SHORT-1").text
    assert "insufficient data" in ac
    c.cookies.set("navhealth_lang", "ru")
    page = c.get(f"/flights/{job['flight']}").text
    assert "недостаточно данных" in page and "короче окна F_S (120 с)" in page
    c.cookies.set("navhealth_lang", "en")
