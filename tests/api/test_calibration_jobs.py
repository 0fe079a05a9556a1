"""Calibration of tolerances as a job (issue 14 item 4, issue 15 item 3), on a reduced size.

Flights of 50 Hz IMU / 5 Hz GNSS under the default model have no calibration (the packaged one
is for 100 Hz / 10 Hz): the first analyses queue one calibration job for the key and say so in
their reports; the job fills the cache with the block ``navhealth calibrate --cache`` makes; a
later flight is judged under it and says so. An adopted unit model queues its own calibration,
and until it exists a flight is judged under the last calibrated version's tolerances.

The deterministic tests run the jobs in this process (a runner that only records what it is
sent); one test runs them on the real local pool.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
import time
from pathlib import Path

from fastapi.testclient import TestClient
from sqlalchemy import select

from navhealth.calibrations import service as calibrations
from navhealth.calibrations.models import CalibrationJob
from navhealth.calibrations.tasks import run_calibration
from navhealth.db import make_engine, make_sessionmaker
from navhealth.diagnostics.calibration_cache import CalibrationCache
from navhealth.diagnostics.profile import FlightProfile, model_fingerprint
from navhealth.flights.tasks import WorkerContext, run_job
from navhealth.main import create_app
from navhealth.sensor_model import default_model
from navhealth.storage import RawStore

from .helpers import auth, make_org, new_database, service_settings, upload, wait_job

#: a reduced calibration: 10 flights of 10 minutes (about 5 s warm on this machine)
REDUCED = {"calibrate_on_demand": True, "calibration_flights": 10, "calibration_flight_s": 600.0}
PROFILE = FlightProfile(50.0, 5.0, "maneuvering")
KEY = PROFILE.key()
MID_FP = model_fingerprint(default_model())


def _zip(seed: int, tail: str, day: int) -> bytes:
    """A 10-minute healthy flight at 50 Hz IMU / 5 Hz GNSS, default model (none in manifest)."""
    from navhealth.flightlog import write_flightlog
    from navhealth.simulation import simulate_flight

    log = simulate_flight(
        duration_s=600.0, seed=seed, imu_hz=50.0, gnss_hz=5.0, tail=tail,
        flight_id=f"{tail}-{seed}", imu_serial=f"IMU-{tail}",
        start_utc=f"2026-12-{day:02d}T08:00:00Z",
    )  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "f.zip"
        write_flightlog(p, log)
        return p.read_bytes()


class _Recorder:
    """A runner that records what it is sent; the test runs the jobs itself, in order."""

    name = "recorder"

    def __init__(self) -> None:
        self.sent: list[str] = []

    def submit(self, job_id: str) -> None:
        self.sent.append(job_id)

    submit_identification = submit_calibration = submit

    def pending(self, job_id: str) -> bool:
        return False

    def healthy(self) -> tuple[bool, str]:
        return True, "recorder"

    def close(self) -> None:
        return None


def _rows(url: str) -> list[CalibrationJob]:
    engine = make_engine(url)
    try:
        with make_sessionmaker(engine)() as s:
            return list(s.scalars(select(CalibrationJob).order_by(CalibrationJob.created_at)))
    finally:
        engine.dispose()


def _queued_analyses(url: str) -> set[str]:
    from navhealth.flights.models import Job

    engine = make_engine(url)
    try:
        with make_sessionmaker(engine)() as s:
            return set(s.scalars(select(Job.flight_id).where(Job.status == "queued")))
    finally:
        engine.dispose()


def _analyse(client, key, ctx, seed, tail, day, uploaded=None):
    ids = upload(client, key, _zip(seed, tail, day)).json()
    if uploaded is not None:
        uploaded.append(ids)
    assert run_job(ids["job"], ctx) == "succeeded"
    r = client.get(f"/api/v1/flights/{ids['flight']}/report", headers=auth(key))
    assert r.status_code == 200, r.text
    return r.json()


def test_calibration_job_per_key_fills_the_cache_and_follows_an_adopted_model(
    tmp_path, warm_numba, monkeypatch
):
    url, drop = new_database("sqlite", tmp_path)
    settings = service_settings(url, tmp_path / "data", sweep_interval_s=0.0, **REDUCED)
    org_id, key = make_org(url)
    sessions = make_sessionmaker(make_engine(url))
    ctx = WorkerContext(settings, sessions, RawStore(settings.data_dir), os.getpid())
    cache = CalibrationCache(settings.data_dir / "calibrations")
    try:
        with TestClient(create_app(settings, runner=_Recorder())) as client:
            # two flights of the same profile, no calibration: one job for the key
            uploaded: list[dict] = []
            first = [_analyse(client, key, ctx, 700 + d, "CAL-0001", d, uploaded) for d in (1, 2)]
            (job,) = _rows(url)
            assert (job.model_fingerprint, job.profile_key, job.trigger) == (MID_FP, KEY, "flight")
            assert (job.status, job.flights, job.flight_s) == ("queued", 10, 600.0)
            for rep in first:
                src = rep["tolerances"]["source"]
                assert src["calibrated"] is False and src["flight_profile"] == KEY
                assert src["calibration_job"]["id"] == job.id
                assert any(job.id in w for w in rep["warnings"])
                assert any("GNSS at 5 Hz" in w for w in rep["warnings"])

            # the job runs the CLI's calibration and fills the cache; its progress reaches 1
            assert run_calibration(job.id, ctx) == "succeeded"
            body = client.get(f"/api/v1/calibration-jobs/{job.id}", headers=auth(key)).json()
            assert body["status"] == "succeeded" and body["progress"] == 1.0, body
            assert body["result"]["outcome"] == "calibrated"
            block = cache.get(MID_FP, PROFILE)
            assert block is not None and block["calibrated_for"]["gnss_hz"] == 5.0
            assert block["calibration"]["flights"] == 10
            assert run_calibration(job.id, ctx) == "skipped"  # over: not run twice
            # the two flights judged while it was missing are queued for a new analysis
            flight_ids = {rep_ids["flight"] for rep_ids in uploaded}
            assert set(body["result"]["reanalysed"]) == flight_ids
            assert _queued_analyses(url) == flight_ids

            # the CLI makes the same block from the same size and seeds (wall time aside)
            from navhealth.cli import main as cli_main

            monkeypatch.setenv("NAVHEALTH_CALIBRATION_DIR", str(tmp_path / "cli-cache"))
            argv = ["calibrate", "--hours", "10", "--flight-s", "600", "--imu-hz", "50"]
            assert cli_main([*argv, "--gnss-hz", "5", "--cache"]) == 0
            cli_block = CalibrationCache(tmp_path / "cli-cache").get(MID_FP, PROFILE)
            assert cli_block is not None
            for b in (block, cli_block):
                b["calibration"].pop("seconds")
            assert json.dumps(cli_block, sort_keys=True) == json.dumps(block, sort_keys=True)

            # a later flight is judged under the calibration and says so; no new job
            later = _analyse(client, key, ctx, 703, "CAL-0001", 3)
            src = later["tolerances"]["source"]
            assert src["calibrated"] is True and src["model_fingerprint"] == MID_FP
            assert "calibration_job" not in src
            assert later["tolerances"]["sensors"]["source"].startswith("cached calibration")
            assert not any("calibrat" in w for w in later["warnings"])
            assert len(_rows(url)) == 1

            # a unit's adopted model queues its calibration for the profiles the unit flew
            from navhealth.fleet import service as fleet

            tuned = default_model().with_taus({"accel_z": 400.0})
            with sessions.begin() as s:
                aircraft = fleet.get_aircraft(s, org_id=org_id, tail="CAL-0001")
                version = fleet.add_model_version(
                    s, aircraft=aircraft, model=tuned.to_dict(), source="tuned"
                )
                queued = calibrations.after_adoption(
                    s, org_id=org_id, serial="IMU-CAL-0001", aircraft_id=aircraft.id,
                    model=tuned, model_version_id=version.id, settings=settings,
                )  # fmt: skip
                adopted = [(j.id, j.model_fingerprint, j.profile_key, j.trigger) for j in queued]
            tuned_fp = model_fingerprint(tuned)
            assert [a[1:] for a in adopted] == [(tuned_fp, KEY, "adopted")]

            # until it exists, the next flight is judged under the last calibrated version
            waiting = _analyse(client, key, ctx, 704, "CAL-0001", 4)
            src = waiting["tolerances"]["source"]
            assert waiting["model_used"]["accel"]["z"]["tau_s"] == 400.0
            assert src["calibrated"] is False
            assert (src["model_fingerprint"], src["flight_model_fingerprint"]) == (MID_FP, tuned_fp)
            assert "last calibrated model" in src["note"]
            assert (
                src["calibration_job"]["id"] == adopted[0][0]
            )  # the adoption's job, not a new one
            assert "earlier model" in waiting["tolerances"]["sensors"]["source"]
            assert len(_rows(url)) == 2

            # its job fills the cache: the next flight under it is judged calibrated (the
            # same selection the analyses above ran, without one more flight's analysis)
            assert run_calibration(adopted[0][0], ctx) == "succeeded"
            from navhealth.diagnostics.tolerances import tolerance_source, tolerances_for

            chosen = tolerances_for(tuned, PROFILE, cache, [default_model()])
            src = tolerance_source(chosen, tuned, PROFILE)
            assert src["calibrated"] is True and src["model_fingerprint"] == tuned_fp
    finally:
        sessions.kw["bind"].dispose()
        drop()


def test_calibration_runs_on_the_local_pool(tmp_path):
    url, drop = new_database("sqlite", tmp_path)
    settings = service_settings(url, tmp_path / "data", **REDUCED)
    _, key = make_org(url, users={"cal-eng": ("calibration-pw-1", "engineer")})
    try:
        with TestClient(create_app(settings)) as client:
            ids = upload(client, key, _zip(711, "CAL-0002", 1)).json()
            assert wait_job(client, key, ids["job"], timeout=240)["status"] == "succeeded"
            (job,) = client.get("/api/v1/calibration-jobs", headers=auth(key)).json()
            t0, seen = time.monotonic(), set()
            while job["status"] not in ("succeeded", "failed"):
                assert time.monotonic() - t0 < 240, job
                seen.add(job["stage"])
                time.sleep(0.2)
                job = client.get(f"/api/v1/calibration-jobs/{job['id']}", headers=auth(key)).json()
            assert job["status"] == "succeeded", job
            assert job["progress"] == 1.0 and job["attempts"] == 1
            assert Path(job["result"]["path"]).is_file()
            assert CalibrationCache(settings.data_dir / "calibrations").get(MID_FP, PROFILE)
            # the flight that waited for it is analysed again under it, on the pool
            assert job["result"]["reanalysed"] == [ids["flight"]]
            t0 = time.monotonic()
            while True:
                rep = client.get(f"/api/v1/flights/{ids['flight']}/report", headers=auth(key))
                if rep.status_code == 200 and rep.json()["tolerances"]["source"]["calibrated"]:
                    break
                assert time.monotonic() - t0 < 240, rep.text[:500]
                time.sleep(0.3)
            assert rep.json()["tolerances"]["sensors"]["source"].startswith("cached calibration")
            # the jobs page shows it with its progress
            login = client.get("/login").text
            csrf = re.search(r'name="csrf_token" value="([^"]+)"', login).group(1)
            form = {"username": "cal-eng", "password": "calibration-pw-1", "csrf_token": csrf}
            assert client.post("/login", data=form, follow_redirects=False).status_code == 303
            page = client.get("/jobs").text
            client.cookies.clear()
            table = page[page.index('id="calibration-jobs-table"') :]
            assert job["id"] in table and MID_FP in table and "50 Hz IMU, 5 Hz GNSS" in table
            assert "100 %" in table and "10 × 600 s" in table
    finally:
        drop()


def test_failed_calibration_stays_failed_until_retried_and_the_sweeper_sends_queued_ones(
    tmp_path, monkeypatch
):
    """A deterministic failure fails the job once (not re-queued by every flight that needs
    it; the report says it failed); an admin's retry queues it again; the sweeper sends a
    queued job nobody sent, and a running one whose heartbeat stopped."""
    from navhealth.calibrations import tasks as calibration_tasks
    from navhealth.db import utcnow

    url, drop = new_database("sqlite", tmp_path)
    settings = service_settings(url, tmp_path / "data", **REDUCED)
    org_id, _ = make_org(url)
    sessions = make_sessionmaker(make_engine(url))
    ctx = WorkerContext(settings, sessions, RawStore(settings.data_dir), os.getpid())
    report = {
        "flight_profile": PROFILE.to_json(),
        "tolerances": {"source": {"calibrated": False}},
        "warnings": [],
    }
    try:
        with sessions.begin() as s:
            job_id = calibrations.after_analysis(
                s, org_id=org_id, flight_id="fl_x", aircraft_id=None, model=default_model(),
                report=report, settings=settings,
            ).id  # fmt: skip
        assert report["tolerances"]["source"]["calibration_job"] == {
            "id": job_id,
            "status": "queued",
        }

        def broken(*args, **kwargs):
            raise ValueError("no usable flight maxima")

        monkeypatch.setattr("navhealth.diagnostics.on_demand.calibrate", broken)
        assert calibration_tasks.run_calibration(job_id, ctx) == "failed"
        again = dict(report, warnings=[], tolerances={"source": {"calibrated": False}})
        with sessions.begin() as s:
            job = calibrations.after_analysis(
                s, org_id=org_id, flight_id="fl_y", aircraft_id=None, model=default_model(),
                report=again, settings=settings,
            )  # fmt: skip
            assert (job.id, job.status, job.attempts) == (job_id, "failed", 1)
            assert "no usable flight maxima" in job.error
        assert "failed" in again["warnings"][0] and "retry" in again["warnings"][0]

        sent: list[str] = []
        with sessions.begin() as s:
            calibrations.retry(s, org_id=org_id, job_id=job_id, settings=settings)
        assert calibration_tasks.sweep(sessions, settings, sent.append) == [job_id] == sent
        assert calibration_tasks.sweep(sessions, settings, sent.append) == []  # just sent
        # a worker that claimed it and died: re-sent once its heartbeat is stale
        assert calibration_tasks.claim(ctx, job_id) is not None
        with sessions.begin() as s:
            s.get_one(CalibrationJob, job_id).heartbeat_at = utcnow().replace(year=2000)
        assert calibration_tasks.sweep(sessions, settings, sent.append) == [job_id]
        with sessions() as s:
            job = s.get_one(CalibrationJob, job_id)
            assert (job.status, job.attempts) == ("queued", 1)
            assert "worker lost" in job.error
        # succeeded, but the block is not in this worker's cache: not re-run by itself (a
        # worker without the shared data directory would loop); said, and retryable
        with sessions.begin() as s:
            s.get_one(CalibrationJob, job_id).status = "succeeded"
        third = dict(report, warnings=[], tolerances={"source": {"calibrated": False}})
        with sessions.begin() as s:
            job = calibrations.after_analysis(
                s, org_id=org_id, flight_id="fl_z", aircraft_id=None, model=default_model(),
                report=third, settings=settings,
            )  # fmt: skip
            assert job.status == "succeeded"
            (row,) = calibrations.job_rows(s, org_id=org_id, settings=settings)
            assert row["retryable"] is True
        assert "NAVHEALTH_DATA_DIR" in third["warnings"][0]
        with sessions.begin() as s:
            assert calibrations.retry(
                s, org_id=org_id, job_id=job_id, settings=settings
            ).status == ("queued")
    finally:
        sessions.kw["bind"].dispose()
        drop()


def test_an_identification_that_adopts_a_model_queues_its_calibration(tmp_path, warm_numba):
    """The likelihood identification's adoption (run in this process, step by step as the
    runners do) queues the calibration of the adopted model for the unit's flight profile."""
    from navhealth.fleet.identify_tasks import run_curve, run_step
    from navhealth.sensor_model import parse_model

    from .helpers import ID_SERIAL, identification_flights

    url, drop = new_database("sqlite", tmp_path)
    settings = service_settings(url, tmp_path / "data", sweep_interval_s=0.0, **REDUCED)
    _, key = make_org(url)
    sessions = make_sessionmaker(make_engine(url))
    ctx = WorkerContext(settings, sessions, RawStore(settings.data_dir), os.getpid())
    try:
        with TestClient(create_app(settings, runner=_Recorder())) as client:
            for path in identification_flights(tmp_path):
                assert run_job(upload(client, key, path.read_bytes()).json()["job"], ctx) == (
                    "succeeded"
                )
            (flight_job,) = _rows(url)  # the flights' own: their manifest model, uncalibrated
            assert (flight_job.trigger, flight_job.profile_key) == ("flight", KEY)
            r = client.post(f"/api/v1/units/{ID_SERIAL}/identify", headers=auth(key))
            job_id = r.json()["id"]
            for _ in range(20):
                outcome = run_step(job_id, ctx)
                if outcome.kind != "fanout":
                    break
                for spec in outcome.specs:
                    run_curve(job_id, spec, ctx)
            assert outcome.kind == "succeeded"
            body = client.get(f"/api/v1/identification-jobs/{job_id}", headers=auth(key)).json()
            assert "accel_z" in body["result"]["adopted"], body
            with sessions() as s:
                from navhealth.fleet.models import SensorModelVersion

                (version,) = s.scalars(select(SensorModelVersion))
                tuned_fp = model_fingerprint(parse_model(version.model))
                vid = version.id
            rows = _rows(url)
            assert len(rows) == 2
            adopted = rows[1]
            assert (adopted.trigger, adopted.model_fingerprint, adopted.profile_key) == (
                "adopted",
                tuned_fp,
                KEY,
            )
            assert adopted.model_version_id == vid and adopted.status == "queued"
            assert adopted.model["accel"]["z"]["tau_s"] == body["result"]["taus_s"]["accel_z"]
            # the unit's flights are re-analysed once that calibration has succeeded, not now
            # (issue 15.4): what its success runs, here without the calibration's cost
            assert body["result"]["reprocessing"] == {
                "after_calibration": [adopted.id],
                "flights": [],
            }
            from navhealth.flights.models import Flight, Job
            from navhealth.flights.reanalysis import reanalyse_adopted

            with sessions.begin() as s:
                assert s.scalar(select(Job).where(Job.status == "queued")) is None
                ac_id = s.scalars(select(Flight.aircraft_id)).first()
                fids = reanalyse_adopted(
                    s, org_id=adopted.org_id, aircraft_id=ac_id, version_id=vid,
                    settings=settings,
                )  # fmt: skip
                assert len(fids) == 2 and len(s.scalars(select(Job).where(
                    Job.status == "queued")).all()) == 2  # fmt: skip
    finally:
        sessions.kw["bind"].dispose()
        drop()
