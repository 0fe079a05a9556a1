"""Dashboard fleet overview and aircraft pages: trends, prognosis, advisories and their actions."""

from __future__ import annotations

import csv
import io
from urllib.parse import quote

from fastapi import APIRouter, Request
from fastapi.responses import RedirectResponse, Response
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import FormData

from navhealth.accounts import deps
from navhealth.errors import NavHealthError, NotFound
from navhealth.fleet import service as fleet
from navhealth.fleet.model_advisory import KIND as MODEL_UPDATED

from .actions import record_action, split_note
from .aircraft_figures import aircraft_figures
from .aircraft_queries import aircraft_view
from .fleet_queries import fleet_rows
from .i18n import state_name, translator
from .model_effect_words import effect_views
from .report_words import advisory_text, model_updated_text
from .web import check_form, current_page, error_page, render, secure, to_login

router = APIRouter(include_in_schema=False)


# --- fleet -------------------------------------------------------------------------------------


@router.get("/")
def fleet_page(request: Request, session: deps.DbSession) -> Response:
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    rows = fleet_rows(session, org_id=page.user.org_id)
    return render(request, "fleet.html", page, rows=rows)


# --- aircraft ----------------------------------------------------------------------------------


@router.get("/aircraft/{tail}")
def aircraft_page(tail: str, request: Request, session: deps.DbSession) -> Response:
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    try:
        ac = fleet.get_aircraft(session, org_id=page.user.org_id, tail=tail)
    except NotFound:
        return error_page(request, page, 404, translator(page.lang)("no_aircraft", tail=tail))
    view = aircraft_view(session, aircraft=ac)
    aircraft_figures(view, page.lang)
    t = translator(page.lang)
    view["effect_views"] = effect_views(view["effects"], t, page.lang)
    for a in view["advisories"]:
        if a["kind"] == MODEL_UPDATED:
            a["text"] = model_updated_text(a["data"], t)
        else:
            a["text"] = advisory_text(a["text"], page.lang, lambda s: state_name(page.lang, s))
        for act in a["actions"]:
            act["note_user"], act["note_ours"] = split_note(act["note"], t)
    return render(request, "aircraft.html", page, ac=ac, view=view)


@router.get("/aircraft/{tail}/trends.csv")
def trend_csv(
    tail: str, request: Request, session: deps.DbSession, subject: str, metric: str
) -> Response:
    """Every point of one trend (never down-sampled) as CSV."""
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    try:
        ac = fleet.get_aircraft(session, org_id=page.user.org_id, tail=tail)
    except NotFound:
        return error_page(request, page, 404, translator(page.lang)("no_aircraft", tail=tail))
    from navhealth.fleet.repository import trend

    data = trend(session, aircraft=ac, subject=subject, metric=metric)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(
        [
            "tail",
            "subject",
            "metric",
            "flight",
            "flight_id",
            "start_utc",
            "flight_hours",
            "value",
            "state",
            "unit_serial",
            "model_version",
            "model_source",
        ]
    )
    for p in data["points"]:
        w.writerow(
            [
                tail,
                subject,
                metric,
                p["flight"],
                p["flight_id"],
                p["start_utc"],
                "" if p["flight_hours"] is None else f"{p['flight_hours']:.6f}",
                "" if p["value"] is None else repr(p["value"]),
                p["state"] or "",
                p["unit_serial"] or "",
                "" if p.get("model_version") is None else p["model_version"],
                p.get("model_source") or "",
            ]
        )
    fname = f"{tail}_{subject}_{metric}.csv".replace("/", "_")
    return secure(
        Response(
            buf.getvalue(),
            media_type="text/csv; charset=utf-8",
            headers={"Content-Disposition": f'attachment; filename="{fname}"'},
        )
    )


@router.post("/aircraft/{tail}/advisories/{advisory_id}")
async def advisory_action(
    tail: str, advisory_id: str, request: Request, session: deps.DbSession
) -> Response:
    # the form is read on the event loop, every database call off it: on SQLite a write
    # waits for the lock (busy_timeout), and a wait on the loop stalls the very request
    # that holds the lock (the upload page's 503s, issue 17)
    form = await request.form()
    return await run_in_threadpool(_advisory_action, tail, advisory_id, request, session, form)


def _advisory_action(
    tail: str, advisory_id: str, request: Request, session: Session, form: FormData
) -> Response:
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    try:
        check_form(request, page, form, "acknowledge")
        record_action(
            session,
            org_id=page.user.org_id,
            user_id=page.user.id,
            advisory_id=advisory_id,
            kind=str(form.get("kind") or ""),
            note=str(form.get("note") or ""),
            new_serial=str(form.get("new_serial") or ""),
        )
    except NavHealthError as exc:
        session.rollback()
        return error_page(request, page, exc.status, exc.detail)
    return secure(RedirectResponse(f"/aircraft/{quote(tail)}#advisories", status_code=303))


@router.post("/aircraft/{tail}/units/{serial}/identify")
async def identify_unit(
    tail: str, serial: str, request: Request, session: deps.DbSession
) -> Response:
    """An engineer starts the likelihood identification of a unit (as POST .../identify)."""
    form = await request.form()
    return await run_in_threadpool(_identify_unit, serial, request, session, form)


def _identify_unit(serial: str, request: Request, session: Session, form: FormData) -> Response:
    from navhealth.fleet import identify

    page = current_page(request, session)
    if page is None:
        return to_login(request)
    try:
        check_form(request, page, form, "reprocess")
        identify.create_job(
            session,
            org_id=page.user.org_id,
            serial=serial,
            trigger="engineer",
            max_attempts=request.app.state.settings.max_attempts,
            created_by=page.user.id,
            dispatch=getattr(request.app.state.runner, "submit_identification", None),
        )
    except NavHealthError as exc:
        session.rollback()
        return error_page(request, page, exc.status, exc.detail)
    return secure(RedirectResponse("/jobs", status_code=303))
