"""Session plumbing for the dashboard (JSON login/logout) and ``/api/v1/me``."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response
from starlette.concurrency import run_in_threadpool

from . import deps
from .models import Org
from .schemas import LoginIn, SessionOut, WhoAmI

router = APIRouter(prefix="/api/v1", tags=["accounts"])


@router.post("/session", response_model=SessionOut)
async def login(body: LoginIn, request: Request, response: Response, session: deps.DbSession):
    """Sign in with username and password: sets the session cookie, returns the CSRF token."""
    user = await deps.login_user(request, session, username=body.username, password=body.password)

    def record() -> tuple[str, Org | None]:
        token = deps.start_session(response, request.app.state.settings, user, db=session)
        return token, session.get(Org, user.org_id)

    token, org = await run_in_threadpool(record)
    return SessionOut(
        user=user.id,
        username=user.username,
        role=user.role,
        org=org.name if org else "",
        csrf_token=token,
    )


@router.delete("/session", status_code=204)
def logout(request: Request, response: Response, session: deps.DbSession) -> Response:
    """Sign out: the session is revoked server-side (the cookie stops working everywhere)."""
    deps.end_session(response, request.app.state.settings, request=request, db=session)
    response.status_code = 204
    return response


@router.get("/me", response_model=WhoAmI)
def whoami(principal: deps.CurrentPrincipal) -> WhoAmI:
    return WhoAmI(
        org=principal.org_id,
        kind=principal.kind,
        id=principal.id,
        name=principal.name,
        permissions=sorted(principal.permissions),
    )
