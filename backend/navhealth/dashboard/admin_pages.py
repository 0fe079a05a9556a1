"""Dashboard administration page: users, API keys and aircraft of the organisation."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import RedirectResponse, Response
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import FormData

from navhealth.accounts import deps
from navhealth.accounts import service as accounts
from navhealth.accounts.models import ROLES, ApiKey, Org, User
from navhealth.errors import NavHealthError, NotFound
from navhealth.fleet import service as fleet

from .i18n import translator
from .web import Page, check_form, current_page, error_page, render, secure, to_login

router = APIRouter(include_in_schema=False)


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
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    if not page.can("admin"):
        return error_page(request, page, 403, translator(page.lang)("forbidden"))
    return _admin_page(request, session, page)


@router.post("/admin/{what}")
async def admin_post(what: str, request: Request, session: deps.DbSession) -> Response:
    # the form is read on the event loop, every database call off it: on SQLite a write
    # waits for the lock (busy_timeout), and a wait on the loop stalls the very request
    # that holds the lock (the upload page's 503s, issue 17)
    form = await request.form()
    return await run_in_threadpool(_admin_post, what, request, session, form)


def _admin_post(what: str, request: Request, session: Session, form: FormData) -> Response:
    page = current_page(request, session)
    if page is None:
        return to_login(request)
    new_key = None
    try:
        check_form(request, page, form, "admin")
        org = session.get_one(Org, page.user.org_id)
        if what == "users":
            accounts.create_user(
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
        return error_page(request, page, exc.status, exc.detail)
    if new_key:
        session.commit()
        return _admin_page(request, session, page, new_key=new_key)
    return secure(RedirectResponse("/admin", status_code=303))
