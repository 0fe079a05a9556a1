"""The identification job's two tasks, run by either runner (local pool or Celery).

``run_step(job_id)`` replays the unit's identification from the stored curves
(:mod:`navhealth.fleet.identify`). It either finishes the job (pooled results, a new model
version when a tau is adopted) or returns the per-flight tasks of the next pass; the runner
runs them (``run_curve(job_id, spec)``, one flight each: a local pool's processes, a Celery
chord) and then the step again. Both are idempotent: a curve already stored is not computed
again, and only the step that moves the job from ``running`` to ``succeeded`` stores a model.
"""

from __future__ import annotations

import logging
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import timedelta
from typing import Any

from sqlalchemy import or_, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

import navhealth
from navhealth.config import Settings
from navhealth.db import utcnow
from navhealth.flights.models import Flight
from navhealth.flights.tasks import WorkerContext, context

from . import identify, model_advisory, service
from .models import IdentificationJob

log = logging.getLogger(__name__)

#: the adoption rule's threshold, as ``navhealth identify``'s default ``--k-sd``
K_SD = 2.0


@dataclass
class StepOutcome:
    """``succeeded``, ``failed``, ``skipped`` or ``fanout`` (with the tasks to run)."""

    kind: str
    specs: list[dict[str, Any]] = field(default_factory=list)


def _touch(ctx: WorkerContext, job_id: str, **values: Any) -> None:
    with ctx.sessions.begin() as s:
        s.execute(
            update(IdentificationJob)
            .where(IdentificationJob.id == job_id, IdentificationJob.status == "running")
            .values(heartbeat_at=utcnow(), **values)
        )


def _fail(ctx: WorkerContext, job_id: str, reason: str) -> None:
    with ctx.sessions.begin() as s:
        s.execute(
            update(IdentificationJob)
            .where(IdentificationJob.id == job_id, IdentificationJob.status.in_(identify.ACTIVE))
            .values(status="failed", error=reason[:4000], finished_at=utcnow(), stage="failed")
        )


def run_step(job_id: str, ctx: WorkerContext | None = None) -> StepOutcome:
    """One step of identification job ``job_id`` (see the module docstring)."""
    from navhealth import ALGORITHM_VERSION, __version__
    from navhealth.identification import TauLikelihood
    from navhealth.identification.unit_model import identify_unit_model

    ctx = ctx or context()
    now = utcnow()
    with ctx.sessions.begin() as s:
        job = s.get(IdentificationJob, job_id)
        if job is None or job.status not in identify.ACTIVE:
            return StepOutcome("skipped")
        if job.status == "queued":
            if job.attempts >= job.max_attempts:
                job.status, job.finished_at = "failed", now
                job.error = f"{job.error or 'worker lost'} (after {job.attempts} attempts)"
                return StepOutcome("failed")
            job.status, job.attempts, job.started_at = "running", job.attempts + 1, now
        job.heartbeat_at = now
        unit = identify.unit_flights(s, org_id=job.org_id, serial=job.unit_serial)
        stored = identify.stored_curves(s, flight_ids=[f.id for f in unit.healthy])
        s.expunge_all()
    prior = unit.prior

    def lookup(model: Any, extra: Any, label: str) -> list[dict[str, TauLikelihood]]:
        h, key = identify.filter_model_hash(model), identify.request_key(extra)
        out, need = [], []
        for f in unit.healthy:
            c = stored.get((f.id, h, key))
            if c is None:
                need.append(identify.curve_spec(f, model, extra))
            else:
                out.append({sn: TauLikelihood.from_json(d) for sn, d in c.items()})
        if need:
            raise identify.CurvesMissing(need, label)
        return out

    def refilter(taus: dict[str, float], extra: Any) -> list[dict[str, TauLikelihood]]:
        changed = [f"{sn} {t:.4g} s" for sn, t in taus.items() if t != prior.axis(sn).tau_s]
        label = "refinement" if extra is not None else "grid"
        return lookup(prior.with_taus(taus), extra, label + (f" ({', '.join(changed)})"
                                                              if changed else ""))  # fmt: skip

    try:
        result = identify_unit_model(
            prior,
            lookup(prior, None, "first pass"),
            refilter,
            flights=[f.flight_id for f in unit.healthy],
            excluded=[f.flight_id for f in unit.excluded],
            versions={"navhealth": __version__, "algorithm": ALGORITHM_VERSION},
            k_sd=K_SD,
        )
    except identify.CurvesMissing as missing:
        _plan(ctx, job_id, missing)
        return StepOutcome("fanout", missing.specs)
    except ValueError as exc:
        _fail(ctx, job_id, f"identification failed: {exc}")
        return StepOutcome("failed")
    return StepOutcome("succeeded" if _finish(ctx, job_id, result, prior, unit) else "skipped")


def _plan(ctx: WorkerContext, job_id: str, missing: identify.CurvesMissing) -> None:
    with ctx.sessions.begin() as s:
        job = s.get(IdentificationJob, job_id)
        if job is None:
            return
        job.passes += 1
        job.tasks_total += len(missing.specs)
        job.stage = f"pass {job.passes}: {missing.label}"[:64]
        job.progress = job.tasks_done / job.tasks_total if job.tasks_total else 0.0
        job.heartbeat_at = utcnow()


def _finish(
    ctx: WorkerContext, job_id: str, result: Any, prior: Any, unit: identify.UnitFlights
) -> bool:
    with ctx.sessions.begin() as s:
        res = s.execute(
            update(IdentificationJob)
            .where(IdentificationJob.id == job_id, IdentificationJob.status == "running")
            .values(status="succeeded", stage="done", progress=1.0, finished_at=utcnow())
        )
        if res.rowcount != 1:
            return False
        job = s.get_one(IdentificationJob, job_id)
        identify.store_pooled(
            s, job=job, model=result.model, flight_ids=[f.id for f in unit.healthy]
        )
        changed = {sn: result.model.axis(sn).tau_s for sn in result.model.identified or {}
                   if result.model.axis(sn).tau_s != prior.axis(sn).tau_s}  # fmt: skip
        current = service.current_model_version(s, aircraft_id=job.aircraft_id)
        same = current is not None and identify.filter_model_hash(
            service.parse_model(current.model)
        ) == identify.filter_model_hash(result.model)
        version = None
        # the tuning rule adopted a tau the aircraft does not use yet: its next flights use it
        if changed and not same:
            aircraft = s.get_one(service.Aircraft, job.aircraft_id)
            version = service.add_model_version(
                s,
                aircraft=aircraft,
                model=result.model.to_dict(),
                source="tuned",
                provenance={
                    "unit_serial": job.unit_serial,
                    "method": "likelihood",
                    "identification_job": job.id,
                    "flights": [f.id for f in unit.healthy],
                    "adopted": list(result.adopted),
                    "code_version": navhealth.__version__,
                    "algorithm": navhealth.ALGORITHM_VERSION,
                },
                decisions=service.jsonable_decisions(
                    {sn: (result.model.identified or {}).get(sn) for sn in changed}
                ),
            )
        reprocessing: dict[str, Any] | None = None
        if version is not None and unit.healthy:  # announced in the advisory lifecycle (15.5)
            model_advisory.add_model_updated(
                s, flight=unit.healthy[-1], unit_serial=job.unit_serial,
                version=version.version, changed=sorted(changed), prior=prior,
                adopted=result.model, n_flights=len(unit.healthy),
            )  # fmt: skip
        if version is not None:  # its tolerances, for the profiles the unit flies (issue 15.3)
            from navhealth.calibrations import service as calibrations

            cal_jobs: list[Any] = []
            try:  # never at the cost of the adoption: the next flights queue them too
                with s.begin_nested():
                    cal_jobs = calibrations.after_adoption(
                        s, org_id=job.org_id, serial=job.unit_serial, aircraft_id=job.aircraft_id,
                        model=result.model, model_version_id=version.id, settings=ctx.settings,
                    )  # fmt: skip
            except Exception:
                log.exception("queueing the calibrations of job %s's model failed", job.id)
            reprocessing = _reprocess(ctx, s, job, version.id, cal_jobs)
        job.model_version_id = version.id if version else None
        job.result = {
            "adopted": sorted(changed),
            "adoption_order": list(result.adopted),
            "taus_s": {sn: float(result.model.axis(sn).tau_s) for sn in identify.SENSORS},
            "prior_taus_s": {sn: float(prior.axis(sn).tau_s) for sn in identify.SENSORS},
            # the curves pooled are stored under it (tau_curve_sets.model_hash): the unit page
            "prior_model_hash": identify.filter_model_hash(prior),
            "flights": [f.id for f in unit.healthy],
            "excluded": [f.id for f in unit.excluded],
            "model_version": version.version if version else None,
            "reprocessing": reprocessing,
        }
        job.n_flights = len(unit.healthy)
    return True


def _reprocess(
    ctx: WorkerContext, s: Session, job: IdentificationJob, version_id: str, cal_jobs: list[Any]
) -> dict[str, Any] | None:
    """Re-analyse the unit's stored flights under the adopted version (issue 15.4): now, or,
    while the version's own calibrations are running, once the first of them has succeeded
    (:func:`navhealth.calibrations.tasks` re-analyses then), so no flight is analysed twice
    for one adoption when one profile is flown."""
    if not ctx.settings.reprocess_on_adoption:
        return None
    pending = [c.id for c in cal_jobs if c.status in ("queued", "running")]
    if pending and all(c.model_version_id == version_id for c in cal_jobs if c.id in pending):
        return {"after_calibration": pending, "flights": []}
    from navhealth.flights.reanalysis import reanalyse_unit

    try:
        with s.begin_nested():
            flights = reanalyse_unit(
                s, org_id=job.org_id, aircraft_id=job.aircraft_id, serial=job.unit_serial,
                version_id=version_id, max_attempts=ctx.settings.max_attempts,
            )  # fmt: skip
    except Exception:  # the adoption stands; an engineer can reprocess the aircraft
        log.exception("queueing the re-analyses after identification %s failed", job.id)
        return None
    return {"after_calibration": [], "flights": flights}


class _Heartbeat(threading.Thread):
    def __init__(self, ctx: WorkerContext, job_id: str) -> None:
        super().__init__(name=f"heartbeat-{job_id}", daemon=True)
        self.ctx, self.job_id = ctx, job_id
        self.stopped = threading.Event()

    def run(self) -> None:
        while not self.stopped.wait(self.ctx.settings.heartbeat_s):
            try:
                _touch(self.ctx, self.job_id)
            except Exception:  # a busy database must not kill the re-filtering
                log.warning("heartbeat of %s failed", self.job_id, exc_info=True)


def run_curve(job_id: str, spec: dict[str, Any], ctx: WorkerContext | None = None) -> str:
    """Re-filter one flight for ``spec`` and store its curves: ``stored``, ``exists``,
    ``skipped`` (job over) or ``failed`` (a deterministic error: the job fails with it)."""
    from navhealth.cycle import CycleOptions
    from navhealth.flightlog import FlightLogError, read_any
    from navhealth.identification.refilter import flight_tau_likelihoods
    from navhealth.sensor_model import parse_model

    ctx = ctx or context()
    with ctx.sessions() as s:
        job = s.get(IdentificationJob, job_id)
        flight = s.get(Flight, spec["flight"])
        if job is None or job.status != "running" or flight is None:
            return "skipped"
        if identify.stored_curves(s, flight_ids=[flight.id]).get(
            (flight.id, spec["model_hash"], spec["request"])
        ):
            return "exists"
        path, read_options, fid = ctx.store.path_for(flight.sha256), flight.read_options, flight.id
    beat = _Heartbeat(ctx, job_id)
    beat.start()
    t0 = time.perf_counter()
    try:
        if not path.is_file():
            raise ValueError(f"raw log of flight {fid} is missing from the store")
        try:
            log_ = read_any(path, truth=False, **dict(read_options or {}))
        except FlightLogError as exc:
            raise ValueError(f"the stored log of flight {fid} no longer reads: {exc}") from None
        curves = flight_tau_likelihoods(
            log_, parse_model(spec["model"]), options=CycleOptions().filter, taus=spec["extra"]
        )
    except ValueError as exc:
        _fail(ctx, job_id, str(exc))
        return "failed"
    finally:
        beat.stopped.set()
    seconds = time.perf_counter() - t0
    try:
        with ctx.sessions.begin() as s:
            flight = s.get_one(Flight, fid)
            stored = identify.store_curves(
                s, flight=flight, spec=spec, curves={k: c.to_json() for k, c in curves.items()},
                seconds=seconds,
            )  # fmt: skip
            if stored:
                s.execute(
                    update(IdentificationJob)
                    .where(IdentificationJob.id == job_id)
                    .values(tasks_done=IdentificationJob.tasks_done + 1, heartbeat_at=utcnow())
                )
                job = s.get_one(IdentificationJob, job_id)
                total = max(job.tasks_total, job.tasks_done)
                job.progress = job.tasks_done / total if total else 0.0
    except IntegrityError:  # a twin task stored the same curves first
        return "exists"
    return "stored" if stored else "exists"


# --- recovery ----------------------------------------------------------------------------------


def requeue_lost(sessions: sessionmaker[Session], job_id: str, reason: str) -> bool:
    """The job's worker died: back to ``queued`` (the next step counts an attempt)."""
    with sessions.begin() as s:
        job = s.get(IdentificationJob, job_id)
        if job is None or job.status not in identify.ACTIVE:
            return False
        job.status, job.error, job.dispatched_at = (
            "queued",
            f"attempt {job.attempts}: {reason}",
            utcnow(),
        )
        return True


def release_interrupted(
    sessions: sessionmaker[Session], job_ids: list[str], reason: str
) -> list[str]:
    """Queue again, uncounted, the running identifications a runner's own stop interrupted
    (issue 16 M5): their attempt is given back and the next start's sweeper sends them."""
    if not job_ids:
        return []
    released = []
    with sessions.begin() as s:
        for job in s.scalars(
            select(IdentificationJob)
            .where(IdentificationJob.id.in_(job_ids), IdentificationJob.status == "running")
            .with_for_update()
        ):
            job.attempts = max(0, job.attempts - 1)
            job.status, job.dispatched_at = "queued", None
            job.error = f"interrupted by a {reason} (attempt not counted)"
            released.append(job.id)
    return released


def fail_unexpected(sessions: sessionmaker[Session], job_id: str, reason: str) -> None:
    """A task raised outside its own handling (a bug): fail the job, readable."""
    with sessions.begin() as s:
        s.execute(
            update(IdentificationJob)
            .where(IdentificationJob.id == job_id, IdentificationJob.status.in_(identify.ACTIVE))
            .values(status="failed", error=f"internal error: {reason}"[:4000], finished_at=utcnow())
        )


def sweep(
    sessions: sessionmaker[Session],
    settings: Settings,
    dispatch: Callable[[str], None],
    *,
    all_queued: bool = False,
    skip: Callable[[str], bool] = lambda _id: False,
) -> list[str]:
    """Send identification jobs that are queued and not sent (or sent long ago), and running
    ones whose heartbeat is stale (their worker died: the step resumes from stored curves)."""
    now = utcnow()
    stale = now - timedelta(seconds=settings.job_stale_s)
    resend: list[str] = []
    with sessions.begin() as s:
        q = select(IdentificationJob).where(
            or_(
                (IdentificationJob.status == "running")
                & or_(
                    IdentificationJob.heartbeat_at.is_(None), IdentificationJob.heartbeat_at < stale
                ),
                (IdentificationJob.status == "queued")
                & (
                    or_(
                        IdentificationJob.dispatched_at.is_(None),
                        IdentificationJob.dispatched_at < stale,
                    )
                    if not all_queued
                    else IdentificationJob.status == "queued"
                ),
            )
        )
        for job in s.scalars(q.with_for_update()):
            if skip(job.id):
                continue
            if job.status == "running":
                job.status = "queued"
                job.error = f"attempt {job.attempts}: worker lost (no heartbeat)"
            job.dispatched_at = now
            resend.append(job.id)
    for job_id in resend:
        try:
            dispatch(job_id)
        except Exception:
            log.error("re-sending identification %s failed:\n%s", job_id, traceback.format_exc())
    if resend:
        log.info("sweeper sent %d identification job(s)", len(resend))
    return resend
