"""The audit log: every write request to the API, whoever sent it and however it ended.

Each row goes through the API's outbox (db/outbox.py), after the reply has been sent: no reply
waits for the database or the disk (the e-stop's least of all), and a row made while the
database is away is written when it is back, never dropped.  The cost is that a row shows in
``GET /api/audit`` a few milliseconds after its request's reply.
"""

from __future__ import annotations

import logging
import time

from fastapi import FastAPI, Request
from sqlalchemy import select
from sqlalchemy.orm import Session
from starlette.background import BackgroundTask, BackgroundTasks

from backend.auth.service import decode_token
from backend.errors import Unauthorized
from db.models import AuditEntry
from db.outbox import Outbox, OutboxFull
from db.records import AuditRow

log = logging.getLogger(__name__)
WRITE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})


def _caller(request: Request, secret: str) -> tuple[str | None, str | None]:
    header = request.headers.get("authorization", "")
    if not header.lower().startswith("bearer "):
        return None, None
    try:
        claims = decode_token(header[7:], secret=secret)
    except Unauthorized:
        return None, None
    return claims.username, claims.role


def spool_audit(outbox: Outbox, row: AuditRow) -> None:
    """Keep ``row`` in the outbox (blocks on its fsync: call it off the event loop)."""
    try:
        outbox.submit(row)
    except OutboxFull:
        # The request has been served; the operator sees the outbox full in the field view.
        log.exception("audit row %s %s by %s not kept", row.method, row.path, row.actor)


def install(app: FastAPI, *, secret: str) -> None:
    """Audit every write request to ``app``, through ``app.state.outbox`` (set in the app's
    lifespan, before any request is served)."""

    @app.middleware("http")
    async def audit(request: Request, call_next):  # type: ignore[no-untyped-def]
        if request.method not in WRITE_METHODS:
            return await call_next(request)
        started = time.time()
        response = await call_next(request)
        actor, role = _caller(request, secret)
        if request.url.path == "/api/auth/login":
            # Who logged in (set by the login route on success only); a refused one is unnamed.
            actor = actor or getattr(request.state, "audit_actor", None) or "(failed login)"
        row = AuditRow(
            at=started,
            actor=actor,
            role=role,
            method=request.method,
            path=request.url.path[:300],
            status=response.status_code,
            client=request.client.host if request.client else None,
            duration_ms=(time.time() - started) * 1000.0,
        )
        # Run by the response once its body is sent, in a worker thread (the spool's fsync
        # takes milliseconds): the reply waits for neither the disk nor the database.
        spool = BackgroundTask(spool_audit, request.app.state.outbox, row)
        if response.background is not None:
            tasks = BackgroundTasks()
            tasks.add_task(response.background)
            tasks.add_task(spool)
            response.background = tasks
        else:
            response.background = spool
        return response


def entries(session: Session, *, limit: int, actor: str | None = None) -> list[AuditEntry]:
    query = select(AuditEntry).order_by(AuditEntry.id.desc()).limit(limit)
    if actor:
        query = query.where(AuditEntry.actor == actor)
    return list(session.scalars(query))
