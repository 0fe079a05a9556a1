"""What every dashboard page shares: templates, the signed-in caller, security headers.

The pages are server-rendered Jinja2 templates over the service's models (DESIGN §7).

Pages use the browser session only (API keys never open pages). Every form post carries the
session's CSRF token (field ``csrf_token``) and is checked before anything else; roles gate
the writes (viewers read; engineers acknowledge and record actions; admins also manage
users, keys, aircraft and retry jobs). Each page response carries a Content-Security-Policy
without inline scripts, ``X-Content-Type-Options: nosniff`` and ``frame-ancestors 'none'``.
plotly.js is served from the installed plotly package (no CDN).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any
from urllib.parse import quote

from fastapi import Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from jinja2 import Environment, FileSystemLoader, select_autoescape
from markupsafe import Markup, escape

from navhealth.accounts import deps
from navhealth.accounts import service as accounts
from navhealth.accounts.models import Org, User
from navhealth.accounts.service import Principal

from .i18n import LANGS, normalize_lang, state_name, translator, word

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


def request_lang(request: Request) -> str:
    return normalize_lang(request.cookies.get(LANG_COOKIE))


def current_page(request: Request, session: Any) -> Page | None:
    settings = request.app.state.settings
    user = deps.session_user(request, session)  # None for a signed-out (revoked) session
    if user is None:
        return None
    csrf = deps.session_csrf_token(request, settings) or ""
    return Page(
        user,
        accounts.user_principal(user),
        session.get(Org, user.org_id),
        csrf,
        request_lang(request),
    )


def render(
    request: Request, name: str, page: Page | None, http_status: int = 200, **ctx: Any
) -> HTMLResponse:
    lang = page.lang if page else request_lang(request)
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
            word=lambda prefix, value: word(lang, prefix, value),
            path=request.url.path,
            **ctx,
        )
    )
    return secure(HTMLResponse(html, status_code=http_status))  # type: ignore[return-value]


def to_login(request: Request) -> Response:
    nxt = quote(request.url.path + (f"?{request.url.query}" if request.url.query else ""))
    return secure(RedirectResponse(f"/login?next={nxt}", status_code=303))


def safe_next(nxt: str | None) -> str:
    if not nxt or not nxt.startswith("/") or nxt.startswith("//") or "\\" in nxt:
        return "/"
    return nxt


def error_page(request: Request, page: Page | None, status: int, message: str) -> HTMLResponse:
    return render(
        request, "error.html", page, http_status=status, status_code=status, message=message
    )


def check_form(request: Request, page: Page, form: Any, permission: str | None) -> None:
    """CSRF first (403), then the role (403)."""
    deps.check_csrf(request, request.app.state.settings, form.get("csrf_token"))
    if permission is not None:
        deps.require(page.principal, permission)
