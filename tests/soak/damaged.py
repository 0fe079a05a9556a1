"""Section 1 of ``make soak``: the damaged-log corpus through the reader and the API.

Reader: ``read_any`` in this process with the upload limits of the API
(``limits.for_upload``): each case ends in a log or a ``FlightLogError``; anything else is
an unhandled exception. API: every case uploaded to a real ``navhealth serve`` per backend;
counted: 5xx, transport errors (a connection closed without an answer), tracebacks in the
server's output, the API process's peak RSS above idle per case (``VmHWM`` reset before
each case), and half-stored uploads (rows and raw files against the confirmed uploads).
"""

from __future__ import annotations

import os
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import httpx
from tests.api.helpers import make_org, new_database, table_counts
from tests.soak.corpus import Case
from tests.soak.server import Server, reset_peak, rss_kib

OK_STATUSES = {200, 202, 400, 409, 413, 415, 422}


def run_reader(cases: list[Case], max_upload_bytes: int, progress) -> dict[str, Any]:
    from navhealth.flightlog import FlightLogError, read_any
    from navhealth.flightlog.limits import for_upload

    limits = for_upload(max_upload_bytes)
    outcomes: Counter[str] = Counter()
    unhandled: list[str] = []
    peaks: list[tuple[int, str]] = []
    slowest = (0.0, "")
    tmp = Path(tempfile.mkdtemp(prefix="soak-reader-"))
    t0 = time.monotonic()
    for n, c in enumerate(cases, 1):
        path = tmp / c.name
        path.write_bytes(c.data)
        kw = {k: v for k, v in c.fields.items() if k in ("tail", "flight_id", "start_utc")}
        pid = os.getpid()
        reset_peak(pid)
        before = rss_kib(pid)
        t = time.monotonic()
        try:
            read_any(path, limits=limits, **kw)
            outcomes["read"] += 1
        except FlightLogError:
            outcomes["FlightLogError"] += 1
        except Exception as exc:  # noqa: BLE001 - exactly what is counted
            outcomes["unhandled"] += 1
            unhandled.append(f"{c.key}: {type(exc).__name__}: {str(exc)[:80]}")
        dt = time.monotonic() - t
        slowest = max(slowest, (dt, c.key))
        peaks.append(((rss_kib(pid, "VmHWM") - before) // 1024, c.key))
        path.unlink()
        if n % 25 == 0:
            progress(f"reader {n}/{len(cases)} ({time.monotonic() - t0:.0f} s)")
    return {
        "outcomes": dict(outcomes),
        "unhandled": unhandled,
        "peak_mib": max(peaks),
        "top_peaks": sorted(peaks, reverse=True)[:5],
        "slowest": slowest,
        "seconds": time.monotonic() - t0,
    }


def _upload(client: httpx.Client, key: str, c: Case) -> tuple[int | str, dict]:
    files = {"file": (c.name, c.data, "application/octet-stream")}
    try:
        r = client.post(
            "/api/v1/flights",
            files=files,
            data=c.fields,
            headers={"Authorization": f"Bearer {key}"},
        )
    except httpx.HTTPError as exc:
        return f"transport {type(exc).__name__}", {}
    try:
        body = r.json()
    except ValueError:
        body = {}
    return r.status_code, body


def run_api(
    kind: str, cases: list[Case], max_upload_mb: float, workdir: Path, progress
) -> dict[str, Any]:
    tmp = Path(tempfile.mkdtemp(prefix=f"soak-api-{kind}-", dir=workdir))
    url, drop = new_database(kind, tmp)
    _, key = make_org(url)
    server = Server(url, tmp / "data", tmp / "server.log", max_upload_mb=max_upload_mb)
    t0 = time.monotonic()
    try:
        start_s = server.start()
        statuses: Counter[str] = Counter()
        bad: list[str] = []
        expected_miss: list[str] = []
        confirmed: set[str] = set()
        peaks: list[tuple[int, str]] = []
        by_kind: dict[str, Counter[str]] = {}
        per_case: dict[str, str] = {}
        with httpx.Client(base_url=server.base, timeout=300) as client:
            # warm-up: one intact and one damaged upload load the readers' imports, so
            # "idle" is the serving process with its code loaded, not a fresh interpreter
            for c in (cases[0], cases[1]):
                _upload(client, key, c)
            time.sleep(2)
            idle = rss_kib(server.pid)
            for n, c in enumerate(cases, 1):
                reset_peak(server.pid)
                status, body = _upload(client, key, c)
                hwm = rss_kib(server.pid, "VmHWM")
                peaks.append(((hwm - idle) // 1024, c.key))
                statuses[str(status)] += 1
                per_case[c.key] = (
                    f"{status} {str(body.get('problems') or body.get('detail') or '')[:100]}"
                )
                by_kind.setdefault(c.kind, Counter())[str(status)] += 1
                if status not in OK_STATUSES:
                    bad.append(f"{c.key}: {status} {str(body)[:100]}")
                elif status in (200, 202):
                    confirmed.add(body["flight"])
                if c.expect and str(status) != c.expect:
                    expected_miss.append(f"{c.key}: {status}, expected {c.expect}")
                if n % 25 == 0:
                    progress(f"API {kind} {n}/{len(cases)} ({time.monotonic() - t0:.0f} s)")
            # every confirmed upload readable, and nothing else stored
            unreadable = [
                f
                for f in confirmed
                if client.get(
                    f"/api/v1/flights/{f}", headers={"Authorization": f"Bearer {key}"}
                ).status_code
                != 200
            ]
        end_rss = rss_kib(server.pid)
    finally:
        server.stop()
    tracebacks = server.tracebacks()
    counts = table_counts(url)
    data = tmp / "data"
    raw = [p for p in (data / "raw").rglob("*") if p.is_file()] if (data / "raw").exists() else []
    parts = list((data / "tmp").glob("*")) if (data / "tmp").exists() else []
    drop()
    half = {
        "flights rows": counts.get("flights", 0) - len(confirmed),
        "jobs rows": counts.get("jobs", 0) - len(confirmed),
        "raw files": len(raw) - len(confirmed),
        "temp files": len(parts),
        "confirmed unreadable": len(unreadable),
    }
    return {
        "kind": kind,
        "statuses": dict(sorted(statuses.items())),
        "by_kind": {k: dict(sorted(v.items())) for k, v in sorted(by_kind.items())},
        "bad": bad,
        "expected_miss": expected_miss,
        "confirmed": len(confirmed),
        "half_stored": half,
        "tracebacks": tracebacks,
        "idle_mib": idle / 1024,
        "end_mib": end_rss / 1024,
        "peak_mib": max(peaks),
        "top_peaks": sorted(peaks, reverse=True)[:5],
        "start_s": start_s,
        "seconds": time.monotonic() - t0,
        "cases": per_case,
    }
