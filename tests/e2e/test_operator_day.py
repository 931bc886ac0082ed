"""The operator's day at 1280 × 800 in a real browser against the whole stack (issue 19): the
first screen's next step, the signed ψ readout of a target-first run, nothing cropped, one time
format, and the replay's first frame and event markers."""

from __future__ import annotations

import re
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, Page, expect

from db import migrate
from tests.conftest import new_database
from tests.e2e.conftest import logged_in
from tests.stack import Stack, running_stack

pytestmark = [pytest.mark.browser, pytest.mark.database, pytest.mark.broker, pytest.mark.slow]

VIEWPORT = {"width": 1280, "height": 800}
PSI_TARGET_S = -2.0  # the target passes first: its unsigned PET is +2, ψ is −2

# Every visible element inside the viewport's width, and none whose content is wider than its
# box where it clips (overflow other than visible) or is an input: what "cropped" means here.
CROPPED_JS = """() => {
  const vw = document.documentElement.clientWidth;
  const out = [];
  const name = (el) => el.tagName.toLowerCase() + (el.dataset.testid ? `[${el.dataset.testid}]`
    : el.getAttribute("aria-label") ? `[${el.getAttribute("aria-label")}]`
    : typeof el.className === "string" && el.className
      ? "." + el.className.split(" ").join(".") : "");
  for (const el of document.querySelectorAll("body *")) {
    const cs = getComputedStyle(el);
    if (cs.display === "none" || cs.visibility === "hidden") continue;
    const r = el.getBoundingClientRect();
    if (r.width === 0 || r.height === 0) continue;
    if (r.right > vw + 0.5 || r.left < -0.5) out.push(`${name(el)} outside: ${r.left}..${r.right}`);
    const clips = cs.overflowX !== "visible" || el.tagName === "INPUT" || el.tagName === "SELECT";
    if (el.tagName !== "CANVAS" && clips && el.scrollWidth > el.clientWidth + 1)
      out.push(`${name(el)} cropped: ${el.scrollWidth} > ${el.clientWidth}`);
  }
  if (document.documentElement.scrollWidth > vw) out.push("the page scrolls sideways");
  return out;
}"""

# 24 h "HH:MM:SS" is the one time format; a 12 h time ("6:45:30 PM") is another.
TWELVE_HOUR = re.compile(r"\b\d{1,2}:\d{2}(:\d{2})?\s*[AaPp]\.?[Mm]\b")
ISO_TIME = re.compile(r"\b\d{4}-\d{2}-\d{2} \d{2}:\d{2}:\d{2}\b")


@pytest.fixture(scope="module")
def stack(
    postgres_server_url: str, mqtt_url: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Stack]:
    with new_database(postgres_server_url) as url:
        migrate.upgrade(url)
        with running_stack(
            database_url=url,
            mqtt_url=mqtt_url,
            field_id=f"day{uuid.uuid4().hex[:6]}",
            workdir=tmp_path_factory.mktemp("stack"),
        ) as running:
            yield running


@pytest.fixture
def page(browser: Browser, stack: Stack) -> Iterator[Page]:
    # The operator's locale is not the test's: a US locale would default to 12 h times.
    with logged_in(browser, stack.url, viewport=VIEWPORT, locale="en-US") as page:
        yield page


def _not_cropped(page: Page, where: str) -> None:
    page.wait_for_timeout(500)  # a layout pass after the last frame
    cropped = page.evaluate(CROPPED_JS)
    assert cropped == [], f"{where}: {cropped}"
    header = page.locator(".app-header").bounding_box()
    assert header is not None and header["height"] < 70, f"{where}: the header wraps: {header}"


def _one_time_format(page: Page, where: str) -> None:
    text = page.evaluate("() => document.body.innerText")
    assert not TWELVE_HOUR.search(text), (where, TWELVE_HOUR.search(text))


def test_the_day_at_1280_by_800(page: Page, stack: Stack, artifacts: Path) -> None:
    # The first screen tells a newcomer what to do next.
    step = page.get_by_test_id("next-step")
    expect(step).to_contain_text("Nothing is scheduled. Schedule a run")
    _not_cropped(page, "first screen")

    page.locator("select[name=method]").select_option("troublemaker")
    page.get_by_test_id("param-target_pet_s").fill(str(PSI_TARGET_S))
    page.get_by_test_id("schedule").click()
    run_id = int(stack.get("/api/runs")[0]["id"])
    expect(page.get_by_test_id(f"start-{run_id}")).to_be_enabled(timeout=60_000)
    expect(step).to_have_text(f"Run #{run_id} is armed. Press Start.")
    _not_cropped(page, "armed")

    page.get_by_test_id(f"start-{run_id}").click()
    expect(page.get_by_test_id("field-state")).to_contain_text("running", timeout=15_000)
    # The readout is ψ, signed as ψ* is, with the sign in words: a target-first run reads
    # "target first", not an unsigned +2 beside ψ* −2.
    predicted = page.get_by_test_id("predicted-pet")
    expect(predicted).to_have_text(re.compile(r"^-\d+\.\d\d s$"), timeout=30_000)
    expect(page.get_by_test_id("predicted-who")).to_have_text(
        re.compile(r"^target first by \d+\.\d\d s$")
    )
    value = float(predicted.inner_text().split()[0])
    who = page.get_by_test_id("predicted-who").inner_text()
    assert abs(float(who.split()[-2]) - abs(value)) < 0.02, (value, who)
    expect(page.get_by_test_id("requested-pet")).to_contain_text(
        "ψ* -2.00 s: target first by 2.00 s"
    )
    page.wait_for_timeout(2_000)
    _not_cropped(page, "running")
    _one_time_format(page, "running")

    run = stack.wait_run_end(run_id)
    psi = run["result"]["min_predicted_psi_s"]
    assert psi is not None and psi < 0, run["result"]
    # Latest runs never shows it running once it has ended.
    expect(page.get_by_test_id(f"run-{run_id}")).to_contain_text(run["state"], timeout=10_000)

    page.get_by_test_id(f"open-run-{run_id}").click()
    expect(page.get_by_test_id("result-min-predicted-psi")).to_have_text(
        f"{psi:.3f} s (target first by {abs(psi):.3f} s)"
    )
    # The replay's first frame: the map is drawn at 0.00 s, with every participant.
    expect(page.get_by_test_id("replay-time")).to_have_text(re.compile(r"^0\.00 s / "))
    participants = stack.get(f"/api/runs/{run_id}/telemetry")["participants"]
    expect(page.get_by_test_id("replay-map")).to_have_attribute(
        "data-vehicles", str(len(participants)), timeout=20_000
    )
    # The events as markers: on the scrub bar and on both charts, as the API gives them.
    timeline = stack.get(f"/api/runs/{run_id}/events")["events"]
    kinds = {e["kind"] for e in timeline}
    assert {"start", "strategy", "end"} <= kinds, kinds
    started, ended = run["started_at"], run["ended_at"]
    shown = [e for e in timeline if started - 0.5 <= e["at"] <= ended + 0.5]
    marks = page.get_by_test_id("replay-marks").locator("button")
    expect(marks).to_have_count(len(shown))
    for kind in ("start", "strategy", "end"):
        expect(page.get_by_test_id(f"replay-mark-{kind}").first).to_be_visible()
    for chart in ("replay-speed-chart", "replay-pet-chart"):
        expect(page.get_by_test_id(chart)).to_have_attribute("data-markers", str(len(shown)))
    # A marker jumps there.
    page.get_by_test_id("replay-mark-end").first.click()
    expect(page.get_by_test_id("replay-time")).not_to_have_text(re.compile(r"^0\.00 s"))
    page.screenshot(path=str(artifacts / "e2e-day-replay.png"), full_page=True)
    _not_cropped(page, "run page")
    _one_time_format(page, "run page")
    assert ISO_TIME.search(page.evaluate("() => document.body.innerText"))

    page.get_by_test_id("nav-audit").click()
    expect(page.get_by_test_id("audit")).to_be_visible()
    audit = page.get_by_test_id("audit").inner_text()
    assert "(login attempt)" not in audit
    assert re.search(r"\d{4}-\d{2}-\d{2} \d{2}:\d{2}:\d{2}\.\d{3}", audit), audit[:300]
    _one_time_format(page, "audit")
