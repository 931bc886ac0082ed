"""One run-event path (backend/runs/events.py): a run changed by an API route, by the field
supervisor or by the worker's outbox record reaches the live hub's subscribers as one run
event, after its commit; a listener that lost the database refreshes what it missed."""

from __future__ import annotations

import ast
import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from backend.field.readiness import Tolerances
from backend.field.supervisor import WORKER_CLAIM_S, FieldSupervisor
from backend.live.frames import LiveFrame
from backend.live.hub import LiveHub, encode_frame
from backend.outbox import KINDS
from backend.runs import service as runs
from backend.runs.events import RunEventListener
from backend.runs.records import RunOutcome
from db.outbox import Outbox
from db.session import session_scope
from tests.backend.conftest import login
from tests.helpers import running_run, wait_for
from tests.pgproxy import PgProxy

pytestmark = pytest.mark.database

ROOT = Path(__file__).resolve().parents[2]


class _Hub(LiveHub):
    """A hub that keeps what it is told to broadcast."""

    def __init__(self, field_id: str) -> None:
        super().__init__(field_id)
        self.frames: list[dict[str, Any]] = []
        self._frames_lock = threading.Lock()

    def broadcast(self, frame: LiveFrame) -> None:
        wire = json.loads(encode_frame(frame))  # what a browser would get
        with self._frames_lock:
            self.frames.append(wire)

    def run_frames(self, run_id: int) -> list[dict[str, Any]]:
        with self._frames_lock:
            return [f for f in self.frames if f["type"] == "run" and f["run"]["id"] == run_id]

    def queue_frames(self) -> int:
        with self._frames_lock:
            return sum(f["type"] == "queue" for f in self.frames)


class _Commander:
    """The supervisor's commands, heard by nobody."""

    def control(self, *args: object, **kwargs: object) -> None:
        pass


@pytest.fixture
def hub(field_id: str) -> _Hub:
    return _Hub(field_id)


@pytest.fixture
def listener(database_url: str, field_id: str, hub: _Hub) -> Iterator[RunEventListener]:
    events = RunEventListener(database_url=database_url, field_id=field_id, hub=hub)
    events.start()
    assert events.listening.wait(10), "the listener did not connect"
    yield events
    events.stop()


def _one_run_event(hub: _Hub, run_id: int, state: str) -> dict[str, Any]:
    wait_for(
        f"run {run_id} {state}",
        lambda: any(f["run"]["state"] == state for f in hub.run_frames(run_id)),
        5,
    )
    time.sleep(0.3)  # anything sent twice would be here by now
    told = [f for f in hub.run_frames(run_id) if f["run"]["state"] == state]
    assert len(told) == 1, told
    return told[0]


def _run_frames(ws: Any, run_id: int, until: str) -> tuple[list[dict[str, Any]], int]:
    """The run frames of ``run_id`` up to the first in state ``until``, and the queue frames
    among them; then whatever else comes within 0.3 s."""
    told: list[dict[str, Any]] = []
    queues = 0
    deadline = time.monotonic() + 5
    quiet_from: float | None = None
    while time.monotonic() < (deadline if quiet_from is None else quiet_from + 0.3):
        frame = ws.receive_json()  # a field frame comes every 0.5 s: this never blocks long
        if frame["type"] == "run" and frame["run"]["id"] == run_id:
            told.append(frame["run"])
            if frame["run"]["state"] == until and quiet_from is None:
                quiet_from = time.monotonic()
        queues += frame["type"] == "queue"
    return told, queues


@pytest.mark.broker
def test_a_route_s_change_reaches_the_websocket_as_one_run_event(client: TestClient) -> None:
    headers = login(client)
    assert client.app.state.run_events.listening.wait(10)  # type: ignore[attr-defined]
    with client.websocket_connect(f"/api/live?token={headers['Authorization'][7:]}") as ws:
        created = client.post(
            "/api/runs",
            json={"scenario_key": "left-turn", "method": "baseline", "params": {}},
            headers=headers,
        ).json()
        told, queues = _run_frames(ws, created["id"], until="queued")
        assert told == [created] and queues == 1
        cancelled = client.post(f"/api/runs/{created['id']}/cancel", headers=headers).json()
        told, queues = _run_frames(ws, created["id"], until="cancelled")
        assert told == [cancelled] and queues == 1


def test_a_supervisor_s_abort_reaches_the_hub_as_one_run_event(
    database_url: str, field_id: str, hub: _Hub, listener: RunEventListener
) -> None:
    run_id = running_run(database_url, field_id)
    with session_scope(database_url) as session:
        runs.get_run(session, run_id).started_at = time.time() - 2 * WORKER_CLAIM_S
    supervisor = FieldSupervisor(
        database_url=database_url,
        field_id=field_id,
        hub=hub,
        commander=_Commander(),  # type: ignore[arg-type]
        tolerances=Tolerances(fresh_state_s=0.5, position_m=0.5, yaw_rad=0.1),
    )
    supervisor.tick()
    frame = _one_run_event(hub, run_id, "aborted")
    assert "no solver worker claimed the run" in frame["run"]["abort_reason"]
    assert hub.queue_frames() >= 1


def test_a_worker_s_outcome_from_its_outbox_reaches_the_hub_as_one_run_event(
    database_url: str, field_id: str, hub: _Hub, listener: RunEventListener, tmp_path: Path
) -> None:
    run_id = running_run(database_url, field_id)
    record = RunOutcome(
        run_id=run_id, state="completed", reason="done", result={"min_pet_s": 1.5}, metrics=[]
    )
    with Outbox(database_url=database_url, directory=tmp_path, name="worker", kinds=KINDS) as box:
        box.submit(record)
        assert box.wait_applied(record.key, 10)
    frame = _one_run_event(hub, run_id, "completed")
    assert frame["run"]["result"]["min_pet_s"] == 1.5  # the typed result (RunResultOut)


def test_a_rolled_back_change_is_not_told(
    database_url: str, field_id: str, hub: _Hub, listener: RunEventListener
) -> None:
    run_id = running_run(database_url, field_id)
    wait_for(f"run {run_id}'s frames", lambda: hub.run_frames(run_id), 5)
    with session_scope(database_url) as session:
        runs.transition(session, run_id, "aborted", actor="test", reason="never committed")
        session.rollback()  # nothing of this transaction is kept, its notification included
    time.sleep(0.5)
    assert not [f for f in hub.run_frames(run_id) if f["run"]["state"] == "aborted"]


def test_after_an_outage_the_listener_refreshes_what_it_missed(
    database_url: str, field_id: str, hub: _Hub
) -> None:
    proxy = PgProxy(database_url)
    events = RunEventListener(database_url=proxy.url, field_id=field_id, hub=hub)
    events.start()
    try:
        assert events.listening.wait(10)
        proxy.take_down()
        wait_for("the listener to lose its connection", lambda: not events.listening.is_set(), 30)
        run_id = running_run(database_url, field_id)  # committed while the listener is deaf
        assert not hub.run_frames(run_id)
        proxy.bring_back()
        wait_for("the refresh", lambda: hub.run_frames(run_id), 15)
        assert hub.run_frames(run_id)[-1]["run"]["state"] == "running"
        assert hub.queue_frames() >= 1
    finally:
        events.stop()
        proxy.close()


def test_no_router_commits() -> None:
    """Routes call one service each; whatever must be committed before a reply is committed
    by the request's session or by the service (``backend/runs/workflows.py``)."""
    committing = []
    for path in sorted((ROOT / "backend").rglob("router.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr == "commit":
                committing.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert committing == []
