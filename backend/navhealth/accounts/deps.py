"""Request dependencies: the unit of work, the caller (API key or browser session), CSRF.

Machine clients send ``Authorization: Bearer <key>``. Browsers carry a signed session cookie
(HttpOnly, SameSite=Lax, Secure by default); an unsafe request on a session must carry the
session's CSRF token (header ``X-CSRF-Token`` or form field ``csrf_token``).
"""

from __future__ import annotations

import secrets
from collections.abc import Iterator
from typing import Annotated, Any

from fastapi import Depends, Request, Response
from itsdangerous import BadSignature, URLSafeTimedSerializer
from sqlalchemy.orm import Session

from navhealth.config import Settings
from navhealth.errors import Forbidden, Unauthorized

from . import security, service
from .models import User

UNSAFE = {"POST", "PUT", "PATCH", "DELETE"}


def get_settings_dep(request: Request) -> Settings:
    return request.app.state.settings


def get_session(request: Request) -> Iterator[Session]:
    """One unit of work per request: committed before the response is sent."""
    session = request.app.state.sessions()
    try:
        yield session
        session.commit()
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()


DbSession = Annotated[Session, Depends(get_session, scope="function")]


# --- browser sessions --------------------------------------------------------------------------


def _serializer(settings: Settings) -> URLSafeTimedSerializer:
    return URLSafeTimedSerializer(settings.secret_key, salt="navhealth-session")


def start_session(response: Response, settings: Settings, user: User) -> str:
    """Set the session cookie for ``user`` on ``response``; returns the session's CSRF token."""
    nonce = secrets.token_urlsafe(16)
    value = _serializer(settings).dumps({"u": user.id, "n": nonce})
    response.set_cookie(
        settings.session_cookie,
        value,
        max_age=settings.session_max_age_s,
        httponly=True,
        secure=settings.cookie_secure,
        samesite="lax",
        path="/",
    )
    return security.csrf_token(settings.secret_key, nonce)


def end_session(response: Response, settings: Settings) -> None:
    response.delete_cookie(
        settings.session_cookie, path="/", secure=settings.cookie_secure, httponly=True
    )


def read_session(request: Request, settings: Settings) -> dict[str, Any] | None:
    """The verified cookie payload ``{"u": user id, "n": nonce}``, or None."""
    raw = request.cookies.get(settings.session_cookie)
    if not raw:
        return None
    try:
        data = _serializer(settings).loads(raw, max_age=settings.session_max_age_s)
    except BadSignature:
        return None
    return data if isinstance(data, dict) and "u" in data and "n" in data else None


def session_csrf_token(request: Request, settings: Settings) -> str | None:
    """The CSRF token of the request's session (for templates), or None without a session."""
    data = read_session(request, settings)
    return security.csrf_token(settings.secret_key, data["n"]) if data else None


def check_csrf(request: Request, settings: Settings, token: str | None) -> None:
    """Raise 403 unless ``token`` is the CSRF token of the request's session."""
    expected = session_csrf_token(request, settings)
    if not expected or not token or not secrets.compare_digest(expected, token):
        raise Forbidden("missing or wrong CSRF token")


# --- the caller --------------------------------------------------------------------------------


def get_principal(request: Request, session: DbSession) -> service.Principal:
    """The caller, from a Bearer key or a browser session; 401 otherwise.

    A session on an unsafe method must send ``X-CSRF-Token``, except the upload endpoint,
    which may carry the token as the form field ``csrf_token`` (checked by the endpoint).
    """
    settings: Settings = request.app.state.settings
    auth = request.headers.get("authorization")
    if auth:
        scheme, _, key = auth.partition(" ")
        if scheme.lower() != "bearer" or not key.strip():
            raise Unauthorized("Authorization must be 'Bearer <api key>'")
        principal = service.authenticate_key(session, key=key.strip())
        if principal is None:
            raise Unauthorized("invalid or revoked API key")
        return principal
    data = read_session(request, settings)
    if data is not None:
        user = session.get(User, data["u"])
        if user is not None and user.active:
            if request.method in UNSAFE and not getattr(request.state, "csrf_in_form", False):
                check_csrf(request, settings, request.headers.get("x-csrf-token"))
            return service.user_principal(user)
    raise Unauthorized("authentication required: send 'Authorization: Bearer <api key>'")


CurrentPrincipal = Annotated[service.Principal, Depends(get_principal)]


def require(principal: service.Principal, permission: str) -> None:
    """403 unless the caller may ``permission`` (``read``, ``upload``, ``reprocess`` ...)."""
    if not principal.can(permission):
        raise Forbidden(
            f"this {'API key' if principal.kind == 'key' else 'user'} may not {permission}"
        )
