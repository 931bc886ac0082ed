"""Typed domain errors; one handler maps them to HTTP."""

from __future__ import annotations

from fastapi import Request
from fastapi.responses import JSONResponse


class DomainError(Exception):
    status_code = 400
    headers: dict[str, str] | None = None
    """Extra response headers (e.g. Retry-After of a 429)."""

    def __init__(self, detail: str) -> None:
        super().__init__(detail)
        self.detail = detail


class NotFound(DomainError):
    status_code = 404


class Conflict(DomainError):
    """The request is valid but the system's state does not allow it now (e.g. not armed)."""

    status_code = 409


class Invalid(DomainError):
    status_code = 422


class Unauthorized(DomainError):
    status_code = 401


class Forbidden(DomainError):
    status_code = 403


async def domain_error_handler(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, DomainError)
    headers = {"WWW-Authenticate": "Bearer"} if isinstance(exc, Unauthorized) else exc.headers
    return JSONResponse({"detail": exc.detail}, status_code=exc.status_code, headers=headers)


async def database_unavailable_handler(request: Request, exc: Exception) -> JSONResponse:
    """The database went away: say so (503, retry later) rather than a bare 500."""
    return JSONResponse(
        {"detail": "database unreachable: try again shortly (nothing recorded is lost)"},
        status_code=503,
        headers={"Retry-After": "5"},
    )
