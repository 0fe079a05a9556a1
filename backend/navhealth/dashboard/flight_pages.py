"""Dashboard flight page: decision table, stored series figures, report and log downloads."""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse, Response

from navhealth.accounts import deps
from navhealth.errors import NotFound
from navhealth.flights import service as flights_service
from navhealth.flights.models import FlightReport
from navhealth.sensor_model import SENSORS

from .aircraft_figures import relation_text
from .evidence import evidence_lines, tolerance_rows
from .figure_words import translate_figure
from .figures import flight_figures, series_from_stored
from .flight_queries import flight_view
from .i18n import state_name, translator
from .report_words import advisory_text, identification_reason, insufficient_reason, warning_text
from .web import Page, current_page, error_page, render, secure, to_login

router = APIRouter(include_in_schema=False)


# --- flight ------------------------------------------------------------------------------------


def _page_and_flight(request: Request, session: Any, flight_id: str) -> tuple[Page, Any] | Response:
    """The signed-in page and the organisation's flight, or the response that says why not
    (sign-in, or 404)."""
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    try:
        flight = flights_service.get_flight(session, org_id=page.user.org_id, flight_id=flight_id)
    except NotFound:
        return error_page(request, page, 404, translator(page.lang)("no_flight", flight=flight_id))
    return page, flight


@router.get("/flights/{flight_id}")
def flight_page(flight_id: str, request: Request, session: deps.DbSession) -> Response:
    found = _page_and_flight(request, session, flight_id)
    if isinstance(found, Response):
        return found
    page, flight = found
    view = flight_view(session, flight=flight)
    t = translator(page.lang)

    def state(s: str | None) -> str:
        return state_name(page.lang, s)

    lang = page.lang
    report = view["report"] or {}
    view["insufficient_reasons"] = [
        insufficient_reason(r, lang) for r in report.get("insufficient_data_reasons") or []
    ]
    view["warnings"] = [warning_text(str(w), lang) for w in report.get("warnings") or []]
    view["advisories"] = [
        {**a, "text": advisory_text(str(a.get("text", "")), lang, state)}
        for a in report.get("advisories") or []
    ]
    for d in view["decisions"]:
        d["identified_reason"] = identification_reason(d["identified_reason"], lang)
        d["evidence_lines"] = evidence_lines(d["evidence"], t, state)
        d["tolerance_rows"] = tolerance_rows(d["tolerances"], state)
        d["relation_text"] = relation_text(d["relation"], t)
    figures: dict[str, Any] = {}
    if view["report"] and view["columns"]:
        figures = flight_figures(series_from_stored(view["columns"], view["report"]))
        for fig in figures.values():
            translate_figure(fig, page.lang, lambda s: state_name(page.lang, s))
    # each sensor's and channel's figures in a section of their own, open when its state needs
    # attention: a closed section's figures are drawn only when it is opened (a 1 h flight's
    # 25 figures of 3600 points each took seconds to draw at load; issue 17)
    states = {d["name"]: d["state"] for d in view["decisions"]}
    attention = ("degraded", "failed")
    sensors = [s for s in SENSORS if f"estimate_{s}" in figures]
    any_open = any(states.get(s) in attention for s in sensors)
    groups = {
        "sensors": [
            (
                s,
                states.get(s),
                states.get(s) in attention or (not any_open and n == 0),
                [figures.get(f"estimate_{s}"), figures.get(f"statistics_{s}")],
            )
            for n, s in enumerate(sensors)
        ],
        "channels": [
            (k[8:], states.get(k[8:]), states.get(k[8:]) in attention, f)
            for k, f in figures.items()
            if k.startswith("channel_")
        ],
        "acf": [
            (s, figures.get(f"correlation_{s}")) for s in SENSORS if f"correlation_{s}" in figures
        ],
    }
    return render(request, "flight.html", page, flight=flight, view=view, groups=groups)


@router.get("/flights/{flight_id}/report.json")
def flight_report(flight_id: str, request: Request, session: deps.DbSession) -> Response:
    found = _page_and_flight(request, session, flight_id)
    if isinstance(found, Response):
        return found
    page, flight = found
    row = session.get(FlightReport, flight.id)  # the report alone, not the page's whole view
    report = None if row is None else row.report
    if report is None:
        return error_page(request, page, 404, translator(page.lang)("no_report"))
    name = f"{flight.tail}_{flight.flight_id}_report.json"
    return secure(
        Response(
            json.dumps(report, ensure_ascii=False, indent=1),
            media_type="application/json",
            headers={"Content-Disposition": f'attachment; filename="{name}"'},
        )
    )


@router.get("/flights/{flight_id}/log")
def flight_log(flight_id: str, request: Request, session: deps.DbSession) -> Response:
    found = _page_and_flight(request, session, flight_id)
    if isinstance(found, Response):
        return found
    page, flight = found
    path = request.app.state.store.path_for(flight.sha256)
    if not path.is_file():
        return error_page(request, page, 404, translator(page.lang)("no_raw_log"))
    ext = ".zip" if flight.format in ("navhealth-v1", "unknown") else ""
    return secure(
        FileResponse(
            path,
            media_type="application/octet-stream",
            filename=f"{flight.tail}_{flight.flight_id}{ext}",
        )
    )
