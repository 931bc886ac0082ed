"""The go/no-go in a real browser against the whole stack, arming waiting for the instructor:
the panel shows every participant's checks, the instructor confirms, the run arms; a stop of
one participant from the field table ends the running run; an operator's verdict on the ended
run is saved from its page and reaches the API."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import pytest
from playwright.sync_api import Browser, Page, expect

from db import migrate
from tests.conftest import new_database
from tests.e2e.conftest import logged_in
from tests.stack import Stack, running_stack

pytestmark = [pytest.mark.browser, pytest.mark.database, pytest.mark.broker, pytest.mark.slow]


@pytest.fixture(scope="module")
def stack(
    postgres_server_url: str, mqtt_url: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Stack]:
    with new_database(postgres_server_url) as url:
        migrate.upgrade(url)
        with running_stack(
            database_url=url,
            mqtt_url=mqtt_url,
            field_id=f"gng{uuid.uuid4().hex[:6]}",
            workdir=tmp_path_factory.mktemp("stack"),
            extra_env={"TM_ARM_NEEDS_GO": "1"},  # as a track runs it: arming waits for the go
        ) as running:
            yield running


@pytest.fixture
def page(browser: Browser, stack: Stack) -> Iterator[Page]:
    with logged_in(browser, stack.url, viewport={"width": 1280, "height": 800}) as page:
        yield page


def test_go_nogo_confirm_arm_stop_one_and_judge_the_run(page: Page, stack: Stack) -> None:
    run_id = stack.schedule()
    panel = page.get_by_test_id("gonogo")
    expect(page.get_by_test_id("gonogo-verdict")).to_contain_text(f"for run #{run_id}")
    # Every participant's every check, green once the field has settled (the clock estimate
    # needs two of its 2 s windows).
    for pid in ("vut", "t1"):
        for check in ("online", "rtk_fixed", "fresh", "start_pose", "link", "clock", "geofence"):
            expect(page.get_by_test_id(f"gonogo-{pid}-{check}")).to_be_visible()
    expect(panel).to_have_attribute("data-go", "true", timeout=30_000)
    expect(page.get_by_test_id("gonogo-verdict")).to_contain_text("GO for run")
    # Go, not confirmed: the run does not arm by itself.
    assert stack.get(f"/api/runs/{run_id}")["state"] == "queued"
    expect(page.get_by_test_id("field-panel-reason")).to_contain_text(
        "waiting for an instructor to confirm it"
    )
    page.get_by_test_id("gonogo-confirm").click()
    stack.wait_armed(run_id, timeout_s=10)
    events = stack.get(f"/api/runs/{run_id}")["events"]
    assert "go/no-go confirmed by admin" in (events[-1]["reason"] or "")

    # Running: the field table's stop of one participant ends the run safely.
    stack.post(f"/api/runs/{run_id}/start")
    stack.wait_for("the run to run", lambda: stack.get(f"/api/runs/{run_id}")["state"] == "running")
    page.get_by_test_id("stop-t1").click()
    ended = stack.wait_run_end(run_id, timeout_s=15)
    assert ended["state"] == "aborted" and "t1 stopped by admin" in (ended["abort_reason"] or "")
    assert not stack.get("/api/field")["estop_latched"]  # a stop, not an emergency
    audit = [(e["method"], e["path"]) for e in stack.get("/api/audit")]
    assert ("POST", f"/api/field/gonogo/{run_id}/confirm") in audit
    assert ("POST", "/api/field/participants/t1/stop") in audit

    # The verdict, from the run's page.
    page.goto(f"{stack.url}/#/runs/{run_id}")
    verdict = page.get_by_test_id("run-verdict")
    expect(verdict).to_contain_text("Not judged yet.")
    page.get_by_test_id("verdict-fail").check()
    page.get_by_test_id("verdict-comment").fill("stopped t1: it drifted towards the kerb")
    page.get_by_test_id("verdict-save").click()
    expect(page.get_by_test_id("verdict-status")).to_have_text("saved: fail (admin)")
    stored = stack.get(f"/api/runs/{run_id}")
    assert (stored["verdict"], stored["verdict_comment"]) == (
        "fail", "stopped t1: it drifted towards the kerb"
    )  # fmt: skip
    expect(page.get_by_test_id("run-verdict-stored")).to_contain_text(
        "fail: stopped t1: it drifted towards the kerb — admin", timeout=5_000
    )
