"""``/api/v1/units/{serial}/identify`` and ``/api/v1/identification-jobs``: the likelihood
identification of a unit serial, started by an engineer, with its progress."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Query, Request

from navhealth.accounts import deps

from . import identify
from .models import Aircraft
from .schemas import IdentificationJobOut

router = APIRouter(prefix="/api/v1", tags=["identification"])


def _out(session: Any, job: Any) -> IdentificationJobOut:
    ac = session.get(Aircraft, job.aircraft_id)
    return IdentificationJobOut.of(job, ac.tail if ac else None)


@router.post("/units/{serial}/identify", status_code=202, response_model=IdentificationJobOut)
def identify_unit(
    serial: str, request: Request, principal: deps.CurrentPrincipal, session: deps.DbSession
) -> Any:
    """Queue a likelihood identification of the unit over its healthy flights (engineers).

    Answers the job already queued or running for the serial when there is one; 404 for a
    serial none of the organisation's flights carries.
    """
    deps.require(principal, "reprocess")
    app = request.app
    job = identify.create_job(
        session,
        org_id=principal.org_id,
        serial=serial,
        trigger="engineer",
        max_attempts=app.state.settings.max_attempts,
        created_by=principal.id,
        # a runner without it (a test's) leaves the job to the sweeper
        dispatch=getattr(app.state.runner, "submit_identification", None),
    )
    return _out(session, job)


@router.get("/units/{serial}/identification-jobs", response_model=list[IdentificationJobOut])
def unit_jobs(serial: str, principal: deps.CurrentPrincipal, session: deps.DbSession) -> Any:
    """The serial's identification jobs, newest first."""
    deps.require(principal, "read")
    identify.serial_aircraft(session, org_id=principal.org_id, serial=serial)  # 404
    jobs = identify.jobs_of(session, org_id=principal.org_id, serial=serial)
    return [_out(session, j) for j in jobs]


@router.get("/identification-jobs", response_model=list[IdentificationJobOut])
def list_jobs(
    principal: deps.CurrentPrincipal,
    session: deps.DbSession,
    limit: int = Query(50, ge=1, le=500),
) -> Any:
    """The organisation's identification jobs with their progress, newest first."""
    deps.require(principal, "read")
    return [
        _out(session, j) for j in identify.jobs_of(session, org_id=principal.org_id, limit=limit)
    ]


@router.get("/identification-jobs/{job_id}", response_model=IdentificationJobOut)
def job_detail(job_id: str, principal: deps.CurrentPrincipal, session: deps.DbSession) -> Any:
    deps.require(principal, "read")
    return _out(session, identify.get_job(session, org_id=principal.org_id, job_id=job_id))
