"""Security headers (backend/security.py) on the UI, the API and the viewer pages."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import Response
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.security import UI_POLICY, install
from config.settings import Settings


def _common(headers: Mapping[str, str]) -> None:
    assert headers.get("x-frame-options") == "DENY"
    assert headers.get("x-content-type-options") == "nosniff"
    assert headers.get("referrer-policy") == "no-referrer"


def test_the_ui_and_the_api_answer_with_csp_and_no_framing(
    settings: Settings, tmp_path: Path
) -> None:
    """Issue 13 item 8: the UI had no CSP and no X-Frame-Options."""
    dist = tmp_path / "dist"
    (dist / "assets").mkdir(parents=True)
    (dist / "index.html").write_text('<script type="module" src="/assets/app.js"></script>')
    (dist / "assets" / "app.js").write_text("export {}")
    ui = settings.model_copy(update={"frontend_dist": dist})
    with TestClient(create_app(ui)) as client:
        for path in ("/", "/assets/app.js", "/api/health", "/api/auth/me", "/api/nothing"):
            response = client.get(path)
            _common(response.headers)
            policy = response.headers["content-security-policy"]
            assert policy == UI_POLICY, path
            assert "script-src 'self'" in policy and "frame-ancestors 'none'" in policy
            assert "unsafe-inline" not in policy.split("script-src")[1].split(";")[0]
        docs = client.get("/docs")
        assert "https://cdn.jsdelivr.net" in docs.headers["content-security-policy"]
        _common(docs.headers)


def test_a_page_with_its_own_policy_keeps_it() -> None:
    """The Rerun viewer (/rerun/) sets a policy of its own for its inline script and wasm."""
    app = FastAPI()
    install(app)

    @app.get("/rerun/")
    def viewer() -> Response:
        return Response("<html>", headers={"Content-Security-Policy": "script-src 'unsafe-inline'"})

    with TestClient(app) as client:
        response = client.get("/rerun/")
    assert response.headers.get_list("content-security-policy") == ["script-src 'unsafe-inline'"]
    _common(response.headers)
