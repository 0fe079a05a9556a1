"""Dashboard pages: server-rendered Jinja2 templates over the service's models (DESIGN §7).

Pages use the browser session only (API keys never open pages). Every form post carries the
session's CSRF token (field ``csrf_token``) and is checked before anything else; roles gate
the writes (viewers read; engineers acknowledge and record actions; admins also manage
users, keys, aircraft and retry jobs). Each page response carries a Content-Security-Policy
without inline scripts, ``X-Content-Type-Options: nosniff`` and ``frame-ancestors 'none'``.
plotly.js is served from the installed plotly package (no CDN).
"""

from __future__ import annotations

import csv
import io
import json
import math
import secrets
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any
from urllib.parse import quote

from fastapi import APIRouter, Request
from fastapi.responses import (
    FileResponse,
    HTMLResponse,
    JSONResponse,
    RedirectResponse,
    Response,
)
from jinja2 import Environment, FileSystemLoader, select_autoescape
from markupsafe import Markup, escape
from starlette.concurrency import run_in_threadpool

from navhealth.accounts import deps
from navhealth.accounts import service as accounts
from navhealth.accounts.models import ROLES, ApiKey, Org, User
from navhealth.accounts.service import Principal
from navhealth.errors import NavHealthError, NotFound
from navhealth.fleet import service as fleet
from navhealth.flights import service as flights_service
from navhealth.sensor_model import SENSORS

from . import queries
from .figures import flight_figures, series_from_stored
from .i18n import LANGS, normalize_lang, state_name, translator
from .trend_figures import trend_figure

ROOT = Path(__file__).resolve().parents[3] / "frontend"
TEMPLATES = ROOT / "templates"
STATIC = ROOT / "static"
LANG_COOKIE = "navhealth_lang"
LOGIN_CSRF_COOKIE = "navhealth_login_csrf"

CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data:; font-src 'self'; connect-src 'self'; object-src 'none'; "
    "base-uri 'self'; form-action 'self'; frame-ancestors 'none'"
)
SECURITY_HEADERS = {
    "Content-Security-Policy": CSP,
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "same-origin",
    "Cache-Control": "no-store",
}

router = APIRouter(include_in_schema=False)


@lru_cache(maxsize=1)
def _env() -> Environment:
    env = Environment(
        loader=FileSystemLoader(str(TEMPLATES)),
        autoescape=select_autoescape(["html"]),
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["num"] = _num
    env.filters["tojson_attr"] = lambda v: json.dumps(v, separators=(",", ":"), allow_nan=False)
    env.filters["figure_attr"] = _figure_attr
    return env


def _figure_attr(fig: Any) -> Markup:
    """A figure dict as the value of a double-quoted HTML attribute: compact JSON, HTML-escaped.

    The same value as ``fig | tojson | forceescape`` once the browser unescapes the attribute,
    in one pass of the C escaper over compact JSON (an aircraft page carries ~50 figures).
    """
    return escape(json.dumps(fig, separators=(",", ":")))


def _num(v: Any, digits: int = 3) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int | float):
        if not math.isfinite(v):
            return "∞" if v > 0 else "—"
        return f"{v:.{digits}g}"
    return str(v)


def secure(response: Response) -> Response:
    """Add the dashboard's security headers to ``response``."""
    for k, v in SECURITY_HEADERS.items():
        response.headers.setdefault(k, v)
    return response


@dataclass
class Page:
    """The signed-in caller of a page and what templates need to know about them."""

    user: User
    principal: Principal
    org: Org | None
    csrf: str
    lang: str

    def can(self, permission: str) -> bool:
        return self.principal.can(permission)


def _lang(request: Request) -> str:
    return normalize_lang(request.cookies.get(LANG_COOKIE))


def _page(request: Request, session: Any) -> Page | None:
    settings = request.app.state.settings
    data = deps.read_session(request, settings)
    if data is None:
        return None
    user = session.get(User, data["u"])
    if user is None or not user.active:
        return None
    csrf = deps.session_csrf_token(request, settings) or ""
    return Page(
        user, accounts.user_principal(user), session.get(Org, user.org_id), csrf, _lang(request)
    )


def render(
    request: Request, name: str, page: Page | None, http_status: int = 200, **ctx: Any
) -> HTMLResponse:
    lang = page.lang if page else _lang(request)
    t = translator(lang)
    html = (
        _env()
        .get_template(name)
        .render(
            request=request,
            page=page,
            lang=lang,
            langs=LANGS,
            t=t,
            state=lambda s: state_name(lang, s),
            path=request.url.path,
            **ctx,
        )
    )
    return secure(HTMLResponse(html, status_code=http_status))  # type: ignore[return-value]


def _to_login(request: Request) -> Response:
    nxt = quote(request.url.path + (f"?{request.url.query}" if request.url.query else ""))
    return secure(RedirectResponse(f"/login?next={nxt}", status_code=303))


def _safe_next(nxt: str | None) -> str:
    if not nxt or not nxt.startswith("/") or nxt.startswith("//") or "\\" in nxt:
        return "/"
    return nxt


def _error(request: Request, page: Page | None, status: int, message: str) -> HTMLResponse:
    return render(
        request, "error.html", page, http_status=status, status_code=status, message=message
    )


def _check_form(request: Request, page: Page, form: Any, permission: str | None) -> None:
    """CSRF first (403), then the role (403)."""
    deps.check_csrf(request, request.app.state.settings, form.get("csrf_token"))
    if permission is not None:
        deps.require(page.principal, permission)


# --- static files --------------------------------------------------------------------------


@lru_cache(maxsize=1)
def _plotly_js() -> Path:
    import plotly

    return Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js"


@router.get("/static/vendor/plotly.min.js")
def plotly_js() -> Response:
    r = FileResponse(_plotly_js(), media_type="text/javascript")
    r.headers["Cache-Control"] = "public, max-age=86400"
    r.headers["X-Content-Type-Options"] = "nosniff"
    return r


_STATIC_TYPES = {".js": "text/javascript", ".css": "text/css", ".svg": "image/svg+xml"}


@router.get("/static/{name}")
def static_file(name: str) -> Response:
    path = (STATIC / name).resolve()
    if path.parent != STATIC.resolve() or not path.is_file() or path.suffix not in _STATIC_TYPES:
        return secure(Response("not found", status_code=404, media_type="text/plain"))
    r = FileResponse(path, media_type=_STATIC_TYPES[path.suffix])
    r.headers["Cache-Control"] = "no-cache"
    r.headers["X-Content-Type-Options"] = "nosniff"
    return r


# --- sign-in ---------------------------------------------------------------------------------


@router.get("/login")
def login_form(request: Request, next: str | None = None) -> Response:
    token = secrets.token_urlsafe(24)
    resp = render(request, "login.html", None, next=_safe_next(next), login_csrf=token, error=None)
    resp.set_cookie(
        LOGIN_CSRF_COOKIE,
        token,
        max_age=3600,
        httponly=True,
        samesite="strict",
        secure=request.app.state.settings.cookie_secure,
        path="/login",
    )
    return resp


@router.post("/login")
async def login_submit(request: Request, session: deps.DbSession) -> Response:
    form = await request.form()
    cookie = request.cookies.get(LOGIN_CSRF_COOKIE) or ""
    token = str(form.get("csrf_token") or "")
    if not cookie or not token or not secrets.compare_digest(cookie, token):
        return _error(request, None, 403, "missing or wrong CSRF token: reload the sign-in page")
    username = str(form.get("username") or "")
    password = str(form.get("password") or "")
    nxt = _safe_next(str(form.get("next") or "/"))
    user = await run_in_threadpool(
        accounts.authenticate_user, session, username=username, password=password
    )
    if user is None:
        return render(
            request,
            "login.html",
            None,
            http_status=401,
            next=nxt,
            login_csrf=token,
            error=translator(_lang(request))("wrong_login"),
        )
    resp = secure(RedirectResponse(nxt, status_code=303))
    deps.start_session(resp, request.app.state.settings, user)
    resp.delete_cookie(LOGIN_CSRF_COOKIE, path="/login")
    return resp


@router.post("/logout")
async def logout(request: Request) -> Response:
    form = await request.form()
    settings = request.app.state.settings
    if deps.read_session(request, settings) is not None:
        deps.check_csrf(request, settings, str(form.get("csrf_token") or ""))
    resp = secure(RedirectResponse("/login", status_code=303))
    deps.end_session(resp, settings)
    return resp


@router.get("/logout")
def logout_get(request: Request) -> Response:
    """Signing out is harmless, so a plain link works too (the cookie is removed)."""
    resp = secure(RedirectResponse("/login", status_code=303))
    deps.end_session(resp, request.app.state.settings)
    return resp


@router.get("/lang/{code}")
def set_lang(code: str, request: Request, next: str | None = None) -> Response:
    resp = secure(RedirectResponse(_safe_next(next), status_code=303))
    resp.set_cookie(
        LANG_COOKIE, normalize_lang(code), max_age=365 * 86400, samesite="lax", path="/"
    )
    return resp


# --- fleet -------------------------------------------------------------------------------------


@router.get("/")
def fleet_page(request: Request, session: deps.DbSession) -> Response:
    page = _page(request, session)
    if page is None:
        return _to_login(request)
    rows = queries.fleet_rows(session, org_id=page.user.org_id)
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
        s["prognosis_text"] = queries.prognosis_text(
            s["prognosis"], t, lambda st: state_name(lang, st)
        )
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
    page = _page(request, session)
    if page is None:
        return _to_login(request)
    try:
        ac = fleet.get_aircraft(session, org_id=page.user.org_id, tail=tail)
    except NotFound:
        return _error(request, page, 404, f"no aircraft {tail!r}")
    view = queries.aircraft_view(session, aircraft=ac)
    _aircraft_figures(view, page.lang)
    return render(request, "aircraft.html", page, ac=ac, view=view)


@router.get("/aircraft/{tail}/trends.csv")
def trend_csv(
    tail: str, request: Request, session: deps.DbSession, subject: str, metric: str
) -> Response:
    """Every point of one trend (never down-sampled) as CSV."""
    page = _page(request, session)
    if page is None:
        return _to_login(request)
    try:
        ac = fleet.get_aircraft(session, org_id=page.user.org_id, tail=tail)
    except NotFound:
        return _error(request, page, 404, f"no aircraft {tail!r}")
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
    page = _page(request, session)
    if page is None:
        return _to_login(request)
    form = await request.form()
    try:
        _check_form(request, page, form, "acknowledge")
        queries.record_action(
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
        return _error(request, page, exc.status, exc.detail)
    return secure(RedirectResponse(f"/aircraft/{quote(tail)}#advisories", status_code=303))


@router.post("/aircraft/{tail}/units/{serial}/identify")
async def identify_unit(
    tail: str, serial: str, request: Request, session: deps.DbSession
) -> Response:
    """An engineer starts the likelihood identification of a unit (as POST .../identify)."""
    from navhealth.fleet import identify

    page = _page(request, session)
    if page is None:
        return _to_login(request)
    form = await request.form()
    try:
        _check_form(request, page, form, "reprocess")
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
        return _error(request, page, exc.status, exc.detail)
    return secure(RedirectResponse("/jobs", status_code=303))


# --- flight ------------------------------------------------------------------------------------


def _flight_or_404(request: Request, session: Any, page: Page, flight_id: str) -> Any:
    try:
        return flights_service.get_flight(session, org_id=page.user.org_id, flight_id=flight_id)
    except NotFound:
        return None


@router.get("/flights/{flight_id}")
def flight_page(flight_id: str, request: Request, session: deps.DbSession) -> Response:
    page = _page(request, session)
    if page is None:
        return _to_login(request)
    flight = _flight_or_404(request, session, page, flight_id)
    if flight is None:
        return _error(request, page, 404, f"no flight {flight_id!r}")
    view = queries.flight_view(session, flight=flight)
    figures: dict[str, Any] = {}
    if view["report"] and view["columns"]:
        figures = flight_figures(series_from_stored(view["columns"], view["report"]))
    groups = {
        "sensors": [
            (s, [figures.get(f"estimate_{s}"), figures.get(f"statistics_{s}")])
            for s in SENSORS
            if f"estimate_{s}" in figures
        ],
        "channels": [(k[8:], f) for k, f in figures.items() if k.startswith("channel_")],
        "acf": [
            (s, figures.get(f"correlation_{s}")) for s in SENSORS if f"correlation_{s}" in figures
        ],
    }
    return render(request, "flight.html", page, flight=flight, view=view, groups=groups)


@router.get("/flights/{flight_id}/report.json")
def flight_report(flight_id: str, request: Request, session: deps.DbSession) -> Response:
    page = _page(request, session)
    if page is None:
        return _to_login(request)
    flight = _flight_or_404(request, session, page, flight_id)
    if flight is None:
        return _error(request, page, 404, f"no flight {flight_id!r}")
    report = queries.flight_view(session, flight=flight)["report"]
    if report is None:
        return _error(request, page, 404, "no report yet")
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
    page = _page(request, session)
    if page is None:
        return _to_login(request)
    flight = _flight_or_404(request, session, page, flight_id)
    if flight is None:
        return _error(request, page, 404, f"no flight {flight_id!r}")
    path = request.app.state.store.path_for(flight.sha256)
    if not path.is_file():
        return _error(request, page, 404, "raw log missing from the store")
    ext = ".zip" if flight.format in ("navhealth-v1", "unknown") else ""
    return secure(
        FileResponse(
            path,
            media_type="application/octet-stream",
            filename=f"{flight.tail}_{flight.flight_id}{ext}",
        )
    )


# --- upload ------------------------------------------------------------------------------------


@router.get("/upload")
def upload_page(request: Request, session: deps.DbSession) -> Response:
    page = _page(request, session)
    if page is None:
        return _to_login(request)
    history = queries.upload_history(
        session, org_id=page.user.org_id, data_dir=request.app.state.settings.data_dir
    )
    return render(request, "upload.html", page, history=history)


@router.post("/upload/file")
async def upload_file(request: Request, session: deps.DbSession) -> Response:
    """One file from the upload page: the upload API's path, plus the history of rejections."""
    from navhealth.flights.upload import receive_upload

    page = _page(request, session)
    if page is None:
        return secure(JSONResponse({"error": "unauthorized"}, status_code=401))
    app = request.app
    settings = app.state.settings
    filename = request.headers.get("x-file-name", "")[:200] or "upload"
    size = request.headers.get("content-length")
    try:
        deps.check_csrf(request, settings, request.headers.get("x-csrf-token"))
        deps.require(page.principal, "upload")
        upload, fields = await receive_upload(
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
        )
    except NavHealthError as exc:
        session.rollback()
        app.state.metrics.uploads.labels("rejected").inc()
        if exc.status != 403:
            queries.record_rejection(
                settings.data_dir,
                org_id=page.user.org_id,
                username=page.user.username,
                filename=filename,
                size=int(size) if size and size.isdigit() else None,
                status=exc.status,
                detail=exc.detail,
                problems=exc.extra.get("problems") or [],
            )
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
            },
            status_code=202 if outcome.created else 200,
        )
    )


@router.get("/jobs/{job_id}/status")
def job_status(job_id: str, request: Request, session: deps.DbSession) -> Response:
    """A job's state for the upload page's polling (session only)."""
    page = _page(request, session)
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
    page = _page(request, session)
    if page is None:
        return _to_login(request)
    from navhealth.fleet import identify

    rows = queries.jobs_rows(session, org_id=page.user.org_id)
    ident_rows = identify.job_rows(session, org_id=page.user.org_id)  # per unit serial
    counts: dict[str, int] = {}
    for r in rows + ident_rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    if status:
        rows = [r for r in rows if r["status"] == status]
        ident_rows = [r for r in ident_rows if r["status"] == status]
    return render(
        request, "jobs.html", page, rows=rows, ident_rows=ident_rows, counts=counts, status=status
    )


@router.post("/jobs/{job_id}/retry")
async def job_retry(job_id: str, request: Request, session: deps.DbSession) -> Response:
    page = _page(request, session)
    if page is None:
        return _to_login(request)
    form = await request.form()
    try:
        _check_form(request, page, form, "admin")
        queries.retry_job(
            session,
            org_id=page.user.org_id,
            job_id=job_id,
            max_attempts=request.app.state.settings.max_attempts,
            dispatch=request.app.state.dispatch,
        )
    except NavHealthError as exc:
        session.rollback()
        return _error(request, page, exc.status, exc.detail)
    return secure(RedirectResponse("/jobs", status_code=303))


# --- admin -------------------------------------------------------------------------------------


def _admin_page(request: Request, session: Any, page: Page, **extra: Any) -> Response:
    from sqlalchemy import select

    from navhealth.fleet.models import Aircraft

    users = session.scalars(
        select(User).where(User.org_id == page.user.org_id).order_by(User.username)
    ).all()
    keys = session.scalars(
        select(ApiKey).where(ApiKey.org_id == page.user.org_id).order_by(ApiKey.created_at)
    ).all()
    aircraft = session.scalars(
        select(Aircraft).where(Aircraft.org_id == page.user.org_id).order_by(Aircraft.tail)
    ).all()
    return render(
        request,
        "admin.html",
        page,
        users=users,
        keys=keys,
        aircraft=aircraft,
        roles=ROLES,
        new_key=extra.get("new_key"),
        message=extra.get("message"),
    )


@router.get("/admin")
def admin_page(request: Request, session: deps.DbSession) -> Response:
    page = _page(request, session)
    if page is None:
        return _to_login(request)
    if not page.can("admin"):
        return _error(request, page, 403, translator(page.lang)("forbidden"))
    return _admin_page(request, session, page)


@router.post("/admin/{what}")
async def admin_post(what: str, request: Request, session: deps.DbSession) -> Response:
    page = _page(request, session)
    if page is None:
        return _to_login(request)
    form = await request.form()
    new_key = None
    try:
        _check_form(request, page, form, "admin")
        org = session.get_one(Org, page.user.org_id)
        if what == "users":
            await run_in_threadpool(
                accounts.create_user,
                session,
                org=org,
                username=str(form.get("username") or "").strip(),
                password=str(form.get("password") or ""),
                role=str(form.get("role") or ""),
            )
        elif what == "keys":
            scopes = [s for s in ("upload", "read") if form.get(f"scope_{s}")]
            _, new_key = accounts.create_api_key(
                session, org=org, name=str(form.get("name") or "").strip() or "key", scopes=scopes
            )
        elif what == "revoke":
            key_id = str(form.get("key_id") or "")
            row = session.get(ApiKey, key_id)
            if row is None or row.org_id != org.id:
                raise NotFound(f"no API key {key_id!r}")
            accounts.revoke_api_key(session, key_id=key_id)
        elif what == "aircraft":
            tail = str(form.get("tail") or "").strip()
            if not tail:
                from navhealth.errors import InvalidInput

                raise InvalidInput("tail must not be empty")
            fleet.get_or_create_aircraft(
                session,
                org_id=org.id,
                tail=tail,
                aircraft_type=str(form.get("aircraft_type") or "").strip() or None,
            )
        else:
            raise NotFound(f"no admin action {what!r}")
    except NavHealthError as exc:
        session.rollback()
        return _error(request, page, exc.status, exc.detail)
    if new_key:
        session.commit()
        return _admin_page(request, session, page, new_key=new_key)
    return secure(RedirectResponse("/admin", status_code=303))
