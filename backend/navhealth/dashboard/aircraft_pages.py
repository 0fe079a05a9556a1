"""Dashboard fleet overview and aircraft pages: trends, prognosis, advisories and their actions."""

from __future__ import annotations

import csv
import io
from typing import Any
from urllib.parse import quote

from fastapi import APIRouter, Request
from fastapi.responses import RedirectResponse, Response

from navhealth.accounts import deps
from navhealth.errors import NavHealthError, NotFound
from navhealth.fleet import service as fleet

from .actions import record_action
from .aircraft_queries import aircraft_view, prognosis_text
from .fleet_queries import fleet_rows
from .i18n import state_name, translator
from .trend_figures import trend_figure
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

_METRIC_TITLES = {
    "F_S_max": ("F_S max", "F_S (window mean of β_S)"),
    "beta_S_max": ("β_S max", "β_S"),
    "identified.tau_s": ("identified τ with 95 % interval", "τ [s]"),
    "identified.sigma": ("identified σ", "σ [SI]"),
    "bias_mean": ("estimated bias level (mean smoothed)", "bias [SI]"),
    "F_max": ("F max", "F"),
    "beta_max": ("β max", "β"),
    "beta_exceed_fraction": ("fraction of β beyond γ²", "fraction"),
}


def _aircraft_figures(view: dict[str, Any], lang: str) -> None:
    names = {s: state_name(lang, s) for s in ("serviceable", "degraded", "failed")}
    t = translator(lang)
    for s in view["sensors"]:
        figs = {}
        marks = [
            {
                **m,
                "label": f"{t('replacement')}: {m['label']}"
                if m["kind"] == "replacement"
                else t("maintenance"),
            }
            for m in s["markers"]
        ]
        for metric, pts in s["series"].items():
            title, ytitle = _METRIC_TITLES[metric]
            limits: list[tuple[str, float]] = []
            band = None
            log_y = False
            if metric in ("F_S_max", "beta_S_max"):
                limits = s["limits"]
                log_y = True
            elif metric == "identified.tau_s" and s["tau_s"]:
                limits = []
                band = (s["tau_s"] / 2.0, s["tau_s"] * 2.0, f"{t('tolerance')}: τ model ×/÷ 2")
            elif metric == "bias_mean" and s["bias_sigma"]:
                b = 3.0 * s["bias_sigma"]
                band = (-b, b, f"{t('tolerance')}: ±3σ model")
            figs[metric] = trend_figure(
                pts,
                title=f"{s['sensor']}: {title}",
                ytitle=ytitle,
                limits=limits,
                band=band,
                markers=marks,
                state_names=names,
                log_y=log_y and all((p["value"] or 0) > 0 for p in pts),
            )
        s["figures"] = figs
        s["prognosis_text"] = prognosis_text(s["prognosis"], t, lambda st: state_name(lang, st))
    for c in view["channels"]:
        lim = c["limits"]
        figs = {}
        for metric, pts in c["series"].items():
            title, ytitle = _METRIC_TITLES[metric]
            limits = []
            if metric == "F_max" and "eta2_N" in lim:
                limits = [("failed", lim["eta2_N"])]
            elif metric == "beta_max" and "beta_gross" in lim:
                limits = [("glitch β_gross", lim["beta_gross"])]
            figs[metric] = trend_figure(
                pts,
                title=f"{c['channel']}: {title}",
                ytitle=ytitle,
                limits=limits,
                markers=c["markers"],
                state_names=names,
            )
        c["figures"] = figs


@router.get("/aircraft/{tail}")
def aircraft_page(tail: str, request: Request, session: deps.DbSession) -> Response:
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    try:
        ac = fleet.get_aircraft(session, org_id=page.user.org_id, tail=tail)
    except NotFound:
        return error_page(request, page, 404, f"no aircraft {tail!r}")
    view = aircraft_view(session, aircraft=ac)
    _aircraft_figures(view, page.lang)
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
        return error_page(request, page, 404, f"no aircraft {tail!r}")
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
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    form = await request.form()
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
