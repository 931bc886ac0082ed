"""The header's Rerun link during a run, in a real browser against the whole stack: the web
viewer shows the running run on the ``run_time`` timeline with its time cursor moving, and
holds the run's entities (issue 19: it used to show the map and "The recording has no
timeline run_time").

How it is inspected.  The Rerun web viewer draws everything on one WebGL canvas (egui, in
wasm): there is no DOM to query.  Its page (the CLI's ``index.html``) keeps the running app's
``WebHandle`` as ``window._handle``, and the handle answers the Viewer Control API that
Rerun's own ``rerun.experimental.ViewerClient`` speaks to native viewers
(``crates/store/re_protos/proto/rerun/v1alpha1/viewer_control.proto``), protobuf-encoded:
``viewer_state()`` is the viewer's ``GetViewerStateResponse`` (the active recording, every
open recording with its timelines, their ranges and its time cursor) and ``viewer_control``
takes a ``ViewerControlRequest`` (here ``GetRecordingSchema``: the recording's entity paths).
So the checks below read what the viewer in this browser holds and shows, not a copy; the
bytes are decoded with a few lines of protobuf wire format (field numbers from that file)
rather than a generated module, as rerun-sdk ships none for this API.  "No timeline run_time"
is what the viewer says when the active recording lacks the blueprint's timeline: the active
recording having ``run_time``, with a range, is that message's absence.  Independently, the
same gRPC server is read with the SDK (``rerun download`` and ``rerun.chunk.RrdReader``): the
recording's timelines and entity paths, and its name once the run has ended.  Last, the
ended run's ``.rrd`` download (built from Postgres) is dropped onto the viewer, as a person
drops the downloaded file, and the viewer opens it as that run with the whole run on
``run_time``.
"""

from __future__ import annotations

import base64
import time
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

import httpx
import pytest
from playwright.sync_api import Page

from tests.e2e import test_browser
from tests.stack import Stack
from tests.viewers.test_rerun_log import download_stream, rrd_recordings

pytestmark = [pytest.mark.browser, pytest.mark.database, pytest.mark.broker, pytest.mark.slow]
# The stack (with the Rerun viewer on) and a logged-in page: test_browser.py's (the browser:
# conftest.py).
stack = test_browser.stack
page = test_browser.page


# -- protobuf wire format: just enough to read the Viewer Control API's answers ----------------
def _varint(data: bytes, i: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        byte = data[i]
        i += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if byte < 0x80:
            return value, i


def _fields(data: bytes) -> list[tuple[int, int | bytes]]:
    """(field number, value) of one message: varints as int, length-delimited as bytes."""
    out: list[tuple[int, int | bytes]] = []
    i = 0
    while i < len(data):
        key, i = _varint(data, i)
        number, wire = key >> 3, key & 7
        value: int | bytes
        if wire == 0:
            value, i = _varint(data, i)
        elif wire == 2:
            n, i = _varint(data, i)
            value, i = data[i : i + n], i + n
        elif wire in (1, 5):
            size = 8 if wire == 1 else 4
            value, i = data[i : i + size], i + size
        else:
            raise ValueError(f"wire type {wire} in a viewer-control message")
        out.append((number, value))
    return out


def _bytes(data: bytes, number: int) -> list[bytes]:
    return [v for n, v in _fields(data) if n == number and isinstance(v, bytes)]


def _ints(data: bytes, number: int) -> list[int]:
    return [v for n, v in _fields(data) if n == number and isinstance(v, int)]


def _signed(value: int) -> int:
    return value - (1 << 64) if value >= 1 << 63 else value


@dataclass
class Recording:
    store_id: str
    timelines: dict[str, tuple[int, int] | None] = field(default_factory=dict)
    cursor_timeline: str | None = None
    cursor: int | None = None


@dataclass
class ViewerState:
    active: str | None
    recordings: list[Recording]


def _timeline_name(timeline: bytes) -> str:
    return _bytes(timeline, 1)[0].decode()  # common.v1alpha1.Timeline.name


def _time(message: bytes) -> int | None:
    """The first varint of a TimeRange / TimelineTime-like message, signed."""
    values = [v for _, v in _fields(message) if isinstance(v, int)]
    return _signed(values[0]) if values else None


def _recording(data: bytes) -> Recording:
    """ViewerRecording: store_id = 1, timelines = 2 (ViewerTimeline: timeline = 1,
    time_type = 2, time_range = 3 (start = 1, end = 2)), current_time = 3 (TimeCursor:
    timeline = 1, time_type = 2, time = 3)."""
    recording = Recording(store_id=_bytes(data, 1)[0].decode())
    for timeline in _bytes(data, 2):
        span = _bytes(timeline, 3)
        bounds = None
        if span:
            start, end = (
                _signed(v) for v in (_ints(span[0], 1) or [0]) + (_ints(span[0], 2) or [0])
            )
            bounds = (start, end)
        recording.timelines[_timeline_name(_bytes(timeline, 1)[0])] = bounds
    for cursor in _bytes(data, 3):
        names = _bytes(cursor, 1)
        recording.cursor_timeline = _timeline_name(names[0]) if names else None
        times = _bytes(cursor, 3)
        recording.cursor = _time(times[0]) if times else None
    return recording


def viewer_state(viewer: Page) -> ViewerState:
    """GetViewerStateResponse: active_store_id = 2, recordings = 3."""
    raw = bytes(viewer.evaluate("() => Array.from(window._handle.viewer_state())"))
    active = _bytes(raw, 2)
    return ViewerState(
        active=active[0].decode() if active else None,
        recordings=[_recording(r) for r in _bytes(raw, 3)],
    )


# ViewerControlRequest { get_recording_schema (7) { paths_only (4): true } }
SCHEMA_REQUEST = [0x3A, 0x02, 0x20, 0x01]


def viewer_entities(viewer: Page) -> tuple[str, set[str]]:
    """The active recording's store id and entity paths, as its viewer reports them
    (ViewerControlResponse.get_recording_schema = 7: store_id = 1, entities = 2 (path = 1))."""
    raw = bytes(
        viewer.evaluate(
            "async (req) => Array.from(await window._handle.viewer_control(new Uint8Array(req)))",
            SCHEMA_REQUEST,
        )
    )
    (schema,) = _bytes(raw, 7)
    paths = {_bytes(e, 1)[0].decode().lstrip("/") for e in _bytes(schema, 2)}
    return _bytes(schema, 1)[0].decode(), paths


# What a browser does when a file is dropped on the viewer's canvas.
DROP = """(bytes) => {
  const data = new DataTransfer();
  data.items.add(new File([new Uint8Array(bytes)], "run.rrd"));
  const canvas = document.getElementById("the_canvas_id");
  for (const type of ["dragenter", "dragover", "drop"]) {
    const init = { dataTransfer: data, bubbles: true, cancelable: true };
    canvas.dispatchEvent(new DragEvent(type, init));
  }
}"""


def _wait(viewer: Page, what: str, check, timeout_s: float):  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        last = check()
        if last:
            return last
        viewer.wait_for_timeout(500)
    raise AssertionError(f"timed out waiting for {what}; last: {last}")


def test_the_live_viewer_shows_the_running_run_with_a_moving_cursor(
    page: Page, stack: Stack, artifacts: Path, tmp_path: Path
) -> None:
    participants = stack.get("/api/field")["participants"]
    vut = next(p["id"] for p in participants if p["role"] == "vut")
    target = next(p["id"] for p in participants if p["role"] == "target")
    run_id = stack.start_when_armed()
    stack.wait_for("the run to run", lambda: stack.get(f"/api/runs/{run_id}")["state"] == "running")
    link = page.get_by_test_id("viewer-links").get_by_role("link", name="Rerun")
    href = link.get_attribute("href")
    assert href is not None
    with page.context.expect_page() as opened:
        link.click()
    viewer = opened.value
    viewer.set_viewport_size({"width": 960, "height": 640})  # a software rasterizer here
    viewer.wait_for_function("() => window._handle !== undefined", timeout=180_000)
    store = f"Recording:troublemaker:run-{run_id}-live"

    def on_run_time() -> Recording | None:
        state = viewer_state(viewer)
        mine = next((r for r in state.recordings if r.store_id == store), None)
        if state.active != store or mine is None or mine.timelines.get("run_time") is None:
            return None
        return mine if mine.cursor_timeline == "run_time" and mine.cursor is not None else None

    recording = _wait(viewer, f"{store} active on run_time", on_run_time, 180)
    assert {"run_time", "unix_time"} <= set(recording.timelines), recording
    # The cursor follows the live data: it moves forward while the run runs.
    cursors = [recording.cursor]
    deadline = time.monotonic() + 60
    while len(set(cursors)) < 3 and time.monotonic() < deadline:
        viewer.wait_for_timeout(500)
        now = on_run_time()
        if now is not None:
            cursors.append(now.cursor)
    assert len(set(cursors)) >= 3 and cursors == sorted(cursors), cursors
    start, end = recording.timelines["run_time"] or (0, 0)
    assert 0 <= start < end, recording

    active, entities = viewer_entities(viewer)
    assert active == store
    for expected in (
        "world/map/road/0",
        "world/vut",
        f"world/targets/{target}",
        f"plots/speed_mps/{vut}",
        f"links/latency_ms/{target}",
    ):
        assert expected in entities, (expected, sorted(entities))
    # Through CDP: Playwright's own screenshot waits for web fonts the page's policy refuses.
    shot = viewer.context.new_cdp_session(viewer).send("Page.captureScreenshot")
    (artifacts / "e2e-rerun-live.png").write_bytes(base64.b64decode(shot["data"]))

    # The same server read with Rerun's SDK: the run's recording only, on run_time, and named
    # "run <id>" (not "(live)") once it has ended.
    stack.wait_run_end(run_id)
    stream = unquote(href.split("url=", 1)[1])
    rrds = download_stream(stream, tmp_path / "rerun", tmp_path / "download")
    seen = {rid: rec for rrd in rrds for rid, rec in rrd_recordings(rrd).items()}
    assert set(seen) == {f"run-{run_id}-live"}, sorted(seen)
    (held,) = seen.values()
    assert held.name == f"run {run_id}"
    assert {"run_time", "unix_time"} <= held.timelines
    assert {"world/vut", f"plots/speed_mps/{vut}", "world/map/road/0"} <= held.entities

    # A past run on request: its .rrd (built from Postgres), dropped onto the same viewer as a
    # person drops the downloaded file, is opened as run <id> with the whole run on run_time.
    rrd = httpx.get(
        f"{stack.url}/api/runs/{run_id}/recording.rrd", headers=stack.headers, timeout=60
    )
    rrd.raise_for_status()
    viewer.evaluate(DROP, list(rrd.content))

    def past_run() -> Recording | None:
        state = viewer_state(viewer)
        mine = [r for r in state.recordings if r.store_id.endswith(f":run-{run_id}")]
        ready = mine and state.active == mine[0].store_id and mine[0].timelines.get("run_time")
        return mine[0] if ready else None

    past = _wait(viewer, f"run {run_id}'s .rrd in the viewer", past_run, 180)
    first, last = past.timelines["run_time"] or (0, 0)
    run = stack.get(f"/api/runs/{run_id}")
    duration_s = run["ended_at"] - run["started_at"]
    assert 0 <= first < 1e9 and abs(last / 1e9 - duration_s) < 1.0, (past, duration_s)
    viewer.close()
