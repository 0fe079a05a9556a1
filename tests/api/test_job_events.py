"""Server-sent events of jobs: ``GET /api/v1/jobs/{id}/events`` and ``/jobs/events?id=…``."""

from __future__ import annotations

import json

from .helpers import auth, flight_zip, make_org, upload, wait_job

ORDER = {"queued": 0, "running": 1, "succeeded": 2, "failed": 2}


def parse_sse(body: str) -> list[tuple[str, dict]]:
    """(event, data) of each event of a ``text/event-stream`` body; comments and retry skipped."""
    out = []
    for block in body.split("\n\n"):
        name, data = None, []
        for line in block.splitlines():
            if line.startswith("event: "):
                name = line[len("event: ") :]
            elif line.startswith("data: "):
                data.append(line[len("data: ") :])
        if name is not None:
            out.append((name, json.loads("\n".join(data))))
    return out


def test_one_job_streams_until_it_ends(client, settings):
    _, key = make_org(settings.database_url)
    ids = upload(client, key, flight_zip(41, tail="SSE-1")).json()
    r = client.get(f"/api/v1/jobs/{ids['job']}/events", headers=auth(key))
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("text/event-stream")
    assert r.text.startswith("retry: ")
    events = parse_sse(r.text)
    names = [n for n, _ in events]
    assert names == ["job"] * (len(names) - 1) + ["end"]
    jobs = [d for n, d in events if n == "job"]
    assert {(j["id"], j["flight"]) for j in jobs} == {(ids["job"], ids["flight"])}
    # each event is a change, in the job's order, and the last is the finished job as GET says
    assert all(a != b for a, b in zip(jobs, jobs[1:], strict=False))
    assert [ORDER[j["status"]] for j in jobs] == sorted(ORDER[j["status"]] for j in jobs)
    running = [j["progress"] for j in jobs if j["status"] == "running"]
    assert running == sorted(running)
    assert jobs[-1] == client.get(f"/api/v1/jobs/{ids['job']}", headers=auth(key)).json()
    assert jobs[-1]["status"] == "succeeded" and jobs[-1]["progress"] == 1.0
    assert events[-1][1] == {"jobs": [ids["job"]]}
    # a finished job: its state once, then the end
    again = parse_sse(client.get(f"/api/v1/jobs/{ids['job']}/events", headers=auth(key)).text)
    assert [n for n, _ in again] == ["job", "end"] and again[0][1] == jobs[-1]


def test_several_jobs_on_one_stream(client, settings):
    _, key = make_org(settings.database_url)
    a = upload(client, key, flight_zip(42, tail="SSE-2")).json()["job"]
    b = upload(client, key, flight_zip(43, tail="SSE-2")).json()["job"]
    r = client.get(f"/api/v1/jobs/events?id={a}&id={b}&id={a}", headers=auth(key))
    assert r.status_code == 200, r.text
    events = parse_sse(r.text)
    assert events[-1] == ("end", {"jobs": sorted([a, b])})
    last = {d["id"]: d for n, d in events if n == "job"}
    assert set(last) == {a, b} and {d["status"] for d in last.values()} == {"succeeded"}
    for job in (a, b):
        assert last[job] == wait_job(client, key, job)


def test_events_need_a_caller_and_hide_other_organisations_jobs(client, settings):
    _, key = make_org(settings.database_url)
    _, other = make_org(settings.database_url)
    job = upload(client, key, flight_zip(44, tail="SSE-3")).json()["job"]
    assert client.get(f"/api/v1/jobs/{job}/events").status_code == 401
    assert client.get(f"/api/v1/jobs/events?id={job}").status_code == 401
    assert client.get(f"/api/v1/jobs/{job}/events", headers=auth(other)).status_code == 404
    r = client.get(f"/api/v1/jobs/events?id={job}", headers=auth(other))
    assert r.status_code == 404 and r.json()["error"] == "not_found"
    # one foreign or unknown id among the caller's own is a 404 too, naming no foreign job
    assert (
        client.get(f"/api/v1/jobs/events?id={job}&id=job_nosuch", headers=auth(key)).status_code
        == 404
    )
    assert client.get("/api/v1/jobs/events", headers=auth(key)).status_code == 422
    wait_job(client, key, job)
    # the plain job route is still the job (the events routes are matched before it)
    assert client.get(f"/api/v1/jobs/{job}", headers=auth(key)).json()["id"] == job
