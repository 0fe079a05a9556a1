"""Service benchmarks: upload-to-result latency (1 h flight), trend query p95 with 1 000
flights on one tail (SQLite, and PostgreSQL when NAVHEALTH_TEST_DATABASE_URL is set) against
the 50 ms target, and upload streaming throughput. Baselines are measured in the same run:
the bare ``analyze_flight`` time for the latency, a raw primary-key SELECT for the trend
query, and copying the same bytes to a file for the upload."""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))


def _row(name: str, value: float, unit: str, target: str, base: float | None) -> None:
    ratio = f"{value / base:8.2f}x" if base else "       -"
    print(f"{name:44s} {value:10.3f} {unit:5s} target {target:>10s}  vs baseline {ratio}")


def _seed_trend(url: str, n: int = 1000) -> tuple[str, str]:
    """1 000 analysed-looking flights on one tail: results and metric rows, no analysis."""
    from datetime import datetime, timedelta

    from tests.api.helpers import make_org

    from navhealth.all_models import import_models
    from navhealth.db import make_engine, make_sessionmaker
    from navhealth.fleet.service import get_or_create_aircraft
    from navhealth.flights.models import Flight, FlightResult, MetricValue

    org_id, key = make_org(url)
    import_models()
    eng = make_engine(url)
    with make_sessionmaker(eng).begin() as s:
        ac = get_or_create_aircraft(s, org_id=org_id, tail="BENCH-1")
        t0 = datetime(2026, 1, 1)
        for i in range(n):
            f = Flight(
                org_id=org_id,
                aircraft_id=ac.id,
                tail="BENCH-1",
                flight_id=f"B-{i:05d}",
                start_utc=t0 + timedelta(hours=6 * i),
                duration_s=3600.0,
                sha256=f"{i:064x}",
                size_bytes=1,
                format="x",
                imu_serial="IMU-B",
                status="analyzed",
            )
            s.add(f)
            s.flush()
            for sensor in ("accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z"):
                s.add(
                    FlightResult(
                        flight_id=f.id, kind="sensor", name=sensor, state="serviceable", data={}
                    )
                )
                for metric in ("F_S_max", "beta_S_max", "bias_mean", "identified.tau_s"):
                    s.add(
                        MetricValue(
                            flight_id=f.id,
                            aircraft_id=ac.id,
                            subject=sensor,
                            metric=metric,
                            value=float(i),
                            start_utc=f.start_utc,
                        )
                    )
    eng.dispose()
    return org_id, key


def bench_trend(kind: str) -> None:
    from fastapi.testclient import TestClient
    from sqlalchemy import text
    from tests.api.helpers import auth, new_database, service_settings

    from navhealth.db import make_engine
    from navhealth.main import create_app

    with tempfile.TemporaryDirectory() as tmp:
        url, drop = new_database(kind, Path(tmp))
        try:
            _, key = _seed_trend(url)
            settings = service_settings(url, Path(tmp) / "data", sweep_interval_s=0)
            with TestClient(create_app(settings, runner=_NullRunner())) as client:
                times = []
                for _ in range(60):
                    t = time.perf_counter()
                    r = client.get(
                        "/api/v1/aircraft/BENCH-1/trends",
                        params={"sensor": "accel_x", "metric": "F_S_max"},
                        headers=auth(key),
                    )
                    times.append(time.perf_counter() - t)
                    assert r.status_code == 200 and len(r.json()["points"]) == 1000
            eng = make_engine(url)
            base = []
            with eng.connect() as c:
                for _ in range(60):
                    t = time.perf_counter()
                    c.execute(text("SELECT id FROM orgs LIMIT 1")).all()
                    base.append(time.perf_counter() - t)
            eng.dispose()
            p95 = statistics.quantiles(times, n=20)[-1] * 1e3
            _row(
                f"trend query p95, 1000 flights ({kind})",
                p95,
                "ms",
                "< 50 ms",
                statistics.quantiles(base, n=20)[-1] * 1e3,
            )
        finally:
            drop()


class _NullRunner:
    name = "bench"

    def submit(self, job_id: str) -> None: ...
    def pending(self, job_id: str) -> bool:
        return False

    def healthy(self):
        return True, "bench"

    def close(self) -> None: ...


def bench_latency_and_throughput() -> None:
    from fastapi.testclient import TestClient
    from tests.api.helpers import (
        flight_zip,
        make_org,
        new_database,
        service_settings,
        upload,
        wait_job,
    )

    from navhealth.cycle import analyze_flight
    from navhealth.flightlog import read_any
    from navhealth.flights.tasks import warm_up
    from navhealth.main import create_app
    from navhealth.sensor_model import default_model

    warm_up()
    data = flight_zip(90, tail="LAT-1", duration_s=3600.0)
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "f.zip"
        p.write_bytes(data)
        t = time.perf_counter()
        analyze_flight(read_any(p), default_model())
        base = time.perf_counter() - t
        url, drop = new_database("sqlite", Path(tmp))
        settings = service_settings(url, Path(tmp) / "data", pool_workers=1)
        _, key = make_org(url)
        with TestClient(create_app(settings)) as client:
            wait_job(client, key, upload(client, key, flight_zip(91, tail="LAT-0")).json()["job"])
            t = time.perf_counter()
            ids = upload(client, key, data).json()
            job = wait_job(client, key, ids["job"], timeout=600)
            lat = time.perf_counter() - t
            assert job["status"] == "succeeded"
            _row("upload-to-result latency, 1 h flight", lat, "s", "-", base)
            # throughput: the same bytes streamed as a raw body, rejected only after storing
            # is not possible, so time the receive path with an invalid (non-ZIP) body
            blob = os.urandom(64 << 20)
            t = time.perf_counter()
            r = client.post(
                "/api/v1/flights",
                content=blob,
                headers={"Authorization": f"Bearer {key}", "Content-Type": "application/zip"},
            )
            up = time.perf_counter() - t
            assert r.status_code == 422
            t = time.perf_counter()
            (Path(tmp) / "copy.bin").write_bytes(blob)
            os.fsync(os.open(Path(tmp) / "copy.bin", os.O_RDONLY))
            cp = time.perf_counter() - t
            _row("upload streaming throughput (64 MiB)", 64 / up, "MiB/s", "-", 64 / cp)
        drop()


def main() -> None:
    print(f"{'measure':44s} {'value':>10s} {'unit':5s}")
    bench_latency_and_throughput()
    bench_trend("sqlite")
    if os.environ.get("NAVHEALTH_TEST_DATABASE_URL"):
        bench_trend("postgresql")
    else:
        print("trend query on PostgreSQL: skipped (NAVHEALTH_TEST_DATABASE_URL not set)")


if __name__ == "__main__":
    main()
