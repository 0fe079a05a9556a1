"""The API's documentation pages, served without a CDN, and the OpenAPI security scheme.

``/docs`` (Swagger UI) and ``/redoc`` (ReDoc) load their scripts, styles and favicon from
``/static/api-docs/``: the files shipped by the installed ``fastapi-offline`` package (MIT;
Swagger UI 5 and ReDoc 2 bundles), so the pages work in a hangar without internet. Swagger UI's
validator badge (a request to an outside validator) is switched off, ReDoc's Google fonts
are not linked, and both pages carry a Content-Security-Policy that lets them load nothing
from elsewhere (ReDoc's bundle would fetch its vendor's footer logo from a CDN).

The OpenAPI document declares the ``bearer`` scheme (``Authorization: Bearer <api key>``) and
the browser session cookie, and marks every operation that needs a caller (a route depending
on :func:`navhealth.accounts.deps.get_principal`, or the upload's own) with them, so Swagger
UI's *Authorize* button sends the key.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from functools import lru_cache
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.dependencies.models import Dependant
from fastapi.openapi.docs import (
    get_redoc_html,
    get_swagger_ui_html,
    get_swagger_ui_oauth2_redirect_html,
)
from fastapi.responses import FileResponse, HTMLResponse, Response
from fastapi.routing import APIRoute

from navhealth.errors import error_body_ref, error_description

STATIC_URL = "/static/api-docs"
DOCS_URL = "/docs"
REDOC_URL = "/redoc"
ASSETS = {
    "swagger-ui-bundle.js": "text/javascript",
    "swagger-ui.css": "text/css",
    "redoc.standalone.js": "text/javascript",
    "favicon.png": "image/png",
}
#: the docs pages may load nothing from elsewhere: ReDoc's bundle links its footer logo from
#: its vendor's CDN, which this policy stops in the browser (the page is complete without it);
#: the inline scripts are FastAPI's page templates that start Swagger UI and ReDoc
DOCS_CSP = (
    "default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data:; font-src 'self' data:; connect-src 'self'; worker-src 'self' blob:; "
    "object-src 'none'; base-uri 'self'; frame-ancestors 'none'"
)
BEARER = "bearerAuth"
SESSION = "sessionCookie"

__all__ = ["assets_dir", "install_docs", "install_security_scheme"]


@lru_cache(maxsize=1)
def assets_dir() -> Path:
    """The installed package's folder of Swagger UI and ReDoc files."""
    import fastapi_offline

    return Path(fastapi_offline.__file__).resolve().parent / "static"


def install_docs(app: FastAPI) -> None:
    """Add ``/docs``, ``/redoc`` and their assets (create ``app`` with docs_url=redoc_url=None).

    Paths are prefixed with the request's ``root_path`` (behind a reverse proxy).
    """
    openapi_url = app.openapi_url or "/openapi.json"
    oauth2_redirect = app.swagger_ui_oauth2_redirect_url or "/docs/oauth2-redirect"

    @app.get(f"{STATIC_URL}/{{name}}", include_in_schema=False)
    def api_docs_asset(name: str) -> Response:
        if name not in ASSETS:
            return Response("not found", status_code=404, media_type="text/plain")
        r = FileResponse(assets_dir() / name, media_type=ASSETS[name])
        r.headers["Cache-Control"] = "public, max-age=86400"
        r.headers["X-Content-Type-Options"] = "nosniff"
        return r

    @app.get(DOCS_URL, include_in_schema=False)
    def swagger_ui(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return _confined(
            get_swagger_ui_html(
                openapi_url=f"{root}{openapi_url}",
                title=f"{app.title} - Swagger UI",
                oauth2_redirect_url=f"{root}{oauth2_redirect}",
                swagger_js_url=f"{root}{STATIC_URL}/swagger-ui-bundle.js",
                swagger_css_url=f"{root}{STATIC_URL}/swagger-ui.css",
                swagger_favicon_url=f"{root}{STATIC_URL}/favicon.png",
                # no validator badge: it would ask an outside server to validate the document
                swagger_ui_parameters={**(app.swagger_ui_parameters or {}), "validatorUrl": None},
            )
        )

    @app.get(oauth2_redirect, include_in_schema=False)
    def swagger_ui_redirect() -> HTMLResponse:
        return get_swagger_ui_oauth2_redirect_html()

    @app.get(REDOC_URL, include_in_schema=False)
    def redoc(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        return _confined(
            get_redoc_html(
                openapi_url=f"{root}{openapi_url}",
                title=f"{app.title} - ReDoc",
                redoc_js_url=f"{root}{STATIC_URL}/redoc.standalone.js",
                redoc_favicon_url=f"{root}{STATIC_URL}/favicon.png",
                with_google_fonts=False,
            )
        )


def _confined(page: HTMLResponse) -> HTMLResponse:
    page.headers["Content-Security-Policy"] = DOCS_CSP
    page.headers["X-Content-Type-Options"] = "nosniff"
    return page


def _calls(dep: Dependant) -> Iterator[Callable[..., Any]]:
    for sub in dep.dependencies:
        if sub.call is not None:
            yield sub.call
        yield from _calls(sub)


def _authenticating_dependencies() -> set[Callable[..., Any]]:
    """The dependencies that find the caller (401 without one): ``get_principal``, and the
    upload's, which calls it itself (to read the CSRF field of a form first)."""
    from navhealth.accounts.deps import get_principal
    from navhealth.flights.endpoints import upload_principal

    return {get_principal, upload_principal}


def _api_routes(app: FastAPI) -> Iterator[APIRoute]:
    """The app's API routes, through the included routers of FastAPI versions that keep them
    unflattened (``iter_route_contexts``); every router here is included without a prefix of
    its own, so a route's path is its path in the document."""
    from fastapi import routing

    contexts = getattr(routing, "iter_route_contexts", None)
    routes = [c.original_route for c in contexts(app.routes)] if contexts else app.routes
    for route in routes:
        if isinstance(route, APIRoute):
            yield route


def install_security_scheme(
    app: FastAPI, *, session_cookie: str, also_secured: frozenset[tuple[str, str]] = frozenset()
) -> None:
    """Declare the bearer scheme (and the session cookie) in ``app``'s OpenAPI document.

    Operations whose route depends on ``get_principal`` get ``security: [{bearerAuth: []},
    {sessionCookie: []}]`` (either one authenticates), and so do the ``(path, method)`` pairs
    of ``also_secured`` (routes that check the caller in their body, such as ``/metrics``);
    the others (health, sign-in) get none.
    """
    authenticating = _authenticating_dependencies()
    base = app.openapi  # FastAPI's own (or one installed before): wrapped, not replaced

    def openapi() -> dict[str, Any]:
        schema = base()
        schemes = schema.setdefault("components", {}).setdefault("securitySchemes", {})
        if BEARER in schemes:  # already added to this (cached) document
            return schema
        schemes.update(
            {
                BEARER: {
                    "type": "http",
                    "scheme": "bearer",
                    "description": "An API key of the organisation (`navhealth admin` or the "
                    "admin page): `Authorization: Bearer <api key>`.",
                },
                SESSION: {
                    "type": "apiKey",
                    "in": "cookie",
                    "name": session_cookie,
                    "description": "The dashboard's signed session (browsers); unsafe methods "
                    "also need the session's `X-CSRF-Token` header.",
                },
            }
        )
        for route in _api_routes(app):
            if not route.include_in_schema:
                continue
            ops = schema.get("paths", {}).get(route.path_format, {})
            for method in route.methods or ():
                op = ops.get(method.lower())
                explicit = (route.path_format, method.lower()) in also_secured
                if op is None or (
                    not explicit and authenticating.isdisjoint(_calls(route.dependant))
                ):
                    continue
                op.setdefault("security", [{BEARER: []}, {SESSION: []}])
                # a secured operation answers 401 without credentials, 403 without permission
                responses = op.setdefault("responses", {})
                for code in (401, 403):
                    responses.setdefault(
                        str(code),
                        {"description": error_description(code), "content": error_body_ref()},
                    )
        return schema

    app.openapi = openapi  # type: ignore[method-assign]
