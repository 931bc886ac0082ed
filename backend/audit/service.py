"""The audit log: every write request to the API, whoever sent it and however it ended."""

from __future__ import annotations

import logging
import time

from fastapi import FastAPI, Request
from sqlalchemy import select
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from backend.auth.service import decode_token
from backend.errors import Unauthorized
from db.models import AuditEntry
from db.session import session_scope

log = logging.getLogger(__name__)
WRITE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})


def _caller(request: Request, secret: str) -> tuple[str | None, str | None]:
    header = request.headers.get("authorization", "")
    if not header.lower().startswith("bearer "):
        return None, None
    try:
        return decode_token(header[7:], secret=secret)
    except Unauthorized:
        return None, None


def _write(database_url: str, entry: AuditEntry) -> None:
    try:
        with session_scope(database_url) as session:
            session.add(entry)
    except Exception:  # the audit must never take a command down with it
        log.exception("could not write the audit entry %s %s", entry.method, entry.path)


def install(app: FastAPI, *, database_url: str, secret: str) -> None:
    @app.middleware("http")
    async def audit(request: Request, call_next):  # type: ignore[no-untyped-def]
        if request.method not in WRITE_METHODS:
            return await call_next(request)
        started = time.time()
        response = await call_next(request)
        actor, role = _caller(request, secret)
        if request.url.path == "/api/auth/login":
            actor = actor or "(login attempt)"
        entry = AuditEntry(
            at=started,
            actor=actor,
            role=role,
            method=request.method,
            path=request.url.path[:300],
            status=response.status_code,
            client=request.client.host if request.client else None,
            duration_ms=(time.time() - started) * 1000.0,
        )
        await run_in_threadpool(_write, database_url, entry)
        return response


def entries(session: Session, *, limit: int, actor: str | None = None) -> list[AuditEntry]:
    query = select(AuditEntry).order_by(AuditEntry.id.desc()).limit(limit)
    if actor:
        query = query.where(AuditEntry.actor == actor)
    return list(session.scalars(query))
