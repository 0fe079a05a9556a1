"""``/api/v1/calibration-jobs``: the calibrations of tolerances the service queued, with their
progress (read only: they are queued by analyses and adopted models, not by hand)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Query
from sqlalchemy import select

from navhealth.accounts import deps

from . import service
from .models import CalibrationJob
from .schemas import CalibrationJobOut

router = APIRouter(prefix="/api/v1", tags=["calibration"])


@router.get("/calibration-jobs", response_model=list[CalibrationJobOut])
def list_jobs(
    principal: deps.CurrentPrincipal,
    session: deps.DbSession,
    limit: int = Query(50, ge=1, le=500),
) -> Any:
    """The organisation's calibration jobs, newest first."""
    deps.require(principal, "read")
    jobs = session.scalars(
        select(CalibrationJob)
        .where(CalibrationJob.org_id == principal.org_id)
        .order_by(CalibrationJob.created_at.desc(), CalibrationJob.id)
        .limit(limit)
    )
    return [CalibrationJobOut.of(j) for j in jobs]


@router.get("/calibration-jobs/{job_id}", response_model=CalibrationJobOut)
def job_detail(job_id: str, principal: deps.CurrentPrincipal, session: deps.DbSession) -> Any:
    """One calibration job: status, progress (simulated flights done), where its block went."""
    deps.require(principal, "read")
    return CalibrationJobOut.of(service.get_job(session, org_id=principal.org_id, job_id=job_id))
