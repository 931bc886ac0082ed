import asyncio
import time

import pytest

from mqtt_bridge.client import MqttLink
from mqtt_bridge.livefeed import CoalescingLiveHub, fast_subscriber
from mqtt_bridge.protocol import StateMsg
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


async def test_coalesced_frames_reach_every_consumer_in_order() -> None:
    hub = CoalescingLiveHub("field1")
    first, second = hub.subscribe(), hub.subscribe()
    topic = Topic(field="field1", participant="t1", channel="state")
    loop = asyncio.get_running_loop()
    # From another thread, as the MQTT reader does.
    await loop.run_in_executor(
        None, lambda: [hub.on_message(topic, _state("t1", k), 1.7e9 + k) for k in range(500)]
    )
    await asyncio.sleep(0.05)
    for queue in (first, second):
        seqs = [queue.get_nowait()["seq"] for _ in range(queue.qsize())]
        assert seqs == list(range(500))
    assert hub.link("t1").last_seq == 499


async def test_a_slow_consumer_keeps_the_newest_frames() -> None:
    hub = CoalescingLiveHub("field1")
    queue = hub.subscribe()
    topic = Topic(field="field1", participant="t1", channel="state")
    for k in range(2500):
        hub.on_message(topic, _state("t1", k), 1.7e9)
    await asyncio.sleep(0.01)
    seqs = [queue.get_nowait()["seq"] for _ in range(queue.qsize())]
    assert seqs == list(range(500, 2500))


def test_broadcast_after_the_consumer_loop_closed_is_harmless() -> None:
    hub = CoalescingLiveHub("field1")

    async def subscribe_and_leave() -> None:
        hub.subscribe()

    asyncio.run(subscribe_and_leave())
    topic = Topic(field="field1", participant="t1", channel="state")
    hub.on_message(topic, _state("t1", 0), 1.7e9)
    hub.on_message(topic, _state("t1", 1), 1.7e9)
    assert hub.link("t1").last_seq == 1


@pytest.mark.broker
async def test_fast_subscriber_feeds_the_hub(mqtt_url: str, field_id: str) -> None:
    hub = CoalescingLiveHub(field_id)
    queue = hub.subscribe()
    sub = fast_subscriber(hub, mqtt_url).start()
    pub = MqttLink(mqtt_url, client_id="test-pub").connect()
    try:
        for k in range(50):
            pub.publish(participant_topic(field_id, "vut", "state"), _state("vut", k), qos=1)
        pub.publish_raw(participant_topic(field_id, "vut", "state"), b"[]", qos=1)
        frames = [await asyncio.wait_for(queue.get(), 10) for _ in range(50)]
        deadline = time.monotonic() + 5
        while sub.rejected < 1 and time.monotonic() < deadline:
            await asyncio.sleep(0.02)
    finally:
        pub.close()
        sub.stop()
    assert [f["seq"] for f in frames] == list(range(50))
    assert frames[0]["type"] == "state" and frames[0]["participant"] == "vut"
    assert sub.rejected == 1
    (row,) = hub.snapshot(["vut"])
    assert row["lost"] == 0 and row["rate_hz"] > 0
