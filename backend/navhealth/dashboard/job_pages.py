"""Dashboard upload page (files, history, job polling) and the jobs page (retry)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, RedirectResponse, Response
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import FormData

from navhealth.accounts import deps
from navhealth.errors import NavHealthError, NotFound
from navhealth.flights import service as flights_service
from navhealth.flights.models import JOB_STATES

from .actions import retry_job
from .flight_queries import jobs_rows
from .i18n import word
from .upload_history import upload_history
from .web import check_form, current_page, error_page, render, secure, to_login

router = APIRouter(include_in_schema=False)

#: the stages a job reports (the worker's, then the cycle's progress stages)
STAGES = ("starting", "forward", "smoothing", "diagnosis", "identification", "done")


# --- upload ------------------------------------------------------------------------------------


@router.get("/upload")
def upload_page(request: Request, session: deps.DbSession) -> Response:
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    history = upload_history(
        session, org_id=page.user.org_id, data_dir=request.app.state.settings.data_dir
    )
    words = {
        f"{p}{v}": word(page.lang, p, v)
        for p, values in (("status_", JOB_STATES), ("stage_", STAGES))
        for v in values
    }
    return render(request, "upload.html", page, history=history, upload_words=words)


@router.post("/upload/file")
async def upload_file(request: Request, session: deps.DbSession) -> Response:
    """One file from the upload page (one request per file, so one bad file sinks only
    itself): the upload API's path, and its rejections in the upload history alike."""
    from navhealth.flights.endpoints import remember_rejection
    from navhealth.flights.upload import receive_upload

    # Every database call runs off the event loop: on SQLite a write transaction waits for the
    # lock (busy_timeout, 30 s), and a wait on the loop stalls the very request that holds the
    # lock, so several files at once answered 503 after 30 s (issue 17).
    page = await run_in_threadpool(current_page, request, session)
    if page is None:
        return secure(JSONResponse({"error": "unauthorized"}, status_code=401))
    app = request.app
    settings = app.state.settings
    file_name = None
    try:
        deps.check_csrf(request, settings, request.headers.get("x-csrf-token"))
        deps.require(page.principal, "upload")
        # no transaction (SQLite: the write lock) held while the body streams
        await run_in_threadpool(session.commit)
        upload, fields, file_name = await receive_upload(
            request.headers, request.stream(), app.state.store, settings.max_upload_bytes
        )
        app.state.metrics.upload_bytes.inc(upload.size)
        outcome = await run_in_threadpool(
            flights_service.register_upload,
            session,
            org_id=page.user.org_id,
            store=app.state.store,
            upload=upload,
            fields=fields,
            idempotency_key=None,
            uploaded_by=page.user.id,
            max_attempts=settings.max_attempts,
            dispatch=app.state.dispatch,
            inspect=app.state.inspector.inspect,
            max_upload_bytes=settings.max_upload_bytes,
            file_name=file_name,
        )
    except NavHealthError as exc:
        await run_in_threadpool(session.rollback)
        app.state.metrics.uploads.labels("rejected").inc()
        remember_rejection(request, page.principal, exc, file_name=file_name, via="page")
        return secure(JSONResponse(exc.body(), status_code=exc.status))
    app.state.metrics.uploads.labels("created" if outcome.created else "duplicate").inc()
    return secure(
        JSONResponse(
            {
                "flight": outcome.flight.id,
                "job": outcome.job.id,
                "duplicate": not outcome.created,
                "tail": outcome.flight.tail,
                "flight_id": outcome.flight.flight_id,
                "file_name": outcome.flight.file_name or file_name,
            },
            status_code=202 if outcome.created else 200,
        )
    )


@router.get("/jobs/{job_id}/status")
def job_status(job_id: str, request: Request, session: deps.DbSession) -> Response:
    """A job's state for the upload page's polling (session only)."""
    page = current_page(request, session)
    if page is None:
        return secure(JSONResponse({"error": "unauthorized"}, status_code=401))
    try:
        job = flights_service.get_job(session, org_id=page.user.org_id, job_id=job_id)
    except NotFound as exc:
        return secure(JSONResponse(exc.body(), status_code=404))
    return secure(
        JSONResponse(
            {
                "id": job.id,
                "flight": job.flight_id,
                "status": job.status,
                "progress": job.progress or 0.0,
                "stage": job.stage,
                "error": job.error,
            }
        )
    )


# --- jobs --------------------------------------------------------------------------------------


@router.get("/jobs")
def jobs_page(request: Request, session: deps.DbSession, status: str | None = None) -> Response:
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    from navhealth.calibrations import service as calibrations
    from navhealth.fleet import identify

    rows = jobs_rows(session, org_id=page.user.org_id)
    ident_rows = identify.job_rows(session, org_id=page.user.org_id)  # per unit serial
    cal_rows = calibrations.job_rows(  # per model and profile
        session, org_id=page.user.org_id, settings=request.app.state.settings
    )
    counts: dict[str, int] = {}
    for r in rows + ident_rows + cal_rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    if status:
        rows = [r for r in rows if r["status"] == status]
        ident_rows = [r for r in ident_rows if r["status"] == status]
        cal_rows = [r for r in cal_rows if r["status"] == status]
    return render(
        request, "jobs.html", page, rows=rows, ident_rows=ident_rows, cal_rows=cal_rows,
        counts=counts, status=status,
    )  # fmt: skip


@router.post("/jobs/{job_id}/retry")
async def job_retry(job_id: str, request: Request, session: deps.DbSession) -> Response:
    # the form is read on the event loop, every database call off it: on SQLite a write
    # waits for the lock (busy_timeout), and a wait on the loop stalls the very request
    # that holds the lock (the upload page's 503s, issue 17)
    form = await request.form()
    return await run_in_threadpool(_job_retry, job_id, request, session, form)


def _job_retry(job_id: str, request: Request, session: Session, form: FormData) -> Response:
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    try:
        check_form(request, page, form, "admin")
        if job_id.startswith("calj_"):  # a calibration job (navhealth.calibrations)
            from navhealth.calibrations import service as calibrations

            calibrations.retry(
                session,
                org_id=page.user.org_id,
                job_id=job_id,
                settings=request.app.state.settings,
                dispatch=getattr(request.app.state.runner, "submit_calibration", None),
            )
        else:
            retry_job(
                session,
                org_id=page.user.org_id,
                job_id=job_id,
                max_attempts=request.app.state.settings.max_attempts,
                dispatch=request.app.state.dispatch,
            )
    except NavHealthError as exc:
        session.rollback()
        return error_page(request, page, exc.status, exc.detail)
    return secure(RedirectResponse("/jobs", status_code=303))
