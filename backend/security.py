"""Security headers on every HTTP answer of the API and of the UI it serves.

The UI's Content-Security-Policy allows only the app's own files: Vite's build has no inline
script, so ``script-src 'self'`` holds, and an injected ``<script>`` or a foreign script
address does nothing.  Styles may be inline (uPlot and React set ``style`` attributes).  The
WebSocket (``/api/live``) is same-origin, which ``connect-src 'self'`` covers (CSP level 3).
The page may not be framed (``frame-ancestors``, and X-Frame-Options for older browsers), so a
foreign page cannot overlay it to trick a click on a field command.

A response that brings its own policy keeps it: the Rerun web viewer (``/rerun/``,
backend/dashboards/service.py) needs inline scripts and wasm and sets a policy of its own.
FastAPI's interactive docs (``/docs``, ``/redoc``) load from a CDN with an inline script and get
a policy that allows exactly that.  viser runs on its own port and is not served from here.
"""

from __future__ import annotations

from fastapi import FastAPI
from starlette.types import ASGIApp, Message, Receive, Scope, Send

UI_POLICY = "; ".join(
    (
        "default-src 'self'",
        "script-src 'self'",
        "style-src 'self' 'unsafe-inline'",
        "img-src 'self' data: blob:",
        "font-src 'self' data:",
        "connect-src 'self'",
        "worker-src 'self' blob:",
        "object-src 'none'",
        "base-uri 'self'",
        "form-action 'self'",
        "frame-ancestors 'none'",
    )
)
DOCS_POLICY = "; ".join(
    (
        "default-src 'self'",
        "script-src 'self' 'unsafe-inline' https://cdn.jsdelivr.net",
        "style-src 'self' 'unsafe-inline' https://cdn.jsdelivr.net",
        "img-src 'self' data: https://fastapi.tiangolo.com https://cdn.redoc.ly",
        "worker-src 'self' blob:",
        "object-src 'none'",
        "frame-ancestors 'none'",
    )
)
DOCS_PATHS = frozenset({"/docs", "/docs/oauth2-redirect", "/redoc"})
HEADERS: tuple[tuple[bytes, bytes], ...] = (
    (b"x-frame-options", b"DENY"),
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
)


class SecurityHeaders:
    """ASGI middleware (not BaseHTTPMiddleware: it must not buffer downloads or the e-stop)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        policy = (DOCS_POLICY if scope["path"] in DOCS_PATHS else UI_POLICY).encode()

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                present = {name.lower() for name, _ in headers}
                for name, value in (*HEADERS, (b"content-security-policy", policy)):
                    if name not in present:
                        headers.append((name, value))
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, send_with_headers)


def install(app: FastAPI) -> None:
    app.add_middleware(SecurityHeaders)
