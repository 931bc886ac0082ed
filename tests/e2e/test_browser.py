"""The command centre in a real browser (Debian chromium through Playwright), against the whole
stack: schedule -> start -> watch -> complete -> replay, the live Rerun viewer of the run, a run
of method troublemaker (the game live, its PET error in the history), an emergency stop during
a run (and the instructor's reset), and the queue, history and audit views."""

from __future__ import annotations

import base64
import re
import time
import uuid
import zipfile
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest
from playwright.sync_api import Browser, Page, expect

from db import migrate
from tests.conftest import new_database
from tests.e2e.conftest import logged_in
from tests.exchange.runs import vertices
from tests.stack import Stack, running_stack
from tests.viewers.test_rerun_log import rrd_entities, stream_entities
from troublemaker.services import free_port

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
            field_id=f"e2e{uuid.uuid4().hex[:6]}",
            workdir=tmp_path_factory.mktemp("stack"),
            extra_env={
                "TM_RERUN_WEB_PORT": str(free_port()),
                "TM_RERUN_GRPC_PORT": str(free_port()),
            },
        ) as running:
            yield running


@pytest.fixture
def page(browser: Browser, stack: Stack) -> Iterator[Page]:
    with logged_in(browser, stack.url, viewport={"width": 1600, "height": 1000}) as page:
        yield page


def _schedule_and_arm(page: Page, stack: Stack) -> int:
    before = {r["id"] for r in stack.get("/api/runs")}
    page.get_by_test_id("schedule").click()
    run_id = stack.wait_for(
        "the scheduled run", lambda: ({r["id"] for r in stack.get("/api/runs")} - before) or None
    )
    (run_id,) = run_id
    expect(page.get_by_test_id(f"start-{run_id}")).to_be_enabled(timeout=60_000)
    return run_id


def test_schedule_start_watch_complete(
    page: Page, stack: Stack, artifacts: Path, tmp_path: Path
) -> None:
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
    _rerun_viewer(page, stack, artifacts, tmp_path)
    _replay(page, stack, run, artifacts)


def _rerun_viewer(page: Page, stack: Stack, artifacts: Path, tmp_path: Path) -> None:
    """The header's Rerun link opens the viewer on the run's live stream, and the viewer talks
    to nobody but the command centre and the loopback stream."""
    link = page.get_by_test_id("viewer-links").get_by_role("link", name=re.compile("Rerun"))
    href = link.get_attribute("href")
    assert href is not None and href.startswith("/rerun/?url=")
    stream = unquote(href.split("url=", 1)[1])
    grpc_origin = stream.replace("rerun+http://", "http://").removesuffix("/proxy")
    # Every request the viewer's tab makes, with how it failed (None: it was answered).
    sent: dict[str, str | None] = {}
    page.context.on("request", lambda r: sent.setdefault(r.url, None))
    page.context.on("requestfailed", lambda r: sent.__setitem__(r.url, r.failure))
    with page.context.expect_page() as opened:
        link.click()
    viewer = opened.value
    expect(viewer.locator("canvas")).to_be_visible(timeout=60_000)
    # The viewer reads the stream over gRPC-web: requests to the stream's own port.
    deadline = time.monotonic() + 60
    while not any(u.startswith(grpc_origin) for u in sent) and time.monotonic() < deadline:
        viewer.wait_for_timeout(200)  # lets Playwright deliver the request events
    assert any(u.startswith(grpc_origin) for u in sent), f"the viewer never read {grpc_origin}"
    viewer.wait_for_timeout(3_000)  # let the viewer draw, for the screenshot
    # Through CDP: Playwright's own screenshot waits for the web fonts the policy refuses.
    shot = viewer.context.new_cdp_session(viewer).send("Page.captureScreenshot")
    (artifacts / "e2e-rerun-viewer.png").write_bytes(base64.b64decode(shot["data"]))
    viewer.close()
    # Rerun's analytics, its release check and web fonts are refused by the page's policy
    # before anything leaves the machine.
    ours = {urlsplit(stack.url).netloc, urlsplit(grpc_origin).netloc}
    foreign = {u: why for u, why in sent.items() if urlsplit(u).netloc not in ours}
    assert all(why and "csp" in why.lower() for why in foreign.values()), foreign
    # What the viewer is shown: the run, as the stream holds it.
    entities = stream_entities(stream, tmp_path / "rerun", tmp_path / "download")
    vut = next(p["id"] for p in stack.get("/api/field")["participants"] if p["role"] == "vut")
    for expected in ("world/map/road/0", "world/vut", f"plots/speed_mps/{vut}"):
        assert expected in entities, (expected, sorted(entities))


def _scrub(page: Page, fraction: float) -> float:
    """Click the replay's timeline at `fraction` of its width; the replayed time, s."""
    slider = page.get_by_test_id("replay-slider")
    box = slider.bounding_box()
    assert box is not None
    slider.click(position={"x": box["width"] * fraction, "y": box["height"] / 2})
    shown = page.get_by_test_id("replay-time").inner_text()  # "12.35 s / 21.50 s"
    at, total = (float(part.split()[0]) for part in shown.split("/"))
    assert abs(at / total - fraction) < 0.08, shown
    return at


def _replay(page: Page, stack: Stack, run: dict, artifacts: Path) -> None:
    """Open the completed run from the runs table, read its result, scrub, download."""
    run_id = run["id"]
    page.get_by_test_id(f"open-run-{run_id}").click()
    expect(page.get_by_test_id(f"run-page-{run_id}")).to_be_visible()
    expect(page.get_by_test_id("run-state")).to_have_text("completed")
    expect(page.get_by_test_id("result-min-pet")).to_have_text(
        f"{run['result']['min_pet_s']:.3f} s"
    )
    expect(page.get_by_test_id("metric-min_pet_s")).to_contain_text("min_pet_s")
    expect(page.get_by_test_id("event-completed")).to_contain_text("by worker")
    expect(page.get_by_test_id("replay-slider")).to_be_visible(timeout=20_000)
    telemetry = stack.get(f"/api/runs/{run_id}/telemetry")
    for pid, series in telemetry["participants"].items():
        expect(page.get_by_test_id("replay-coverage")).to_contain_text(
            f"{pid}: {len(series['t'])} samples"
        )
    # Scrubbing moves the vehicles: the map at 20 % and at 60 % of the run differ.
    replay_map = page.get_by_test_id("replay-map")
    _scrub(page, 0.2)
    page.wait_for_timeout(300)
    early = replay_map.screenshot()
    _scrub(page, 0.6)
    page.wait_for_timeout(300)
    assert replay_map.screenshot() != early, "the replay map did not change when scrubbed"
    page.screenshot(path=str(artifacts / "e2e-replay.png"), full_page=True)
    # Downloads carry the bearer token (fetch + blob), so the browser saves a real file.
    with page.expect_download() as download:
        page.get_by_test_id("download-csv").click()
    assert download.value.suggested_filename == f"run-{run_id}-telemetry.csv"
    header = Path(download.value.path()).read_text().splitlines()[0]
    assert "participant" in header and "speed_mps" in header
    expect(page.get_by_test_id("download-status")).to_contain_text("saved")
    # The run as OpenSCENARIO: its scenario and map, every state of every participant.
    with page.expect_download() as download:
        page.get_by_test_id("download-xosc").click()
    assert download.value.suggested_filename == f"run-{run_id}-openscenario.zip"
    with zipfile.ZipFile(download.value.path()) as archive:
        assert set(archive.namelist()) == {f"run-{run_id}.xosc", "left-turn.xodr", "index.json"}
        back = vertices(archive.read(f"run-{run_id}.xosc"))
    assert {pid: len(v) for pid, v in back.items()} == {
        pid: len(series["t"]) for pid, series in telemetry["participants"].items()
    }


PSI_TARGET_S = 2.0


def test_troublemaker_run_live_and_in_history(
    page: Page, stack: Stack, artifacts: Path, tmp_path: Path
) -> None:
    """Method troublemaker from the form: the live view shows the game (strategy, plan,
    predicted PET against the requested ψ*), the run page what it achieved."""
    page.locator("select[name=method]").select_option("troublemaker")
    page.get_by_test_id("param-target_pet_s").fill(str(PSI_TARGET_S))
    run_id = _schedule_and_arm(page, stack)
    scheduled = stack.get(f"/api/runs/{run_id}")
    assert scheduled["method"] == "troublemaker"
    assert scheduled["params"]["target_pet_s"] == PSI_TARGET_S
    page.get_by_test_id(f"start-{run_id}").click()
    expect(page.get_by_test_id("field-state")).to_contain_text("running", timeout=15_000)
    expect(page.get_by_test_id("strategy")).to_have_text(
        re.compile(r"\b(rush|yield)\b"), timeout=30_000
    )
    expect(page.get_by_test_id("predicted-pet")).to_have_text(re.compile(r"^-?\d+\.\d+ s$"))
    expect(page.get_by_test_id("requested-pet")).to_have_text(
        f" (ψ* {PSI_TARGET_S:.2f} s: VUT first by {PSI_TARGET_S:.2f} s)"
    )
    expect(page.get_by_test_id("risk-gauge")).to_have_attribute("data-risk", re.compile(r"\d"))
    expect(page.get_by_test_id("planner-timing")).to_contain_text(re.compile(r"\d+ ms"))
    expect(page.get_by_test_id("map")).to_have_attribute("data-plans", re.compile(r"^[1-9]"))
    page.wait_for_timeout(3_000)  # lets the charts fill, for the screenshot
    page.screenshot(path=str(artifacts / "e2e-troublemaker-live.png"))

    result = page.get_by_test_id(f"run-result-{run_id}")
    expect(result).to_have_text(re.compile(r"PET -?\d+\.\d+ s"), timeout=90_000)
    run = stack.get(f"/api/runs/{run_id}")
    assert run["state"] == "completed", run["abort_reason"]
    error_s = run["result"]["pet_error_s"]
    assert error_s is not None
    expect(page.get_by_test_id(f"run-pet-error-{run_id}")).to_have_text(f"{error_s:.2f} s")
    page.get_by_test_id(f"open-run-{run_id}").click()
    expect(page.get_by_test_id("run-state")).to_have_text("completed")
    expect(page.get_by_test_id("result-target-pet")).to_have_text(f"{PSI_TARGET_S:.3f} s")
    expect(page.get_by_test_id("result-pet-error")).to_have_text(f"{error_s:.3f} s")
    expect(page.get_by_test_id("result-strategies")).to_contain_text(
        re.compile(r"(rush|yield) \d+")
    )
    expect(page.get_by_test_id("metric-signed_pet_s")).to_contain_text(
        f"{run['result']['signed_pet_s']:.3f}"
    )
    # The replay has the planner's output too: its plan, strategy and predicted PET then.
    frames = stack.get(f"/api/runs/{run_id}/telemetry")["planner"]
    assert len(frames["t1"]["t"]) > 50, {k: len(v["t"]) for k, v in frames.items()}
    expect(page.get_by_test_id("replay-pet-chart")).to_be_visible(timeout=20_000)
    _scrub(page, 0.5)
    expect(page.get_by_test_id("replay-planner")).to_have_text(
        re.compile(
            r"t1: predicted ψ -?\d+\.\d\d s \((VUT|target) first by \d+\.\d\d s\), (rush|yield)"
        )
    )
    expect(page.get_by_test_id("replay-map")).to_have_attribute("data-plans", "1")
    page.screenshot(path=str(artifacts / "e2e-troublemaker-run.png"), full_page=True)
    with page.expect_download() as download:
        page.get_by_test_id("download-rrd").click()
    assert download.value.suggested_filename == f"run-{run_id}.rrd"
    rrd = tmp_path / "run.rrd"
    download.value.save_as(rrd)
    entities = rrd_entities(rrd, tmp_path / "rerun")
    assert {"world/vut", "world/plans/t1", "planner/predicted_pet_s/t1"} <= entities, entities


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
    # The latch holds until an instructor resets it, from the live view.
    expect(page.get_by_test_id("estop-latched")).to_be_visible()
    # Every participant acknowledged it: the header says so, the field panel lists each.
    expect(page.get_by_test_id("estop-progress")).to_have_attribute(
        "data-confirmed", "true", timeout=5_000
    )
    for participant in stack.get("/api/field")["estop"]["participants"]:
        expect(page.get_by_test_id(f"estop-ack-{participant['id']}")).to_contain_text("after")
    page.get_by_test_id("field-reset").click()
    expect(page.get_by_test_id("estop-latched")).to_be_hidden(timeout=10_000)
    stack.wait_for("the latch to clear", lambda: not stack.get("/api/field")["estop_latched"])
    # Reset is not a go: the field holds until an instructor confirms the re-arm.
    expect(page.get_by_test_id("field-hold")).to_be_visible(timeout=10_000)
    page.get_by_test_id("field-confirm").click()
    expect(page.get_by_test_id("field-hold")).to_be_hidden(timeout=10_000)
    assert stack.get("/api/field")["hold_reason"] is None


def test_queue_reorder_history_and_audit(page: Page, stack: Stack, artifacts: Path) -> None:
    before = {r["id"] for r in stack.get("/api/runs")}
    page.get_by_test_id("run-count").fill("3")
    page.get_by_test_id("schedule").click()
    new = stack.wait_for(
        "three scheduled runs",
        lambda: len(ids := {r["id"] for r in stack.get("/api/runs")} - before) == 3 and ids,
    )
    head, *queued = sorted(new)
    # The head of the queue arms; the two behind it can be reordered.
    expect(page.get_by_test_id(f"start-{head}")).to_be_enabled(timeout=60_000)
    expect(page.get_by_test_id(f"down-{queued[0]}")).to_be_enabled()
    page.get_by_test_id(f"down-{queued[0]}").click()
    stack.wait_for(
        "the new queue order",
        lambda: (
            [r["id"] for r in stack.get("/api/queue") if r["state"] == "queued"]
            == [queued[1], queued[0]]
        ),
    )
    rows = page.get_by_test_id(re.compile(r"^queue-run-"))
    expect(rows).to_have_count(3)
    expect(rows.nth(1)).to_have_attribute("data-testid", f"queue-run-{queued[1]}")
    page.screenshot(path=str(artifacts / "e2e-queue-reordered.png"))
    for run_id in (queued[0], queued[1], head):
        page.get_by_test_id(f"cancel-{run_id}").click()
        expect(page.get_by_test_id(f"queue-run-{run_id}")).to_be_hidden(timeout=10_000)

    page.get_by_test_id("nav-history").click()
    page.get_by_test_id("filter-state").select_option("cancelled")
    for run_id in new:
        expect(page.get_by_test_id(f"run-{run_id}")).to_contain_text("cancelled")
    expect(page.get_by_test_id(re.compile(r"^run-\d+$"))).to_have_count(3)

    page.get_by_test_id("nav-audit").click()
    audit = page.get_by_test_id("audit")
    expect(audit).to_contain_text("POST /api/queue/order")
    expect(audit).to_contain_text(f"POST /api/runs/{head}/cancel")
    page.screenshot(path=str(artifacts / "e2e-audit.png"))
