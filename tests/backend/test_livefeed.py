"""The live hub's fan-out (backend/live/hub.py) and its fast feed (backend/live/feed.py)."""

import asyncio
import json
import logging
import re
import threading
import time

import pytest
from pydantic import TypeAdapter

from backend.live.feed import fast_subscriber
from backend.live.frames import LiveMessage, PlannerFrame
from backend.live.hub import OTHER_FRAMES_MAX, LiveHub
from backend.runs.schemas import RunOut
from backend.runs.states import RunState
from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import PlannerMsg, StateMsg
from mqtt_bridge.topics import Topic, participant_topic


def _state(pid: str, seq: int) -> StateMsg:
    return StateMsg(
        participant=pid,
        seq=seq,
        t=1.7e9 + seq,
        x_m=seq,
        y_m=0,
        yaw_rad=0,
        speed_mps=1,
        accel_mps2=0,
    )


def _topic(pid: str) -> Topic:
    return Topic(field="field1", participant=pid, channel="state")


def _planner_frame(run_id: int) -> PlannerFrame:
    return {
        "type": "planner",
        "run_id": run_id,
        "participant": "t1",
        "t": 1.7e9,
        "predicted_pet_s": None,
        "strategy": None,
        "plan": [],
        "cycle_ms": None,
        "alarm": None,
    }


async def test_frames_from_another_thread_reach_every_consumer_in_order() -> None:
    hub = LiveHub("field1", roles={"p7": "vut"})
    first, second = hub.subscribe(), hub.subscribe()
    loop = asyncio.get_running_loop()
    # From another thread, as the MQTT reader does: 500 participants, one state each.
    await loop.run_in_executor(
        None,
        lambda: [hub.on_message(_topic(f"p{k}"), _state(f"p{k}", k), 1.7e9) for k in range(500)],
    )
    for consumer in (first, second):
        frames = [json.loads(text) for text in await asyncio.wait_for(consumer.take(), 5)]
        assert [f["participant"] for f in frames] == [f"p{k}" for k in range(500)]
        assert frames[7]["role"] == "vut" and frames[7]["x"] == 7.0 and frames[7]["seq"] == 7
        assert consumer.conflated == 0
    assert hub.link("p499").last_seq == 499


async def test_a_consumer_that_keeps_up_gets_every_state() -> None:
    hub = LiveHub("field1")
    consumer = hub.subscribe()
    got: list[int] = []

    def publish() -> None:
        for k in range(300):
            hub.on_message(_topic("t1"), _state("t1", k), 1.7e9)
            time.sleep(0.002)

    thread = threading.Thread(target=publish)
    thread.start()
    while not got or got[-1] < 299:
        got += [json.loads(text)["seq"] for text in await asyncio.wait_for(consumer.take(), 5)]
    thread.join()
    # Two states that arrive within one take are merged (the newer wins); at this pace that is
    # rare, the order is kept, and the newest always arrives.
    assert got == sorted(set(got)) and got[-1] == 299
    assert len(got) + consumer.conflated == 300 and len(got) > 150


async def test_a_consumer_that_is_behind_gets_each_participants_newest_state() -> None:
    hub = LiveHub("field1")
    consumer = hub.subscribe()
    for k in range(2500):
        hub.on_message(_topic("t1"), _state("t1", k), 1.7e9)
        hub.on_message(_topic("t2"), _state("t2", k), 1.7e9)
    frames = [json.loads(text) for text in consumer.take_nowait()]
    assert [(f["participant"], f["seq"]) for f in frames] == [("t1", 2499), ("t2", 2499)]
    assert consumer.conflated == 2 * 2499 and consumer.offered == 5000
    assert consumer.take_nowait() == []


async def test_other_frames_keep_their_order_and_the_newest() -> None:
    hub = LiveHub("field1")
    consumer = hub.subscribe()
    for k in range(OTHER_FRAMES_MAX + 10):
        hub.broadcast(_planner_frame(run_id=k))
    hub.on_message(_topic("t1"), _state("t1", 0), 1.7e9)
    frames = [json.loads(text) for text in await asyncio.wait_for(consumer.take(), 5)]
    assert [f["run_id"] for f in frames[:-1]] == list(range(10, OTHER_FRAMES_MAX + 10))
    assert frames[-1]["type"] == "state" and consumer.dropped == 10


async def test_take_waits_for_a_frame() -> None:
    hub = LiveHub("field1")
    consumer = hub.subscribe()
    waiting = asyncio.create_task(consumer.take())
    await asyncio.sleep(0.05)
    assert not waiting.done()
    hub.broadcast_to(consumer, {"type": "queue"})
    assert [json.loads(t) for t in await asyncio.wait_for(waiting, 5)] == [{"type": "queue"}]


async def test_what_the_hub_sends_is_the_published_frames() -> None:
    hub = LiveHub("field1", roles={"t1": "target"})
    consumer = hub.subscribe()
    hub.on_message(_topic("t1"), _state("t1", 3), 1.7e9)
    planner = PlannerMsg(participant="t1", seq=0, t=1.7e9, run_id=7, plan_xy=[(1.0, 2.0)])
    hub.on_message(Topic(field="field1", participant=None, channel="planner"), planner, 1.7e9)
    run = RunOut(
        id=7,
        scenario_key="s",
        method="baseline",
        params={"v": 8.0},
        state=RunState.running,
        queue_position=None,
        created_by="op",
        created_at=1.7e9,
        armed_at=1.7e9,
        started_at=1.7e9,
        ended_at=None,
        result=None,
        abort_reason=None,
        campaign_id=None,
        psi_target_s=None,
        weight=None,
        psi_command_s=None,
    )
    hub.broadcast({"type": "run", "run": run})
    hub.broadcast({"type": "queue"})
    texts = await asyncio.wait_for(consumer.take(), 5)
    frames = [TypeAdapter(LiveMessage).validate_json(text) for text in texts]
    assert [f["type"] if isinstance(f, dict) else f.type for f in frames] == [
        "planner",
        "run",
        "queue",
        "state",
    ]
    assert json.loads(texts[0])["plan"] == [[1.0, 2.0]]
    assert json.loads(texts[1])["run"] == json.loads(run.model_dump_json())
    assert json.loads(texts[3])["role"] == "target"


def test_broadcast_after_the_consumer_loop_closed_is_harmless() -> None:
    hub = LiveHub("field1")

    async def subscribe_and_leave() -> None:
        hub.subscribe()

    asyncio.run(subscribe_and_leave())
    hub.on_message(_topic("t1"), _state("t1", 0), 1.7e9)
    hub.on_message(_topic("t1"), _state("t1", 1), 1.7e9)
    assert hub.link("t1").last_seq == 1


def test_an_unsubscribed_consumer_gets_nothing() -> None:
    hub = LiveHub("field1")

    async def main() -> list[str]:
        consumer = hub.subscribe()
        hub.unsubscribe(consumer)
        hub.on_message(_topic("t1"), _state("t1", 0), 1.7e9)
        return consumer.take_nowait()

    assert asyncio.run(main()) == []


@pytest.mark.broker
async def test_fast_subscriber_feeds_the_hub(mqtt_url: str, field_id: str) -> None:
    hub = LiveHub(field_id)
    consumer = hub.subscribe()
    sub = fast_subscriber(hub, mqtt_url).start()
    pub = MqttLink(mqtt_url, client_id="test-pub").connect()
    frames: list[dict] = []
    try:
        for k in range(50):
            pub.publish(participant_topic(field_id, f"p{k}", "state"), _state(f"p{k}", k), qos=1)
        pub.publish_raw(participant_topic(field_id, "vut", "state"), b"[]", qos=1)
        while len(frames) < 50:
            frames += [json.loads(t) for t in await asyncio.wait_for(consumer.take(), 10)]
        deadline = time.monotonic() + 5
        while sub.rejected < 1 and time.monotonic() < deadline:
            await asyncio.sleep(0.02)
    finally:
        pub.close()
        sub.stop()
    assert [f["seq"] for f in frames] == list(range(50))
    assert frames[0]["type"] == "state" and frames[0]["participant"] == "p0"
    assert sub.rejected == 1
    (row,) = hub.snapshot(["p3"])[:1]
    assert row["id"] == "p3" and row["lost"] == 0 and row["rate_hz"] > 0


@pytest.mark.broker
def test_the_live_feed_survives_hostile_payloads_and_a_failing_hub(
    mqtt_url: str, field_id: str, caplog: pytest.LogCaptureFixture
) -> None:
    """Issue 13, item 2: the live feed logged a traceback per message and did not count the
    bracket bomb as rejected.  Now it counts it, once in the log per 5 s, and streams on."""

    class FailingOnce(LiveHub):
        failed = False

        def on_state(self, state, received):  # type: ignore[no-untyped-def]
            if not self.failed:
                self.failed = True
                raise RuntimeError("a hub bug")
            super().on_state(state, received)

    hub = FailingOnce(field_id)
    sub = fast_subscriber(hub, mqtt_url).start()
    pub = MqttLink(mqtt_url, client_id="test-pub").connect()
    topic = participant_topic(field_id, "t1", "state")
    valid = json.loads(_state("t1", 0).model_dump_json())
    lax = [json.dumps({**valid, **c}).encode() for c in ({"x_m": "10"}, {"seq": True})]
    try:
        with caplog.at_level(logging.WARNING, logger="backend.live.feed"):
            for seq in range(20):
                pub.publish_raw(topic, b"[" * 20000 + b"]" * 20000, qos=1)
                for payload in lax:
                    pub.publish_raw(topic, payload, qos=1)
                pub.publish(topic, _state("t1", seq), qos=1)
            deadline = time.monotonic() + 10
            while (link := hub.link("t1")) is None or link.last_seq != 19:
                assert time.monotonic() < deadline, "t1's states stopped reaching the hub"
                time.sleep(0.02)
    finally:
        pub.close()
        sub.stop()
    assert sub.rejected == 60 and sub.handler_errors == 1
    assert hub.link("t1").lost == 0  # type: ignore[union-attr]
    logged = [r.getMessage() for r in caplog.records]
    assert len([m for m in logged if "rejected message" in m]) == 1, logged
    assert len([m for m in logged if "live hub failed" in m]) == 1, logged
    (service,) = [s for s in hub.services() if s["id"] == "live"]
    assert "rejected 60" in service["detail"] and "hub failures 1" in service["detail"]


@pytest.mark.broker
def test_a_watched_links_liveness_is_a_service(mqtt_url: str, field_id: str) -> None:
    hub = LiveHub(field_id)
    link = MqttLink(mqtt_url, client_id="test-watched").connect()
    hub.watch_link("api-link", link)
    try:
        deadline = time.monotonic() + 5
        while not link.healthy and time.monotonic() < deadline:
            time.sleep(0.02)
        (service,) = [s for s in hub.services() if s["id"] == "api-link"]
        assert service["online"] and service["healthy"], service
        assert re.match(r"round trip \d+\.\d ms; 0 liveness failures", service["detail"])
    finally:
        link.close()
    (service,) = [s for s in hub.services() if s["id"] == "api-link"]
    assert not service["online"] and not service["healthy"]
