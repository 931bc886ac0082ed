"""The emergency stop, answered at the front of the API.

Routing, dependency injection and the audit middleware cost about 5 ms of Python per request on
the project's 2-core reference machine (py-spy: most of a request's time on the event loop is
Starlette's and FastAPI's layers, not the route), and the e-stop waited behind all of them
before the first byte went to a participant.  This ASGI middleware, next to the outermost one,
takes ``POST /api/field/estop`` itself: it checks the token as the route would
(``EstopCallerDep``: signature, expiry and the accounts as last seen, no database), calls the
same service, answers, and hands the audit row to the outbox after the reply.  The FastAPI route
of the same path (``backend/field/router.py``) is its documentation in the OpenAPI schema and
its fallback: anything unexpected here passes the request on to it.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time

from fastapi import FastAPI
from starlette.types import ASGIApp, Receive, Scope, Send

from backend.audit.service import spool_audit
from backend.auth.service import check_token_cached
from backend.deps import known_accounts
from backend.errors import Unauthorized
from backend.field import service
from db.records import AuditRow

log = logging.getLogger(__name__)

ESTOP_PATH = "/api/field/estop"


class EstopFastPath:
    def __init__(self, app: ASGIApp, *, api: FastAPI) -> None:
        self.app = app
        self.api = api

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if (
            scope["type"] != "http"
            or scope["path"] != ESTOP_PATH
            or scope["method"] != "POST"
            or getattr(self.api.state, "ctx", None) is None
        ):
            await self.app(scope, receive, send)
            return
        started = time.time()
        actor = role = None
        try:
            token = _bearer(scope)
            if token is None:
                raise Unauthorized("log in first: this needs a bearer token")
            settings = self.api.state.settings
            claims = check_token_cached(
                token, secret=settings.secret_key, known=known_accounts(self.api)
            )
            actor, role = claims.username, claims.role
            estop = service.emergency_stop(self.api.state.ctx, actor=actor, role=role)
            status, body = 200, estop.model_dump_json().encode()
        except Unauthorized as exc:
            status = exc.status_code
            body = _detail(exc.detail)
        except Exception:  # the route does the same; let it, and say why here
            log.exception("the e-stop's fast path failed; the route takes the request")
            await self.app(scope, receive, send)
            return
        headers = [(b"content-type", b"application/json")]
        if status == 401:
            headers.append((b"www-authenticate", b"Bearer"))
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})
        client = scope.get("client")
        row = AuditRow(
            at=started,
            actor=actor,
            role=role,
            method="POST",
            path=ESTOP_PATH,
            status=status,
            client=client[0] if client else None,
            duration_ms=(time.time() - started) * 1000.0,
        )
        # The spool's fsync takes milliseconds: on a worker thread, after the reply.
        asyncio.get_running_loop().run_in_executor(None, spool_audit, self.api.state.outbox, row)


def _bearer(scope: Scope) -> str | None:
    for name, value in scope.get("headers", ()):
        if name == b"authorization":
            text = value.decode("latin-1")
            if text[:7].lower() == "bearer ":
                return text[7:].strip() or None
            return None
    return None


def _detail(text: str) -> bytes:
    return json.dumps({"detail": text}).encode()


def install(app: FastAPI) -> None:
    app.add_middleware(EstopFastPath, api=app)
