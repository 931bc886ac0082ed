"""A campaign scheduled from the browser lands in the queue as runs, and is cancelled from its
page (against the whole stack, as in test_browser.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.e2e import test_browser
from tests.stack import Stack

pytestmark = [pytest.mark.browser, pytest.mark.database, pytest.mark.broker, pytest.mark.slow]
# The stack and a logged-in page: test_browser.py's fixtures (the browser: conftest.py).
stack = test_browser.stack
page = test_browser.page


def test_schedule_a_campaign_and_see_its_runs_queued(
    page: Page, stack: Stack, artifacts: Path
) -> None:
    before = {c["id"] for c in stack.get("/api/campaigns")}
    page.get_by_test_id("nav-campaigns").click()
    page.get_by_test_id("campaign-sampling").select_option("fixed")
    page.get_by_test_id("campaign-pet").fill("-1.5")
    page.get_by_test_id("campaign-runs").fill("2")
    page.get_by_test_id("campaign-seed").fill("4")
    page.get_by_test_id("campaign-start-spread").fill("10")
    page.get_by_test_id("campaign-schedule").click()
    expect(page.get_by_test_id("campaign-message")).to_contain_text("queued", timeout=15_000)

    (cid,) = {c["id"] for c in stack.get("/api/campaigns")} - before
    campaign = stack.get(f"/api/campaigns/{cid}")
    assert campaign["spec"]["sampling"] == "fixed" and campaign["spec"]["pet_s"] == -1.5
    assert campaign["spec"]["start_spread_m"] == 10.0
    offsets = [r["start_offset_m"] for r in campaign["runs"]]
    assert all(0 < abs(o) <= 10.0 for o in offsets), offsets
    run_ids = [r["id"] for r in campaign["runs"]]
    assert len(run_ids) == 2
    expect(page.get_by_test_id(f"campaign-row-{cid}")).to_contain_text("ψ* = -1.50 s")
    page.screenshot(path=str(artifacts / "e2e-campaigns.png"), full_page=True)

    # Both runs are in the field's queue, each with its campaign (ψ* in the tooltip).
    page.get_by_test_id("nav-live").click()
    for run_id in run_ids:
        expect(page.get_by_test_id(f"queue-run-{run_id}")).to_be_visible(timeout=15_000)
        cell = page.get_by_test_id(f"queue-campaign-{run_id}")
        expect(cell).to_have_text(f"C{cid}")
        expect(cell.locator("a")).to_have_attribute("title", f"campaign {cid}, ψ* -1.50 s")
    queued = {r["id"]: r for r in stack.get("/api/queue")}
    assert all(queued[i]["campaign_id"] == cid for i in run_ids)
    page.screenshot(path=str(artifacts / "e2e-campaign-queued.png"))

    # The campaign's page follows its runs; cancelling takes them out of the queue.
    page.goto(f"{stack.url}/#/campaigns/{cid}")
    expect(page.get_by_test_id(f"campaign-page-{cid}")).to_be_visible()
    expect(page.get_by_test_id("campaign-spec")).to_contain_text("starts spread ±10 m")
    for run_id, offset in zip(run_ids, offsets, strict=True):
        row = page.get_by_test_id(f"campaign-run-{run_id}")
        expect(row).to_contain_text("-1.50")
        expect(row).to_contain_text(f"{offset:.1f}")
    expect(page.get_by_test_id("campaign-summary-none")).to_be_visible()
    # Both requests (ψ* = -1.5 s) in one bin of the page's PET histogram; nothing measured yet.
    bar = page.get_by_test_id("pet-histogram-requested")
    expect(bar).to_have_count(1)
    expect(bar).to_have_attribute("data-count", "2")
    expect(bar).to_have_attribute("data-bin", "-1.5")
    expect(page.get_by_test_id("pet-histogram-measured")).to_have_count(0)
    page.get_by_test_id("campaign-cancel").click()
    expect(page.get_by_test_id("campaign-status")).to_have_text("finished", timeout=15_000)
    page.screenshot(path=str(artifacts / "e2e-campaign-cancelled.png"), full_page=True)
    states = {r["id"]: r["state"] for r in stack.get(f"/api/campaigns/{cid}")["runs"]}
    assert states == dict.fromkeys(run_ids, "cancelled")
