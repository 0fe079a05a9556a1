"""Jobs for the runner tests, run in pool processes in place of the analysis.

The flight's ``flight_id`` says what its job does: ``slow-*`` succeeds after ``SLOW_S``
(storing nothing), ``quick-*`` after 0.2 s, ``hang-*`` never returns, ``kill-*`` SIGKILLs its
own process, ``raise-*`` raises. Claim, heartbeat, attempts and the job's final state are the
service's own code (:func:`navhealth.flights.tasks.run_job`); only the analysis and the result
rows are stubbed.
"""

from __future__ import annotations

import os
import signal
import time
from typing import Any

SLOW_S = 2.0


def _behave(ctx: Any, job_id: str, token: str) -> dict[str, Any]:
    from navhealth.flights.models import Flight, Job

    with ctx.sessions() as s:
        name = s.get_one(Flight, s.get_one(Job, job_id).flight_id).flight_id
    if name.startswith("hang-"):
        while True:
            time.sleep(60)
    if name.startswith("kill-"):
        os.kill(os.getpid(), signal.SIGKILL)
    if name.startswith("raise-"):
        raise RuntimeError("poison")
    seconds = 0.2 if name.startswith("quick-") else SLOW_S
    time.sleep(seconds)
    return {"doc": {"summary": {}}, "series": None, "source": "test", "version_id": None,
            "model": None, "seconds": seconds}  # fmt: skip


def patch() -> None:
    """Replace the analysis by ``_behave`` and the result rows by nothing, in this process."""
    from navhealth.flights import service, tasks

    tasks._analyze = _behave
    service.store_results = lambda *a, **k: None


def run(job_id: str) -> str:
    """The pool's job function: :func:`run_job` with the analysis replaced by ``_behave``."""
    from navhealth.flights import tasks

    patch()
    return tasks.run_job(job_id)


#: ``navhealth worker`` (Celery) whose prefork children inherit :func:`patch`
CELERY_WORKER = (
    "from tests.reliability import pool_jobs; pool_jobs.patch(); "
    "from navhealth.cli import main; main(['worker', '--concurrency', '1'])"
)


def ident_step(job_id: str) -> Any:
    """An identification step that always needs one per-flight task: the service's own
    :func:`navhealth.fleet.identify_tasks.run_step` (claim, attempts, planning), with the
    identification replaced by a request for a curve."""
    from navhealth.fleet import identify, identify_tasks
    from navhealth.identification import unit_model

    def needs_a_curve(*_a: Any, **_k: Any) -> Any:
        raise identify.CurvesMissing([{"flight": "stub", "request": "grid"}], "first pass")

    unit_model.identify_unit_model = needs_a_curve
    return identify_tasks.run_step(job_id)


def ident_hang(job_id: str, spec: dict[str, Any]) -> str:
    """A per-flight identification task that never returns."""
    while True:
        time.sleep(60)
