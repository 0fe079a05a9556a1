"""The unit page (``/units/{serial}``): one IMU serial's likelihood identification per sensor
(issue 15.5) — each flight's tau, the pooled estimate with its band and curve, the prior, the
adopted value and when, sigma held — and the unit's model history with provenance."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import Response

from navhealth.accounts import deps
from navhealth.errors import NotFound

from .i18n import translator
from .unit_figures import pooled_curve_figure, tau_flights_figure
from .unit_queries import unit_view
from .web import current_page, error_page, render, to_login

router = APIRouter(include_in_schema=False)


@router.get("/units/{serial}")
def unit_page(serial: str, request: Request, session: deps.DbSession) -> Response:
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    t = translator(page.lang)
    try:
        view = unit_view(session, org_id=page.user.org_id, serial=serial)
    except NotFound:
        return error_page(request, page, 404, t("no_unit", serial=serial))
    for s in view["sensors"]:
        s["fig_flights"] = tau_flights_figure(
            s["points"], sensor=s["sensor"], prior_tau_s=s["prior_tau_s"],
            pooled=s["pooled"], adopted=s["adopted"], t=t,
        )  # fmt: skip
        s["fig_curve"] = pooled_curve_figure(
            s["pooled"], sensor=s["sensor"], prior_tau_s=s["prior_tau_s"],
            adopted=s["adopted"], t=t,
        )  # fmt: skip
    return render(request, "unit.html", page, view=view)
