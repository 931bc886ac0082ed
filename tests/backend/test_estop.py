"""The e-stop dispatcher on a real broker: sent → acknowledged per participant, re-sent until
acknowledged, an alarm after 200 ms, participants that appear while latched e-stopped too."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import pytest

from backend.field.estop import ALARM_AFTER_S, Estop, EstopDispatcher
from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import AckMsg, ControlMsg, Message
from mqtt_bridge.topics import Topic, participant_topic
from tests.helpers import wait_for

pytestmark = pytest.mark.broker


@dataclass
class FakeParticipant:
    """A participant that receives its commands and, when ``answering``, acknowledges them."""

    pid: str
    link: MqttLink
    field_id: str
    answering: bool = True
    ok: bool = True
    received: list[ControlMsg] = field(default_factory=list)

    def on_cmd(self, topic: Topic, message: Message, received: float) -> None:
        if not isinstance(message, ControlMsg):
            return
        self.received.append(message)
        if self.answering:
            self.link.publish(
                participant_topic(self.field_id, self.pid, "ack"),
                AckMsg(
                    participant=self.pid,
                    seq=self.link.next_seq(),
                    t=time.time(),
                    cmd_id=message.cmd_id,
                    ok=self.ok,
                    detail=None if self.ok else "brakes unavailable",
                ),
                qos=1,
            )


@pytest.fixture
def links(mqtt_url: str) -> Iterator[list[MqttLink]]:
    made: list[MqttLink] = []
    yield made
    for link in made:
        link.close()


def _participant(
    mqtt_url: str, field_id: str, pid: str, links: list[MqttLink], **kw: bool
) -> FakeParticipant:
    link = MqttLink(mqtt_url, client_id=f"fake-{pid}")
    p = FakeParticipant(pid, link, field_id, **kw)
    link.subscribe(participant_topic(field_id, pid, "cmd"), p.on_cmd, qos=1)
    link.connect()
    links.append(link)
    return p


def _dispatcher(
    mqtt_url: str, field_id: str, links: list[MqttLink], records: list[Estop]
) -> EstopDispatcher:
    link = MqttLink(mqtt_url, client_id="estop-under-test")
    dispatcher = EstopDispatcher(link, field_id, on_record=records.append)
    dispatcher.attach()
    link.connect()
    links.append(link)
    return dispatcher


def test_every_participant_acknowledges_and_the_estop_is_confirmed(
    mqtt_url: str, field_id: str, links: list[MqttLink]
) -> None:
    ps = [_participant(mqtt_url, field_id, pid, links) for pid in ("vut", "t1", "t2")]
    records: list[Estop] = []
    dispatcher = _dispatcher(mqtt_url, field_id, links, records).start()
    try:
        estop = dispatcher.trigger(["vut", "t1", "t2"], actor="o1", role="viewer")
        confirmed = wait_for(
            "the confirmation", lambda: (s := dispatcher.snapshot()) and s.confirmed and s
        )
        assert set(confirmed.participants) == {"vut", "t1", "t2"}
        for p in confirmed.participants.values():
            assert p.acked_at is not None and p.acked_at >= estop.at
        assert confirmed.confirmed_at is not None and confirmed.alarm is None
        for p in ps:
            assert [m.action for m in p.received] == ["estop"]
        # The record was handed on at the start and, confirmed, again.  The first record goes
        # out after the sends' flush (up to 20 ms): acknowledgements that came within it are in
        # it already, so it may be confirmed itself.
        wait_for("the confirmed record", lambda: any(r.confirmed for r in records))
        assert {r.key for r in records} == {estop.key}
        assert records[-1].confirmed
        time.sleep(3 * ALARM_AFTER_S)
        assert dispatcher.snapshot().alarm is None  # type: ignore[union-attr]
    finally:
        dispatcher.stop()


def test_a_silent_participant_is_re_sent_to_and_raises_an_alarm_after_200_ms(
    mqtt_url: str, field_id: str, links: list[MqttLink]
) -> None:
    _participant(mqtt_url, field_id, "t1", links)
    silent = _participant(mqtt_url, field_id, "t2", links, answering=False)
    records: list[Estop] = []
    dispatcher = _dispatcher(mqtt_url, field_id, links, records).start()
    try:
        estop = dispatcher.trigger(["t1", "t2"], actor="o1", role="operator")
        alarmed = wait_for("the alarm", lambda: (s := dispatcher.snapshot()) and s.alarm and s)
        assert time.time() - estop.at >= ALARM_AFTER_S
        assert "t2" in alarmed.alarm and "t1" not in alarmed.alarm
        assert alarmed.participants["t1"].confirmed and not alarmed.confirmed
        assert any(r.alarm for r in records)  # the alarm is recorded too
        # Re-sent with the same cmd_id until it answers.
        wait_for("re-sends", lambda: len(silent.received) >= 3)
        assert len({m.cmd_id for m in silent.received}) == 1
        silent.answering = True
        confirmed = wait_for(
            "the late confirmation", lambda: (s := dispatcher.snapshot()) and s.confirmed and s
        )
        assert confirmed.alarm is None
        # Acknowledged: the dispatcher sends no more (some already sent may still arrive).
        sends = confirmed.participants["t2"].sends
        time.sleep(0.5)
        assert dispatcher.snapshot().participants["t2"].sends == sends  # type: ignore[union-attr]
        assert len(silent.received) <= sends
    finally:
        dispatcher.stop()


def test_a_refusal_is_an_alarm_with_the_participants_reason(
    mqtt_url: str, field_id: str, links: list[MqttLink]
) -> None:
    _participant(mqtt_url, field_id, "t1", links, ok=False)
    dispatcher = _dispatcher(mqtt_url, field_id, links, []).start()
    try:
        dispatcher.trigger(["t1"], actor="o1", role="operator")
        alarmed = wait_for("the alarm", lambda: (s := dispatcher.snapshot()) and s.alarm and s)
        assert "t1 refused it (brakes unavailable)" in alarmed.alarm
        assert not alarmed.confirmed
    finally:
        dispatcher.stop()


def test_a_participant_that_appears_while_latched_is_e_stopped_and_release_ends_resending(
    mqtt_url: str, field_id: str, links: list[MqttLink]
) -> None:
    _participant(mqtt_url, field_id, "t1", links)
    dispatcher = _dispatcher(mqtt_url, field_id, links, []).start()
    try:
        dispatcher.trigger(["t1"], actor="o1", role="operator")
        wait_for("the confirmation", lambda: (s := dispatcher.snapshot()) and s.confirmed)
        late = _participant(mqtt_url, field_id, "t2", links, answering=False)
        assert dispatcher.extend(["t1", "t2"]) == ["t2"]
        assert dispatcher.extend(["t1", "t2"]) == []
        wait_for("the late participant's e-stop", lambda: len(late.received) >= 2)
        assert not dispatcher.snapshot().confirmed  # type: ignore[union-attr]
        dispatcher.release()
        time.sleep(0.3)
        count = len(late.received)
        time.sleep(0.5)
        assert len(late.received) == count
        assert dispatcher.extend(["t3"]) == []  # released: nothing to extend
    finally:
        dispatcher.stop()


def test_trigger_is_safe_from_many_threads(
    mqtt_url: str, field_id: str, links: list[MqttLink]
) -> None:
    p = _participant(mqtt_url, field_id, "t1", links)
    dispatcher = _dispatcher(mqtt_url, field_id, links, []).start()
    try:
        threads = [
            threading.Thread(
                target=dispatcher.trigger, args=(["t1"],), kwargs={"actor": "o1", "role": "viewer"}
            )
            for _ in range(8)
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        wait_for("the last e-stop confirmed", lambda: (s := dispatcher.snapshot()) and s.confirmed)
        wait_for("all eight sent", lambda: len(p.received) >= 8)
    finally:
        dispatcher.stop()
