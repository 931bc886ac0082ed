"""/api/live end to end: the API's fast feed from the broker, the hub, the WebSocket."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient
from pydantic import TypeAdapter
from starlette.websockets import WebSocketDisconnect

from backend.live.frames import FieldFrame, LiveMessage
from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import StateMsg
from mqtt_bridge.topics import participant_topic
from tests.backend.conftest import login

LIVE_MESSAGE: TypeAdapter[Any] = TypeAdapter(LiveMessage)

pytestmark = [pytest.mark.database, pytest.mark.broker]


def _token(client: TestClient) -> str:
    return login(client)["Authorization"].removeprefix("Bearer ")


@contextlib.contextmanager
def _publishing_states(mqtt_url: str, field_id: str, pids: list[str], seq: int) -> Iterator[None]:
    """Publishes one state per participant; the link stays open (QoS 1 in flight) until the
    ``with`` block is done."""
    pub = MqttLink(mqtt_url, client_id="test-live-pub").connect()
    try:
        for pid in pids:
            state = StateMsg(
                participant=pid,
                seq=seq,
                t=time.time(),
                x_m=1.5,
                y_m=-2.0,
                yaw_rad=0.25,
                speed_mps=3.0,
                accel_mps2=0.0,
            )
            pub.publish(participant_topic(field_id, pid, "state"), state, qos=1)
        yield
    finally:
        pub.close()


def _states(frames: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    return {f["participant"]: f for f in frames if f["type"] == "state"}


def test_states_from_the_broker_reach_the_websocket(
    client: TestClient, mqtt_url: str, field_id: str
) -> None:
    pids = ["t1", "t2", "t3"]
    with (
        client.websocket_connect(f"/api/live?token={_token(client)}") as ws,
        _publishing_states(mqtt_url, field_id, pids, seq=4),
    ):
        frames: list[dict[str, Any]] = []
        while len(_states(frames)) < len(pids):
            frames.append(ws.receive_json())
    for frame in frames:
        LIVE_MESSAGE.validate_python(frame)  # every frame is one the schema publishes
    states = _states(frames)
    assert sorted(states) == pids
    assert states["t2"]["x"] == 1.5 and states["t2"]["seq"] == 4 and states["t2"]["t"] > 0


def test_batched_frames_carry_the_same_frames(
    client: TestClient, mqtt_url: str, field_id: str
) -> None:
    pids = ["t1", "t2"]
    with (
        client.websocket_connect(f"/api/live?token={_token(client)}&frames=batch") as ws,
        _publishing_states(mqtt_url, field_id, pids, seq=9),
    ):
        frames: list[dict[str, Any]] = []
        while len(_states(frames)) < len(pids):
            message = ws.receive_json()
            assert message["type"] == "batch" and message["frames"]
            LIVE_MESSAGE.validate_python(message)
            frames += message["frames"]
    assert {pid: f["seq"] for pid, f in _states(frames).items()} == {"t1": 9, "t2": 9}


def test_the_field_frame_is_the_fields_status(client: TestClient) -> None:
    token = _token(client)
    with client.websocket_connect(f"/api/live?token={token}") as ws:
        frame = ws.receive_json()
        while frame["type"] != "field":
            frame = ws.receive_json()
    assert isinstance(LIVE_MESSAGE.validate_python(frame), FieldFrame)
    status = client.get("/api/field", headers={"Authorization": f"Bearer {token}"}).json()
    assert frame["field_id"] == status["field_id"] and frame["state"] == status["state"]


def test_a_bad_token_is_refused(client: TestClient) -> None:
    with (
        pytest.raises(WebSocketDisconnect) as refused,
        client.websocket_connect("/api/live?token=nope") as ws,
    ):
        ws.receive_json()
    assert refused.value.code == 4401
