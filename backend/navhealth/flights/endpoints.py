"""``/api/v1/flights`` (upload, detail, report, series), ``/api/v1/jobs``, advisories."""

from __future__ import annotations

import logging
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Header, Query, Request, Response
from sqlalchemy import select
from starlette.concurrency import run_in_threadpool

from navhealth.accounts import deps
from navhealth.accounts.service import Principal
from navhealth.errors import InvalidInput, NavHealthError, NotFound

from . import service
from .models import Advisory, AdvisoryAction, Flight, FlightSeries
from .rejections import record_rejection
from .schemas import ActionIn, ActionOut, FlightOut, JobOut, UploadOut
from .upload import clean_file_name, receive_upload

log = logging.getLogger(__name__)

router = APIRouter(prefix="/api/v1", tags=["flights"])


def upload_principal(request: Request, session: deps.DbSession) -> Principal:
    request.state.csrf_in_form = True  # a browser may send the token as a form field
    return deps.get_principal(request, session)


@router.post(
    "/flights",
    status_code=202,
    response_model=UploadOut,
    responses={
        200: {"model": UploadOut, "description": "same content uploaded before"},
        409: {},
        413: {},
        415: {},
        422: {},
    },
    openapi_extra={
        "requestBody": {
            "content": {
                "multipart/form-data": {
                    "schema": {
                        "type": "object",
                        "required": ["file"],
                        "properties": {
                            "file": {"type": "string", "format": "binary"},
                            "tail": {"type": "string"},
                            "flight_id": {"type": "string"},
                            "start_utc": {"type": "string"},
                            "model": {"type": "string", "description": "preset or JSON"},
                        },
                    }
                },
                "application/zip": {"schema": {"type": "string", "format": "binary"}},
            }
        }
    },
)
async def upload_flight(
    request: Request,
    response: Response,
    session: deps.DbSession,
    principal: Annotated[Principal, Depends(upload_principal)],
    idempotency_key: str | None = Header(default=None, max_length=200),
    tail: str | None = Query(default=None, description="raw-body uploads only"),
    flight_id: str | None = Query(default=None, description="raw-body uploads only"),
    start_utc: str | None = Query(default=None, description="raw-body uploads only"),
) -> UploadOut:
    """Upload a flight log (multipart ``file`` or a raw ``application/zip`` body).

    A rejection (409, 413, 415, 422) is kept in the organisation's upload history with its
    reasons (:mod:`navhealth.flights.rejections`), as the dashboard's uploads are.
    """
    deps.require(principal, "upload")
    # end the authentication's transaction: on SQLite it holds the write lock, and the body
    # may take minutes to arrive (issue 16 H2); register_upload starts its own
    session.commit()
    app = request.app
    settings = app.state.settings
    metrics = app.state.metrics
    file_name: str | None = None
    try:
        received = await receive_upload(
            request.headers, request.stream(), app.state.store, settings.max_upload_bytes
        )
        upload, fields, file_name = received
        if principal.kind == "user":
            try:
                deps.check_csrf(
                    request,
                    settings,
                    request.headers.get("x-csrf-token") or fields.get("csrf_token"),
                )
            except Exception:
                upload.discard()
                raise
        for key, value in (("tail", tail), ("flight_id", flight_id), ("start_utc", start_utc)):
            if value and key not in fields:
                fields[key] = value
        metrics.upload_bytes.inc(upload.size)
        outcome = await run_in_threadpool(
            service.register_upload,
            session,
            org_id=principal.org_id,
            store=app.state.store,
            upload=upload,
            fields=fields,
            idempotency_key=idempotency_key,
            uploaded_by=principal.id,
            max_attempts=settings.max_attempts,
            dispatch=app.state.dispatch,
            inspect=app.state.inspector.inspect,
            max_upload_bytes=settings.max_upload_bytes,
            file_name=file_name,
        )
    except NavHealthError as exc:
        metrics.uploads.labels("rejected").inc()
        remember_rejection(request, principal, exc, file_name=file_name, via="api")
        raise
    except Exception:
        metrics.uploads.labels("rejected").inc()
        raise
    metrics.uploads.labels("created" if outcome.created else "duplicate").inc()
    if not outcome.created:
        response.status_code = 200
    return UploadOut(flight=outcome.flight.id, job=outcome.job.id, duplicate=not outcome.created)


def remember_rejection(
    request: Request, principal: Principal, exc: NavHealthError, *, file_name: str | None, via: str
) -> None:
    """Keep a rejected upload in the organisation's history (never fails the response)."""
    size = request.headers.get("content-length")
    try:
        record_rejection(
            request.app.state.settings.data_dir,
            org_id=principal.org_id,
            by=principal.name,
            file_name=file_name or clean_file_name(request.headers.get("x-file-name")),
            size=int(size) if size and size.isdigit() else None,
            status=exc.status,
            detail=exc.detail,
            problems=exc.extra.get("problems") or [],
            reason=exc.extra.get("reason"),
            via=via,
        )
    except OSError:  # a full or read-only disk loses a history line, not the 4xx answer
        log.warning("upload rejection of %s not recorded", principal.org_id, exc_info=True)


@router.get("/flights/{flight_id}", response_model=FlightOut)
def flight_detail(flight_id: str, principal: deps.CurrentPrincipal, session: deps.DbSession):
    deps.require(principal, "read")
    f = service.get_flight(session, org_id=principal.org_id, flight_id=flight_id)
    return FlightOut.of(f, service.latest_job(session, flight_id=f.id))


@router.get("/flights/{flight_id}/report")
def flight_report(
    flight_id: str, principal: deps.CurrentPrincipal, session: deps.DbSession
) -> dict[str, Any]:
    """The ``navhealth.report/1`` document of the flight's latest analysis."""
    deps.require(principal, "read")
    return service.get_report(session, org_id=principal.org_id, flight_id=flight_id)


@router.get("/flights/{flight_id}/series")
def flight_series(
    flight_id: str, principal: deps.CurrentPrincipal, session: deps.DbSession
) -> dict[str, Any]:
    """Figure time series (1 s buckets; see ``navhealth.flights.series``) as column lists."""
    from .series import decode

    deps.require(principal, "read")
    f = service.get_flight(session, org_id=principal.org_id, flight_id=flight_id)
    row = session.get(FlightSeries, f.id)
    if row is None:
        raise NotFound(f"flight {flight_id!r} has no series yet")
    cols = decode(row.data, row.columns, row.n_rows)
    return {
        "flight": f.id,
        "encoding": row.encoding,
        "columns": {k: [None if v != v else float(v) for v in a.tolist()] for k, a in cols.items()},
    }


@router.get("/jobs/{job_id}", response_model=JobOut)
def job_status(job_id: str, principal: deps.CurrentPrincipal, session: deps.DbSession):
    deps.require(principal, "read")
    return JobOut.of(service.get_job(session, org_id=principal.org_id, job_id=job_id))


@router.post("/advisories/{advisory_id}/actions", status_code=201, response_model=ActionOut)
def advisory_action(
    advisory_id: str, body: ActionIn, principal: deps.CurrentPrincipal, session: deps.DbSession
) -> ActionOut:
    """An engineer acknowledges an advisory or records a maintenance action on it."""
    deps.require(principal, "acknowledge")
    if body.kind not in ("acknowledge", "maintenance"):
        raise InvalidInput("kind must be 'acknowledge' or 'maintenance'")
    adv = session.get(Advisory, advisory_id)
    flight = session.get(Flight, adv.flight_id) if adv else None
    if adv is None or flight is None or flight.org_id != principal.org_id:
        raise NotFound(f"no advisory {advisory_id!r}")
    act = AdvisoryAction(
        advisory_id=adv.id,
        user_id=principal.id if principal.kind == "user" else None,
        kind=body.kind,
        note=body.note,
    )
    session.add(act)
    session.flush()
    return ActionOut.of(act)


@router.get("/flights/{flight_id}/actions", response_model=list[ActionOut], responses={404: {}})
def flight_actions(
    flight_id: str, principal: deps.CurrentPrincipal, session: deps.DbSession
) -> list[ActionOut]:
    """Every action recorded on the flight's advisories, oldest first, kept across re-analyses."""
    deps.require(principal, "read")
    f = service.get_flight(session, org_id=principal.org_id, flight_id=flight_id)
    rows = session.scalars(
        select(AdvisoryAction)
        .where(AdvisoryAction.flight_id == f.id)
        .order_by(AdvisoryAction.created_at, AdvisoryAction.id)
    )
    return [ActionOut.of(a) for a in rows]
