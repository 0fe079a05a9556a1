"""The bias prognosis through the service (issue 17.4): six real flights of one tail whose
``gyro_x`` bias steps down by 0.4 sigma a flight, uploaded and analysed by the app; the trends
API carries the prognosis of the stored ``bias_mean`` against the model's ±3 sigma, the
aircraft page shows it with the statistic that drove it, and the fleet page's nearest limit
is the same prognosis."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from navhealth.main import create_app

from .helpers import login, make_org, settings_for, upload, wait_jobs

TAIL = "BIAS-1"
N_FLIGHTS = 6
STEP_SIGMA = -0.4  #: the bias step of flight k is k * STEP_SIGMA * bias_sigma
#: the true Gauss-Markov bias of gyro_x is 0.05 of the model's, so the steps make the trend
#: (the filter assumes the default model: the limit is 3 of *its* sigma)
TRUE_GM_SCALE = 0.05


def _sigma() -> float:
    from navhealth.sensor_model import default_model

    return default_model().axis("gyro_x").bias_sigma


def _aged_zip(k: int) -> bytes:
    from navhealth.flightlog import write_flightlog
    from navhealth.sensor_model import default_model
    from navhealth.simulation import simulate_flight

    sigma = _sigma()
    truth = default_model()
    truth.axis("gyro_x").bias_sigma = TRUE_GM_SCALE * sigma
    log = simulate_flight(
        duration_s=600.0,
        seed=300 + k,
        tail=TAIL,
        flight_id=f"{TAIL}-{k + 1:04d}",
        imu_serial="IMU-B-1",
        start_utc=f"2026-11-{k + 1:02d}T08:00:00Z",
        faults=[f"gyro_x:step:0:{k * STEP_SIGMA * sigma:.9g}"] if k else [],
        true_model=truth,
        imu_hz=50.0,
        gnss_hz=5.0,
    )
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "f.zip"
        write_flightlog(p, log)
        return p.read_bytes()


@pytest.fixture(scope="module")
def aged(tmp_path_factory):
    settings = settings_for(tmp_path_factory.mktemp("bias-prognosis"))
    _, key = make_org(settings.database_url, {"bp-viewer": "viewer"})
    with TestClient(create_app(settings)) as client:
        jobs = [upload(client, key, _aged_zip(k)) for k in range(N_FLIGHTS)]
        wait_jobs(client, key, [j["job"] for j in jobs], timeout=600.0)
        yield {"client": client, "key": key, "flights": [j["flight"] for j in jobs]}


def _trend(aged, sensor, metric):
    r = aged["client"].get(
        f"/api/v1/aircraft/{TAIL}/trends",
        params={"sensor": sensor, "metric": metric},
        headers={"Authorization": f"Bearer {aged['key']}"},
    )
    assert r.status_code == 200, r.text
    return r.json()


def test_trends_api_carries_the_bias_prognosis(aged):
    from navhealth.diagnostics.prognosis import bias_prognosis

    tr = _trend(aged, "gyro_x", "bias_mean")
    sigma = _sigma()
    # the points are the reports' bias_mean, falling with the steps
    assert len(tr["points"]) == N_FLIGHTS
    h = {"Authorization": f"Bearer {aged['key']}"}
    reports = [
        aged["client"].get(f"/api/v1/flights/{f}/report", headers=h).json() for f in aged["flights"]
    ]
    assert [p["value"] for p in tr["points"]] == [
        r["sensors"]["gyro_x"]["bias_mean"] for r in reports
    ]
    bias = tr["prognosis"]["bias_mean"]
    assert bias["status"] == "to_limit" and bias["reason"] is None
    assert bias["slope_per_h"] < 0 and bias["limit"] == pytest.approx(-3.0 * sigma)
    assert bias["bias_limit"] == pytest.approx(3.0 * sigma) and bias["limit_sigma"] == 3.0
    assert bias["n"] == bias["segment_flights"] == N_FLIGHTS
    assert 0.0 <= bias["hours_lo"] <= bias["hours"] <= bias["hours_hi"]
    # the same as bias_prognosis on the points at their flights' ends (10-minute flights)
    ends = [p["flight_hours"] + 600.0 / 3600.0 for p in tr["points"]]
    direct = bias_prognosis(ends, [p["value"] for p in tr["points"]], 3.0 * sigma)
    assert direct.status == "to_limit"
    assert bias["hours"] == pytest.approx(direct.hours, abs=1e-3)
    # the sensor's prognosis is the nearer of the two, and says which: on these flights the
    # F_S of gyro_x shows no significant trend (measured: slope 5.0 +- 2.8 per hour)
    fs = tr["prognosis"]["F_S_max"]
    assert fs["status"] == "no_trend" and fs["limit_name"] == "degraded"
    assert tr["prognosis"]["statistic"] == "bias_mean"
    assert {k: v for k, v in tr["prognosis"].items() if k not in ("F_S_max", "bias_mean")} == {
        k: v for k, v in bias.items() if k not in ("bias_limit", "limit_sigma")
    }
    # whichever metric is asked for, the sensor's prognosis is the same; a channel has none
    assert _trend(aged, "gyro_x", "F_S_max")["prognosis"] == tr["prognosis"]
    assert "prognosis" not in _trend(aged, "gnss_vel_n", "beta_max")


def test_aircraft_and_fleet_pages_show_it(aged):
    from sqlalchemy import select

    from navhealth.dashboard.aircraft_queries import aircraft_view
    from navhealth.db import make_engine, make_sessionmaker
    from navhealth.fleet.models import Aircraft

    c = aged["client"]
    tr = _trend(aged, "gyro_x", "bias_mean")["prognosis"]
    engine = make_engine(c.app.state.settings.database_url)
    try:
        with make_sessionmaker(engine)() as s:
            ac = s.scalar(select(Aircraft).where(Aircraft.tail == TAIL))
            view = aircraft_view(s, aircraft=ac)
    finally:
        engine.dispose()
    o = next(x for x in view["sensors"] if x["sensor"] == "gyro_x")["outlook"]
    # the page's points stand at hours rounded to 1e-4 h: the same prognosis to that
    assert o.chosen.statistic == tr["statistic"]
    assert o.bias.prognosis.status == tr["bias_mean"]["status"] == "to_limit"
    assert o.bias.prognosis.hours == pytest.approx(tr["bias_mean"]["hours"], abs=1e-3)
    login(c, "bp-viewer")
    page = c.get(f"/aircraft/{TAIL}").text
    row = page[page.index('href="#sensor-gyro_x"') :].split("</tr>")[0]
    assert 'data-statistic="bias_mean"' in row
    assert "flight hours to the ±3σ bias limit (95 %:" in row
    assert "(from the bias trend)" in row and "F_S max: no trend" in row
    # the fleet's nearest limit: the earliest crossing of any sensor's prognosis on the page
    crossing = [
        (x["prognosis"].hours, x["sensor"])
        for x in view["sensors"]
        if x["prognosis"].status in ("to_limit", "beyond")
    ]
    hours, sensor = min(crossing)
    fleet = c.get("/").text
    due = fleet[fleet.index(f'data-tail="{TAIL}"') :].split("</tr>")[0]
    cell = due[due.index('class="due"') :].split("</td>")[0]
    assert f"({sensor})" in cell
    assert float(cell.split('data-value="')[1].split('"')[0]) == pytest.approx(hours, abs=2e-3)
