"""The command centre in a real browser (Debian chromium through Playwright), against the whole
stack: schedule -> start -> watch -> complete, and an emergency stop during a run."""

from __future__ import annotations

import re
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect, sync_playwright

from db import migrate
from tests.conftest import new_database
from tests.stack import Stack, running_stack

pytestmark = [pytest.mark.browser, pytest.mark.database, pytest.mark.broker, pytest.mark.slow]

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]


@pytest.fixture(scope="module")
def stack(
    postgres_server_url: str, mqtt_url: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Stack]:
    with new_database(postgres_server_url) as url:
        migrate.upgrade(url)
        with running_stack(
            database_url=url,
            mqtt_url=mqtt_url,
            field_id=f"e2e{uuid.uuid4().hex[:6]}",
            workdir=tmp_path_factory.mktemp("stack"),
        ) as running:
            yield running


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


@pytest.fixture
def page(browser: Browser, stack: Stack) -> Iterator[Page]:
    context = browser.new_context(viewport={"width": 1600, "height": 1000})
    page = context.new_page()
    page.goto(stack.url)
    page.locator("input[name=username]").fill("admin")
    page.locator("input[name=password]").fill("admin")
    page.get_by_test_id("login-submit").click()
    expect(page.get_by_test_id("schedule")).to_be_visible(timeout=15_000)
    yield page
    context.close()


def _schedule_and_arm(page: Page, stack: Stack) -> int:
    before = {r["id"] for r in stack.get("/api/runs")}
    page.get_by_test_id("schedule").click()
    run_id = stack.wait_for(
        "the scheduled run", lambda: ({r["id"] for r in stack.get("/api/runs")} - before) or None
    )
    (run_id,) = run_id
    expect(page.get_by_test_id(f"start-{run_id}")).to_be_enabled(timeout=60_000)
    return run_id


def test_schedule_start_watch_complete(page: Page, stack: Stack, artifacts: Path) -> None:
    run_id = _schedule_and_arm(page, stack)
    expect(page.get_by_test_id("link-status")).to_have_attribute("data-state", "live")
    page.get_by_test_id(f"start-{run_id}").click()
    expect(page.get_by_test_id("field-state")).to_contain_text("running", timeout=15_000)
    # Live: the map and the chart are drawn while the vehicles move.
    expect(page.get_by_test_id("map")).to_be_visible()
    expect(page.get_by_test_id("speed-chart").locator("canvas").first).to_be_visible()
    page.wait_for_timeout(6_000)
    page.screenshot(path=str(artifacts / "e2e-live-run.png"))
    result = page.get_by_test_id(f"run-result-{run_id}")
    expect(result).to_have_text(re.compile(r"PET -?\d+\.\d+ s"), timeout=90_000)
    page.screenshot(path=str(artifacts / "e2e-run-completed.png"))
    run = stack.get(f"/api/runs/{run_id}")
    assert run["state"] == "completed"
    assert f"{run['result']['min_pet_s']:.2f}" in result.inner_text()


def test_emergency_stop_during_a_run(page: Page, stack: Stack, artifacts: Path) -> None:
    run_id = _schedule_and_arm(page, stack)
    page.get_by_test_id(f"start-{run_id}").click()
    expect(page.get_by_test_id("field-state")).to_contain_text("running", timeout=15_000)
    page.wait_for_timeout(2_000)
    page.get_by_test_id("estop").click()  # one click, no confirmation
    run = stack.wait_for(
        "the e-stop to abort the run",
        lambda: (r := stack.get(f"/api/runs/{run_id}"))["state"] == "aborted" and r,
    )
    assert "emergency stop by admin" in run["abort_reason"]
    expect(page.get_by_test_id("field-state")).to_contain_text("estopped", timeout=10_000)
    # Every participant is told to stop: their status says so.
    stack.wait_for(
        "every participant e-stopped",
        lambda: all(p["mode"] == "estopped" for p in stack.get("/api/field")["participants"]),
    )
    page.screenshot(path=str(artifacts / "e2e-estop.png"))
    stack.post("/api/field/reset")
    stack.wait_for("the latch to clear", lambda: not stack.get("/api/field")["estop_latched"])
