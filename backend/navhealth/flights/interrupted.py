"""Analysis jobs interrupted by their server, not by their own crash (issue 16 M5).

A job claimed by a local pool process carries ``@local-<runner id>`` in its worker token. When
that server stops (SIGTERM: its pool is shut down) or dies (SIGKILL, power: its pool processes
die with it), the jobs it was running did nothing wrong: they go back to ``queued`` and the
attempt their claim counted is given back.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from navhealth.db import utcnow

from .models import Flight, Job

log = logging.getLogger(__name__)

LOCAL_TAG = "@local-"


def runner_of(token: str | None) -> tuple[str, str] | None:
    """``(host, runner id)`` of a local pool's worker token, None for any other token."""
    if not token or LOCAL_TAG not in token:
        return None
    head, runner_id = token.rsplit(LOCAL_TAG, 1)
    return head.split(":", 1)[0], runner_id


def release_interrupted(
    sessions: sessionmaker[Session],
    reason: str,
    interrupted: Callable[[str, str], bool],
    *,
    job_ids: Iterable[str] | None = None,
) -> list[str]:
    """Queue again, uncounted, the running jobs of local runners ``interrupted(host, id)`` names.

    Parameters
    ----------
    sessions
        Units of work on the service database.
    reason
        Why the runner stopped, for the job's ``error`` (e.g. ``server restart``).
    interrupted
        Whether the runner ``(host, runner id)`` of a job's token is gone.
    job_ids
        Only these jobs (default: every running job).

    Returns
    -------
    list of str
        The ids queued again; the caller sends them.
    """
    released: list[str] = []
    with sessions.begin() as s:
        q = select(Job).where(Job.status == "running", Job.worker.like(f"%{LOCAL_TAG}%"))
        if job_ids is not None:
            ids = list(job_ids)
            if not ids:
                return []
            q = q.where(Job.id.in_(ids))
        for job in s.scalars(q.with_for_update()):
            owner = runner_of(job.worker)
            if owner is None or not interrupted(*owner):
                continue
            flight = s.get_one(Flight, job.flight_id)
            job.attempts = max(0, job.attempts - 1)
            job.status, job.worker, flight.status = "queued", None, "queued"
            job.error = f"interrupted by a {reason} (attempt not counted)"
            job.dispatched_at = utcnow()
            released.append(job.id)
    if released:
        log.info("%d job(s) interrupted by a %s queued again", len(released), reason)
    return released
