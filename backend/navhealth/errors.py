"""Domain errors with their HTTP status, and the one handler that renders them (STYLE 8).

Every error body is JSON: ``{"error": code, "detail": message, ...extra}``; an invalid flight
log adds ``"problems": [{member, line, column, message}, ...]``.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict
from starlette.exceptions import HTTPException as StarletteHTTPException

log = logging.getLogger(__name__)

#: Retry-After [s] of a 503 for a busy or unreachable database
DB_RETRY_AFTER_S = 5


class NavHealthError(Exception):
    """Base of the service's expected errors; ``status`` is the HTTP status code."""

    status = 400
    code = "bad_request"

    def __init__(self, detail: str, **extra: Any) -> None:
        super().__init__(detail)
        self.detail = detail
        self.extra = extra

    def body(self) -> dict[str, Any]:
        return {"error": self.code, "detail": self.detail, **self.extra}


class Unauthorized(NavHealthError):
    status, code = 401, "unauthorized"


class Forbidden(NavHealthError):
    status, code = 403, "forbidden"


class NotFound(NavHealthError):
    status, code = 404, "not_found"


class Conflict(NavHealthError):
    status, code = 409, "conflict"


class PayloadTooLarge(NavHealthError):
    status, code = 413, "payload_too_large"


class UnsupportedMediaType(NavHealthError):
    status, code = 415, "unsupported_media_type"


class InvalidInput(NavHealthError):
    status, code = 422, "invalid_input"


class InvalidFlightLog(InvalidInput):
    code = "invalid_flight_log"


class TooManyRequests(NavHealthError):
    """429; ``retry_after`` [s] becomes the ``Retry-After`` header."""

    status, code = 429, "too_many_requests"


class ServiceUnavailable(NavHealthError):
    status, code = 503, "unavailable"


class ErrorOut(BaseModel):
    """The body of every error response (``problems`` for invalid logs and requests)."""

    model_config = ConfigDict(extra="allow")

    error: str
    detail: str
    problems: list[dict[str, Any]] | None = None


_DESCRIPTIONS = {
    400: "bad request (e.g. a body that cannot be parsed)",
    401: "no or invalid credentials (send `Authorization: Bearer <api key>` or a session)",
    403: "the caller may not do this (permission, scope or CSRF token)",
    404: "no such resource in the caller's organisation",
    409: "conflict with what is stored",
    413: "upload larger than NAVHEALTH_MAX_UPLOAD_MB",
    415: "unsupported content type",
    422: "invalid input or flight log (`problems` lists each)",
    429: "too many failed sign-ins (see Retry-After)",
    503: "database busy or unreachable, or an upload check that could not finish (Retry-After)",
}


def error_body_ref() -> dict[str, Any]:
    """The ``content`` of an error response in the OpenAPI document (the ErrorOut body)."""
    return {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorOut"}}}


def error_description(code: int) -> str:
    """What an error status means here, for the OpenAPI document."""
    return _DESCRIPTIONS.get(code, "error")


def error_responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` entries for ``codes``, each with the :class:`ErrorOut` body."""
    return {c: {"model": ErrorOut, "description": _DESCRIPTIONS.get(c, "error")} for c in codes}


def document_errors(app: FastAPI, session_cookie: str) -> None:
    """Make ``app.openapi()`` describe what is served: the error body of every 4xx/5xx, 401/403
    on every authenticated route, 404 on routes with path parameters, 503 everywhere. The
    security schemes are declared by :func:`navhealth.api_docs.install_security_scheme`."""
    from fastapi.openapi.utils import get_openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        spec = get_openapi(
            title=app.title, version=app.version, description=app.description, routes=app.routes
        )
        comps = spec.setdefault("components", {})
        schemas = comps.setdefault("schemas", {})
        schemas["ErrorOut"] = ErrorOut.model_json_schema(
            ref_template="#/components/schemas/{model}"
        )
        for name in ("HTTPValidationError", "ValidationError"):
            schemas.pop(name, None)
        body = error_body_ref()
        for path, item in spec.get("paths", {}).items():
            for method, op in item.items():
                if not isinstance(op, dict) or "responses" not in op:
                    continue
                # 401/403 go with the security requirement (api_docs.install_security_scheme)
                codes = {503}
                if path == "/api/v1/session" and method == "post":
                    codes |= {401, 429}
                if "{" in path:
                    codes.add(404)
                if "requestBody" in op:
                    codes.add(400)  # a body that cannot be parsed (FastAPI answers 400)
                responses = op["responses"]
                for code in codes:
                    responses.setdefault(str(code), {"description": _DESCRIPTIONS[code]})
                for code, resp in responses.items():
                    if code[:1] in ("4", "5"):
                        resp["content"] = body
                        if not resp.get("description"):
                            resp["description"] = _DESCRIPTIONS.get(int(code), "error")
        app.openapi_schema = spec
        return spec

    app.openapi = openapi  # type: ignore[method-assign]


def install_handlers(app: FastAPI, on_error: Any = None) -> None:
    """Register the translation of every error to a JSON response on ``app``.

    ``on_error(status)`` is called for each error response (the ``/metrics`` counter).
    """

    def _count(status: int) -> None:
        if on_error is not None:
            on_error(status)

    @app.exception_handler(NavHealthError)
    async def _domain(request: Request, exc: NavHealthError) -> JSONResponse:
        _count(exc.status)
        headers = {"WWW-Authenticate": "Bearer"} if exc.status == 401 else {}
        if "retry_after" in exc.extra:
            headers["Retry-After"] = str(exc.extra["retry_after"])
        return JSONResponse(exc.body(), status_code=exc.status, headers=headers or None)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        _count(422)
        errors = [
            {"loc": list(e.get("loc", ())), "message": e.get("msg", "")} for e in exc.errors()
        ]
        return JSONResponse(
            {"error": "invalid_request", "detail": "invalid request", "problems": errors},
            status_code=422,
        )

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        _count(exc.status_code)
        return JSONResponse(
            {"error": "http_error", "detail": str(exc.detail)},
            status_code=exc.status_code,
            headers=getattr(exc, "headers", None),
        )

    from sqlalchemy.exc import OperationalError
    from sqlalchemy.exc import TimeoutError as PoolTimeout

    @app.exception_handler(OperationalError)
    @app.exception_handler(PoolTimeout)
    async def _database_unavailable(request: Request, exc: Exception) -> JSONResponse:
        """Busy (SQLite ``database is locked``), unreachable or exhausted database: 503."""
        _count(503)
        orig = getattr(exc, "orig", None) or exc
        log.warning(
            "database unavailable on %s %s: %s",
            request.method,
            request.url.path,
            (str(orig).strip().splitlines() or [type(orig).__name__])[0],
        )
        return JSONResponse(
            {
                "error": "database_unavailable",
                "detail": "the database is busy or unreachable; retry shortly",
                "retry_after": DB_RETRY_AFTER_S,
            },
            status_code=503,
            headers={"Retry-After": str(DB_RETRY_AFTER_S)},
        )

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        _count(500)
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return JSONResponse(
            {"error": "internal_error", "detail": "internal server error"}, status_code=500
        )
