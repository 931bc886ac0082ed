"""What every browser test shares: one headless chromium per module, and a page logged in as
the admin (the stacks differ per module and stay in each test file)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, expect, sync_playwright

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
def browser() -> Iterator[Browser]:
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


@contextmanager
def logged_in(browser: Browser, url: str, **context: Any) -> Iterator[Page]:
    """A new browser context (``context``: Playwright's options, e.g. viewport, locale) with a
    page on ``url`` logged in as the admin, the schedule panel shown; closed afterwards."""
    ctx = browser.new_context(**context)
    page = ctx.new_page()
    page.goto(url)
    page.locator("input[name=username]").fill("admin")
    page.locator("input[name=password]").fill("admin")
    page.get_by_test_id("login-submit").click()
    expect(page.get_by_test_id("schedule")).to_be_visible(timeout=15_000)
    try:
        yield page
    finally:
        ctx.close()
