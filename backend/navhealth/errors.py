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
from starlette.exceptions import HTTPException as StarletteHTTPException

log = logging.getLogger(__name__)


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


class ServiceUnavailable(NavHealthError):
    status, code = 503, "unavailable"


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
        headers = {"WWW-Authenticate": "Bearer"} if exc.status == 401 else None
        return JSONResponse(exc.body(), status_code=exc.status, headers=headers)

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

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        _count(500)
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return JSONResponse(
            {"error": "internal_error", "detail": "internal server error"}, status_code=500
        )
