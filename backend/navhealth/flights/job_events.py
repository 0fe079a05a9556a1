"""Server-sent events of analysis jobs: ``GET /api/v1/jobs/{id}/events`` and, for a page
watching several uploads on one connection, ``GET /api/v1/jobs/events?id=…&id=…``.

The job row stays the truth (the worker writes ``status``, ``stage`` and ``progress`` to it,
whichever runner it is); the stream reads the rows every :data:`POLL_S` in its own short
read transactions (no session is held while it waits) and sends an ``event: job`` with the
job's ``GET /api/v1/jobs/{id}`` body each time a job changes, then ``event: end`` once every
job is ``succeeded`` or ``failed``. A stream ends after :data:`MAX_STREAM_S` even so; an
``EventSource`` reconnects by itself (``retry``) and gets the current state first.

One stream per page, not per job: a browser opens at most six HTTP/1.1 connections to one
server, and a page with ten uploads would otherwise stall its own uploads behind its streams.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import AsyncIterator, Sequence
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import StreamingResponse
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from navhealth.accounts import deps
from navhealth.errors import InvalidInput, NotFound

from .models import Job
from .schemas import JobOut

router = APIRouter(prefix="/api/v1", tags=["flights"])

#: seconds between reads of the job rows (the worker writes progress at most every 0.5 s)
POLL_S = 0.5
#: seconds between comment lines while nothing changes (proxies close idle connections)
KEEPALIVE_S = 15.0
#: seconds after which a stream ends even with jobs pending (the client reconnects)
MAX_STREAM_S = 600.0
#: client's reconnection delay [ms], sent as the stream's ``retry`` field
RETRY_MS = 2000
#: jobs one stream may watch
MAX_JOBS = 100
FINAL = frozenset({"succeeded", "failed"})
SSE_HEADERS = {"Cache-Control": "no-cache", "X-Accel-Buffering": "no"}
RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "`text/event-stream`: `event: job` (data: the job as `GET /jobs/{id}`) "
        "at each change, then `event: end` when every job has finished",
        "content": {"text/event-stream": {"schema": {"type": "string"}}},
    },
    404: {},
}


def _read(sessions: sessionmaker[Session], org_id: str, ids: Sequence[str]) -> dict[str, Any]:
    with sessions() as s:
        jobs = s.scalars(select(Job).where(Job.id.in_(ids), Job.org_id == org_id)).all()
        return {j.id: JobOut.of(j).model_dump() for j in jobs}


def _event(name: str, data: Any) -> str:
    return f"event: {name}\ndata: {json.dumps(data, separators=(',', ':'))}\n\n"


async def job_events(
    sessions: sessionmaker[Session],
    *,
    org_id: str,
    ids: Sequence[str],
    poll_s: float = POLL_S,
    max_s: float = MAX_STREAM_S,
) -> AsyncIterator[str]:
    """The event stream of the jobs ``ids`` of ``org_id`` (already checked to exist).

    Yields SSE text: the ``retry`` field, an ``event: job`` per job at once and at each change,
    ``: keep-alive`` comments while nothing changes, and ``event: end`` once every job has
    finished (or one of them is gone: its flight was deleted).
    """
    yield f"retry: {RETRY_MS}\n\n"
    last: dict[str, Any] = {}
    t0 = quiet = time.monotonic()
    while True:
        rows = await run_in_threadpool(_read, sessions, org_id, ids)
        for job_id in ids:
            row = rows.get(job_id)
            if row is not None and row != last.get(job_id):
                last[job_id] = row
                quiet = time.monotonic()
                yield _event("job", row)
        if len(rows) < len(ids) or all(r["status"] in FINAL for r in rows.values()):
            yield _event("end", {"jobs": sorted(rows)})
            return
        now = time.monotonic()
        if now - t0 >= max_s:
            return
        if now - quiet >= KEEPALIVE_S:
            quiet = now
            yield ": keep-alive\n\n"
        await asyncio.sleep(poll_s)


def _stream(request: Request, org_id: str, ids: Sequence[str]) -> StreamingResponse:
    return StreamingResponse(
        job_events(request.app.state.read_sessions, org_id=org_id, ids=ids),
        media_type="text/event-stream",
        headers=SSE_HEADERS,
    )


def _check(session: Session, org_id: str, ids: Sequence[str]) -> None:
    """404 unless every id is a job of ``org_id`` (another organisation's job is not found)."""
    found = set(session.scalars(select(Job.id).where(Job.id.in_(ids), Job.org_id == org_id)))
    missing = [i for i in ids if i not in found]
    if missing:
        raise NotFound(f"no job {missing[0]!r}")


# declared before ``GET /jobs/{job_id}`` (the app includes this router first): "events" is
# never a job id (ids start with "job_"), but the routes match in order
@router.get("/jobs/events", responses=RESPONSES, response_class=StreamingResponse)
def jobs_events(
    request: Request,
    principal: deps.CurrentPrincipal,
    session: deps.DbSession,
    id: Annotated[list[str], Query(description="job ids (repeat the parameter)")],  # noqa: A002
) -> StreamingResponse:
    """Progress of several jobs as one server-sent event stream (each event names its job)."""
    deps.require(principal, "read")
    ids = list(dict.fromkeys(id))  # in order, once each
    if not ids or len(ids) > MAX_JOBS:
        raise InvalidInput(f"give 1 to {MAX_JOBS} job ids as ?id=…&id=…")
    _check(session, principal.org_id, ids)
    return _stream(request, principal.org_id, ids)


@router.get("/jobs/{job_id}/events", responses=RESPONSES, response_class=StreamingResponse)
def job_events_one(
    job_id: str, request: Request, principal: deps.CurrentPrincipal, session: deps.DbSession
) -> StreamingResponse:
    """Progress of one job as server-sent events until it has finished."""
    deps.require(principal, "read")
    _check(session, principal.org_id, [job_id])
    return _stream(request, principal.org_id, [job_id])
