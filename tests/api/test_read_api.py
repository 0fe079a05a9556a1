"""Read API: aircraft with condition, detail with units, paginated flights, trends with
tolerance and replacement markers, sensor model, healthz, metrics, OpenAPI."""

from __future__ import annotations

from .helpers import auth, flight_zip, make_org, upload, wait_job


def test_fleet_views(client, settings):
    _, key = make_org(settings.database_url)
    starts = ["2026-12-01T08:00:00Z", "2026-12-02T08:00:00Z", "2026-12-03T08:00:00Z"]
    serials = ["IMU-A", "IMU-A", "IMU-B"]  # the third flight has a replaced IMU
    jobs = []
    for n, (st, serial) in enumerate(zip(starts, serials, strict=True)):
        r = upload(client, key, flight_zip(80 + n, tail="RD-1", imu_serial=serial, start_utc=st))
        assert r.status_code == 202
        jobs.append(r.json())
    for j in jobs:
        assert wait_job(client, key, j["job"])["status"] == "succeeded"
    h = auth(key)
    fleet = client.get("/api/v1/aircraft", headers=h).json()
    assert [a["tail"] for a in fleet] == ["RD-1"]
    assert fleet[0]["flights"] == 3 and fleet[0]["condition"] in (
        "serviceable",
        "degraded",
        "failed",
    )
    assert fleet[0]["condition_flight"] == jobs[-1]["flight"]
    detail = client.get("/api/v1/aircraft/RD-1", headers=h).json()
    imus = [u for u in detail["units"] if u["kind"] == "imu"]
    assert [u["serial"] for u in imus] == ["IMU-A", "IMU-B"]
    assert imus[0]["removed_at"] == starts[2] and imus[1]["removed_at"] is None
    page = client.get("/api/v1/aircraft/RD-1/flights?limit=2&offset=0", headers=h).json()
    assert page["total"] == 3 and len(page["flights"]) == 2
    assert page["flights"][0]["start_utc"] == starts[2]  # newest first
    page2 = client.get("/api/v1/aircraft/RD-1/flights?limit=2&offset=2", headers=h).json()
    assert len(page2["flights"]) == 1
    tr = client.get(
        "/api/v1/aircraft/RD-1/trends",
        params={"sensor": "accel_x", "metric": "beta_S_max"},
        headers=h,
    ).json()
    reports = [client.get(f"/api/v1/flights/{j['flight']}/report", headers=h).json() for j in jobs]
    assert [p["value"] for p in tr["points"]] == [
        r["sensors"]["accel_x"]["beta_S_max"] for r in reports
    ]
    assert [p["flight_hours"] for p in tr["points"]] == [0.0, 600 / 3600, 1200 / 3600] or all(
        abs(a - b) < 1e-3
        for a, b in zip([p["flight_hours"] for p in tr["points"]], [0.0, 1 / 6, 2 / 6], strict=True)
    )
    assert tr["tolerance"] is not None and tr["tolerance"] > 0
    assert [m["serial"] for m in tr["replacements"]] == ["IMU-B"]
    ch = client.get(
        "/api/v1/aircraft/RD-1/trends",
        params={"sensor": "gnss_vel_n", "metric": "beta_max"},
        headers=h,
    ).json()
    assert [p["value"] for p in ch["points"]] == [
        r["channels"]["gnss_vel_n"]["beta_max"] for r in reports
    ]
    bad = client.get(
        "/api/v1/aircraft/RD-1/trends", params={"sensor": "accel_x", "metric": "no_such"}, headers=h
    )
    assert bad.status_code == 422 and "known" in bad.json()["detail"]
    sm = client.get("/api/v1/aircraft/RD-1/sensors/gyro_z/model", headers=h).json()
    assert sm["unit_serial"] == "IMU-B" and sm["sensor"] == "gyro_z"
    assert isinstance(sm["flights"], list) and isinstance(sm["versions"], list)
    assert client.get("/api/v1/aircraft/RD-1/sensors/nope/model", headers=h).status_code == 422


def test_healthz_metrics_openapi(client, settings):
    r = client.get("/healthz")
    assert r.status_code == 200 and r.json()["database"] == "ok"
    assert r.json()["queue"].startswith("ok")
    _, scraper = make_org(settings.database_url, scopes=("metrics",))  # authenticated (#16 L)
    m = client.get("/metrics", headers=auth(scraper)).text
    for name in (
        'navhealth_jobs{state="succeeded"}',
        "navhealth_uploads_total",
        "navhealth_job_duration_seconds_count",
        "navhealth_http_errors_total",
    ):
        assert name in m, name
    spec = client.get("/openapi.json").json()
    for path in (
        "/api/v1/flights",
        "/api/v1/jobs/{job_id}",
        "/api/v1/flights/{flight_id}/report",
        "/api/v1/aircraft",
        "/api/v1/aircraft/{tail}/trends",
        "/api/v1/aircraft/{tail}/sensors/{sensor}/model",
        "/api/v1/aircraft/{tail}/reprocess",
    ):
        assert path in spec["paths"], path
