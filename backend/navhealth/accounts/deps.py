"""Request dependencies: the unit of work, the caller (API key or browser session), CSRF.

Machine clients send ``Authorization: Bearer <key>``. Browsers carry a signed session cookie
(HttpOnly, SameSite=Lax, Secure by default); an unsafe request on a session must carry the
session's CSRF token (header ``X-CSRF-Token`` or form field ``csrf_token``).
"""

from __future__ import annotations

import asyncio
import hashlib
import math
import os
import secrets
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from datetime import timedelta
from typing import Annotated, Any

from fastapi import Depends, Request, Response
from itsdangerous import BadSignature, URLSafeTimedSerializer
from sqlalchemy import delete, select, update
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from navhealth.config import Settings
from navhealth.db import utcnow
from navhealth.errors import Forbidden, TooManyRequests, Unauthorized

from . import security, service
from .models import User, UserSession

UNSAFE = {"POST", "PUT", "PATCH", "DELETE"}


def get_settings_dep(request: Request) -> Settings:
    return request.app.state.settings


#: methods whose unit of work reads (SQLite: DEFERRED, no write lock; see db.read_only)
SAFE = {"GET", "HEAD", "OPTIONS"}


def get_session(request: Request) -> Iterator[Session]:
    """One unit of work per request: committed before the response is sent."""
    state = request.app.state
    factory = state.read_sessions if request.method in SAFE else state.sessions
    session = factory()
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


def _session_key(nonce: str) -> str:
    return hashlib.sha256(nonce.encode()).hexdigest()


def start_session(response: Response, settings: Settings, user: User, *, db: Session) -> str:
    """Set the session cookie for ``user`` on ``response``; returns the session's CSRF token.

    The session is recorded in ``user_sessions`` (in ``db``'s unit of work): the cookie is
    valid only while that row is unrevoked and unexpired.
    """
    nonce = secrets.token_urlsafe(16)
    now = utcnow()
    db.execute(delete(UserSession).where(UserSession.expires_at < now))  # housekeeping
    db.add(
        UserSession(
            id=_session_key(nonce),
            user_id=user.id,
            created_at=now,
            expires_at=now + timedelta(seconds=settings.session_max_age_s),
        )
    )
    db.flush()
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


def end_session(response: Response, settings: Settings, *, request: Request, db: Session) -> None:
    """Revoke the request's session server-side and remove its cookie."""
    data = read_session(request, settings)
    if data is not None:
        db.execute(
            update(UserSession)
            .where(UserSession.id == _session_key(data["n"]), UserSession.revoked_at.is_(None))
            .values(revoked_at=utcnow())
        )
    response.delete_cookie(
        settings.session_cookie, path="/", secure=settings.cookie_secure, httponly=True
    )


def session_user(request: Request, db: Session) -> User | None:
    """The active user of the request's session cookie, if the session is still valid."""
    data = read_session(request, request.app.state.settings)
    if data is None:
        return None
    row = db.get(UserSession, _session_key(data["n"]))
    if row is None or row.revoked_at is not None or row.expires_at <= utcnow():
        return None
    if row.user_id != data["u"]:
        return None
    user = db.get(User, row.user_id)
    return user if user is not None and user.active else None


#: argon2 checks run here, not in the request thread pool: a sign-in flood then cannot take
#: every worker thread from the other requests (``/healthz``, pages, uploads)
_HASH_POOL: ThreadPoolExecutor | None = None


def _hash_pool() -> ThreadPoolExecutor:
    global _HASH_POOL
    if _HASH_POOL is None:
        _HASH_POOL = ThreadPoolExecutor(
            max_workers=max(1, min(4, os.cpu_count() or 1)), thread_name_prefix="argon2"
        )
    return _HASH_POOL


async def login_user(request: Request, db: Session, *, username: str, password: str) -> User:
    """Check a sign-in with back-off per user name and per client address.

    Raises 429 (``Retry-After``) while either is locked, or while as many attempts as the
    limit allows are already being checked, without checking the password; 401 for a wrong
    name or password. The user is read in a transaction that ends before the argon2 check,
    which runs in its own small thread pool and never holds a database lock.
    """
    throttle = request.app.state.login_throttle
    user_key = f"user:{username.casefold()}"
    addr_key = f"addr:{request.client.host if request.client else 'unknown'}"
    wait = throttle.users.acquire(user_key)
    if wait == 0:
        wait = throttle.addresses.acquire(addr_key)
        if wait > 0:
            throttle.users.release(user_key, ok=None)  # not attempted: give it back
    if wait > 0:
        seconds = max(1, math.ceil(wait))
        raise TooManyRequests(
            f"too many failed sign-ins: try again in {seconds} s", retry_after=seconds
        )
    ok: bool | None = None  # None until the password was actually checked
    try:

        def lookup() -> User | None:
            found = db.scalar(select(User).where(User.username == username))
            db.commit()  # end the read transaction before the slow hash
            return found

        user = await run_in_threadpool(lookup)
        loop = asyncio.get_running_loop()
        ok = await loop.run_in_executor(_hash_pool(), service.password_ok, user, password)
    finally:  # a success clears the user's count, never the address's
        throttle.users.release(user_key, ok=ok)
        throttle.addresses.release(addr_key, ok=False if ok is False else None)
    if not ok:
        raise Unauthorized("wrong username or password")
    assert user is not None
    return user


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
    user = session_user(request, session)
    if user is not None:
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
