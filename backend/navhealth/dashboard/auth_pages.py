"""Dashboard static files, sign-in, sign-out and the language switch."""

from __future__ import annotations

import secrets
from functools import lru_cache
from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse, RedirectResponse, Response
from starlette.concurrency import run_in_threadpool

from navhealth.accounts import deps
from navhealth.errors import TooManyRequests, Unauthorized

from .i18n import normalize_lang, translator
from .web import (
    LANG_COOKIE,
    LOGIN_CSRF_COOKIE,
    STATIC,
    error_page,
    render,
    request_lang,
    safe_next,
    secure,
)

router = APIRouter(include_in_schema=False)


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
    resp = render(request, "login.html", None, next=safe_next(next), login_csrf=token, error=None)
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
        return error_page(
            request, None, 403, "missing or wrong CSRF token: reload the sign-in page"
        )
    username = str(form.get("username") or "")
    password = str(form.get("password") or "")
    nxt = safe_next(str(form.get("next") or "/"))
    try:  # back-off per user and address (issue 16 M8); the hash runs outside a transaction
        user = await deps.login_user(request, session, username=username, password=password)
    except TooManyRequests as exc:
        resp = render(
            request,
            "login.html",
            None,
            http_status=429,
            next=nxt,
            login_csrf=token,
            error=exc.detail,
        )
        resp.headers["Retry-After"] = str(exc.extra["retry_after"])
        return resp
    except Unauthorized:
        return render(
            request,
            "login.html",
            None,
            http_status=401,
            next=nxt,
            login_csrf=token,
            error=translator(request_lang(request))("wrong_login"),
        )
    resp = secure(RedirectResponse(nxt, status_code=303))
    deps.start_session(resp, request.app.state.settings, user, db=session)
    resp.delete_cookie(LOGIN_CSRF_COOKIE, path="/login")
    return resp


@router.post("/logout")
async def logout(request: Request, session: deps.DbSession) -> Response:
    form = await request.form()
    settings = request.app.state.settings
    if deps.read_session(request, settings) is not None:
        deps.check_csrf(request, settings, str(form.get("csrf_token") or ""))
    resp = secure(RedirectResponse("/login", status_code=303))
    await run_in_threadpool(deps.end_session, resp, settings, request=request, db=session)
    return resp


@router.get("/logout")
def logout_get(request: Request, session: deps.DbSession) -> Response:
    """Signing out is harmless, so a plain link works too (the session is revoked)."""
    resp = secure(RedirectResponse("/login", status_code=303))
    deps.end_session(resp, request.app.state.settings, request=request, db=session)
    return resp


@router.get("/lang/{code}")
def set_lang(code: str, request: Request, next: str | None = None) -> Response:
    resp = secure(RedirectResponse(safe_next(next), status_code=303))
    resp.set_cookie(
        LANG_COOKIE, normalize_lang(code), max_age=365 * 86400, samesite="lax", path="/"
    )
    return resp
