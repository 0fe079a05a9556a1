"""Dashboard render time: the fleet page and an aircraft page with 200 analysed flights.

One real 10 min flight is analysed; its results are stored 200 times for one tail (plus 5
more tails of 20 flights) through ``flights.service.store_results``, the code the workers
use. Target: each page renders server-side in < 300 ms. Baseline measured in the same run:
``GET /healthz`` (the app's fixed per-request cost).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from datetime import datetime, timedelta
from pathlib import Path


def _build(tmp: Path):
    from navhealth.accounts import service as accounts
    from navhealth.all_models import import_models
    from navhealth.config import Settings
    from navhealth.cycle import analyze_flight
    from navhealth.db import make_engine, make_sessionmaker, migrate
    from navhealth.fleet import service as fleet
    from navhealth.flights import service as fs
    from navhealth.flights.models import Flight, Job
    from navhealth.flights.series import build_series
    from navhealth.sensor_model import default_model
    from navhealth.simulation import simulate_flight

    url = f"sqlite:///{tmp / 'b.db'}"
    migrate(url)
    import_models()
    log = simulate_flight(duration_s=600.0, seed=5, faults=["accel_x:step:300:20sigma"])
    report = analyze_flight(log, default_model())
    doc, series = report.to_json(), build_series(report)
    engine = make_engine(url)
    with make_sessionmaker(engine).begin() as s:
        org = accounts.create_org(s, name="bench")
        accounts.create_user(s, org=org, username="bench", password="bench-pw-1", role="engineer")
        t0 = datetime(2026, 1, 1)
        for k, n in enumerate([200, 20, 20, 20, 20, 20]):
            ac = fleet.get_or_create_aircraft(s, org_id=org.id, tail=f"B-{k}")
            for j in range(n):
                f = Flight(
                    org_id=org.id,
                    aircraft_id=ac.id,
                    tail=ac.tail,
                    flight_id=f"B-{k}-{j:04d}",
                    start_utc=t0 + timedelta(hours=6 * j + k),
                    duration_s=1800.0,
                    sha256=f"{k:02d}{j:062d}",
                    size_bytes=1,
                    format="navhealth-v1",
                    imu_serial="IMU-B",
                )
                s.add(f)
                s.flush()
                job = Job(org_id=org.id, flight_id=f.id, status="succeeded")
                s.add(job)
                s.flush()
                fs.store_results(
                    s,
                    flight=f,
                    job=job,
                    report=doc,
                    series=series,
                    model_source="default",
                    model_version_id=None,
                )
    engine.dispose()
    return Settings(
        database_url=url,
        data_dir=tmp / "data",
        pool_workers=1,
        warmup=False,
        cookie_secure=False,
        sweep_interval_s=0.0,
    )


def _time(client, url: str, n: int = 7) -> float:
    client.get(url)
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        r = client.get(url)
        out.append(time.perf_counter() - t0)
        assert r.status_code == 200, (url, r.status_code)
    return statistics.median(out)


def main() -> None:
    from fastapi.testclient import TestClient

    from navhealth.main import create_app

    with tempfile.TemporaryDirectory() as d:
        settings = _build(Path(d))
        with TestClient(create_app(settings)) as c:
            r = c.post("/api/v1/session", json={"username": "bench", "password": "bench-pw-1"})
            assert r.status_code == 200
            base = _time(c, "/healthz")
            rows = [
                ("fleet page (6 tails, 300 flights)", _time(c, "/")),
                ("aircraft page (200 flights)", _time(c, "/aircraft/B-0")),
                ("aircraft page (20 flights)", _time(c, "/aircraft/B-1")),
            ]
    print(f"{'page':38s} {'median ms':>10s} {'target ms':>10s} {'x healthz':>10s}")
    for name, t in rows:
        print(f"{name:38s} {1e3 * t:10.1f} {300.0:10.0f} {t / base:10.1f}")
    print(f"{'baseline GET /healthz':38s} {1e3 * base:10.1f}")


if __name__ == "__main__":
    main()
