"""Session plumbing for the dashboard (JSON login/logout) and ``/api/v1/me``."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from navhealth.errors import Unauthorized

from . import deps, service
from .models import Org
from .schemas import LoginIn, SessionOut, WhoAmI

router = APIRouter(prefix="/api/v1", tags=["accounts"])


@router.post("/session", response_model=SessionOut)
def login(body: LoginIn, request: Request, response: Response, session: deps.DbSession):
    """Sign in with username and password: sets the session cookie, returns the CSRF token."""
    user = service.authenticate_user(session, username=body.username, password=body.password)
    if user is None:
        raise Unauthorized("wrong username or password")
    token = deps.start_session(response, request.app.state.settings, user)
    org = session.get(Org, user.org_id)
    return SessionOut(
        user=user.id,
        username=user.username,
        role=user.role,
        org=org.name if org else "",
        csrf_token=token,
    )


@router.delete("/session", status_code=204)
def logout(request: Request, response: Response) -> Response:
    deps.end_session(response, request.app.state.settings)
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
