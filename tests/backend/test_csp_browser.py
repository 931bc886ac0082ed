"""The built frontend works under the API's Content-Security-Policy (backend/security.py), in
Debian chromium: log in, the live stream (WebSocket), every view, creating an account; no
violation reported by the page.  Needs the built frontend (`make frontend`)."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import uvicorn
from playwright.sync_api import ConsoleMessage, expect, sync_playwright

from backend.app import create_app
from config.settings import Settings
from troublemaker.services import free_port

pytestmark = [pytest.mark.browser, pytest.mark.database, pytest.mark.broker, pytest.mark.slow]
DIST = Path(__file__).resolve().parents[2] / "frontend" / "dist"
CHROMIUM = "/usr/bin/chromium"
REPORT_VIOLATIONS = """document.addEventListener("securitypolicyviolation", (e) =>
  console.error(`CSP violation: ${e.violatedDirective} ${e.blockedURI}`));"""


@pytest.fixture
def ui_url(settings: Settings) -> Iterator[str]:
    if not (DIST / "index.html").is_file():
        pytest.fail(f"{DIST} has no built frontend: run `make frontend`")
    port = free_port()
    app = create_app(settings.model_copy(update={"frontend_dist": DIST}))
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, name="uvicorn")
    thread.start()
    deadline = time.monotonic() + 60
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline, "the API did not start"
        time.sleep(0.05)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(30)


def test_the_built_ui_runs_under_the_policy(ui_url: str) -> None:
    problems: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"], headless=True)
        try:
            page = browser.new_page()

            def console(message: ConsoleMessage) -> None:
                if "Content Security Policy" in message.text or "CSP" in message.text:
                    problems.append(message.text)

            page.on("console", console)
            page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
            page.add_init_script(REPORT_VIOLATIONS)
            page.goto(ui_url)
            page.locator("input[name=username]").fill("admin")
            page.locator("input[name=password]").fill("admin")
            page.get_by_test_id("login-submit").click()
            # The live stream is a same-origin WebSocket: connect-src 'self' must cover it.
            expect(page.get_by_test_id("link-status")).to_have_attribute(
                "data-state", "live", timeout=15_000
            )
            for view in ("history", "campaigns", "audit", "users", "live"):
                page.get_by_test_id(f"nav-{view}").click()
                page.wait_for_timeout(500)
            page.get_by_test_id("nav-users").click()
            page.get_by_test_id("new-user-name").fill("ivy")
            page.get_by_test_id("new-user-password").fill("ivy-password")
            page.get_by_test_id("new-user-create").click()
            expect(page.get_by_test_id("user-ivy")).to_be_visible()
        finally:
            browser.close()
    assert problems == []
