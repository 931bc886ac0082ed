"""MqttLink: nothing that arrives ends its receive loop, and a link that is not alive is noticed
within a second or so and replaced (issue 13, items 1 and 2, and link liveness)."""

from __future__ import annotations

import json
import logging
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from mqtt_bridge import access
from mqtt_bridge.client import (
    BrokerAddress,
    LinkError,
    MqttLink,
    ThrottledLog,
    connect_retrying,
    liveness_topic,
)
from mqtt_bridge.protocol import ControlMsg, Message, StateMsg
from mqtt_bridge.topics import Topic, all_participants, participant_topic
from tests.mqtt_bridge.helpers import wait_until
from tests.netcut import FreezingProxy

ROOT = Path(__file__).resolve().parents[2]
BOMB = b"[" * 20000 + b"]" * 20000


def _state(field_id: str, seq: int) -> StateMsg:
    return StateMsg(
        participant="t1",
        seq=seq,
        t=time.time(),
        x_m=1.0,
        y_m=2.0,
        yaw_rad=0.0,
        speed_mps=0.0,
        accel_mps2=0.0,
    )


def _lax_states() -> list[bytes]:
    valid = json.loads(_state("f", 1).model_dump_json())
    return [
        json.dumps({**valid, **change}).encode()
        for change in ({"x_m": "10"}, {"seq": True}, {"v": True}, {"seq": 5.0})
    ]


class Inbox:
    def __init__(self) -> None:
        self.messages: list[Message] = []
        self._lock = threading.Lock()

    def __call__(self, topic: Topic, message: Message, received: float) -> None:
        with self._lock:
            self.messages.append(message)

    def seqs(self) -> list[int]:
        with self._lock:
            return [m.seq for m in self.messages]


def test_throttled_log_says_once_per_topic_per_interval(caplog: pytest.LogCaptureFixture) -> None:
    now = [0.0]
    throttled = ThrottledLog(logging.getLogger("test.throttled"), every_s=5.0, clock=lambda: now[0])
    with caplog.at_level(logging.WARNING, logger="test.throttled"):
        for i in range(100):  # 20 Hz for 5 s
            now[0] = i * 0.05
            throttled.warning("a", "rejected on %s", "a")
        throttled.warning("b", "rejected on %s", "b")
        now[0] = 5.0
        throttled.warning("a", "rejected on %s", "a")
    assert [r.getMessage() for r in caplog.records] == [
        "rejected on a",
        "rejected on b",
        "rejected on a (99 more since the last report)",
    ]


@pytest.mark.broker
def test_hostile_payloads_and_a_failing_handler_never_end_the_receive_loop(
    mqtt_url: str, field_id: str, caplog: pytest.LogCaptureFixture
) -> None:
    """Issue 13, items 1 and 2: the bracket bomb killed paho's thread (RecursionError)."""
    topic = participant_topic(field_id, "t1", "state")
    inbox = Inbox()
    calls = {"n": 0}

    def fails_every_other(t: Topic, message: Message, received: float) -> None:
        calls["n"] += 1
        if calls["n"] % 2:
            raise RuntimeError("a handler bug")

    sub = MqttLink(mqtt_url, client_id="test-sub")
    sub.subscribe(topic, inbox, qos=1)
    sub.subscribe(all_participants(field_id, "state"), fails_every_other, qos=1)
    sub.connect()
    pub = MqttLink(mqtt_url, client_id="test-pub").connect()
    try:
        with caplog.at_level(logging.WARNING, logger="mqtt_bridge.client"):
            for round_ in range(10):
                pub.publish_raw(topic, BOMB, qos=1)
                for payload in _lax_states():
                    pub.publish_raw(topic, payload, qos=1)
                pub.publish(topic, _state(field_id, round_), qos=1)
            wait_until(lambda: len(inbox.seqs()) >= 10)
        assert inbox.seqs() == list(range(10))
        assert sub.rejected == 50
        assert sub.handler_errors == 5
        assert sub.connected and sub.liveness_failures == 0
        rejections = [r for r in caplog.records if "rejected message" in r.getMessage()]
        failures = [r for r in caplog.records if "handler failed" in r.getMessage()]
        assert len(rejections) == 1 and len(failures) == 1, "one log line per topic per 5 s"
        assert "nests deeper than 3 levels" in rejections[0].getMessage()
    finally:
        sub.close()
        pub.close()


@pytest.mark.broker
def test_every_link_measures_its_round_trip_even_if_it_only_publishes(mqtt_url: str) -> None:
    link = MqttLink(mqtt_url, client_id="test-publish-only").connect()
    try:
        wait_until(lambda: link.healthy, timeout_s=3)
        assert link.healthy and link.round_trip_s is not None
        assert 0.0 < link.round_trip_s <= link.round_trip_limit_s
    finally:
        link.close()
    assert not link.connected and not link.healthy


@pytest.mark.broker
def test_a_dead_network_thread_is_noticed_and_a_fresh_client_takes_over(
    mqtt_url: str, field_id: str
) -> None:
    """The paho thread of the API died and ``connected`` stayed true; nothing went out after
    20 unacknowledged QoS 1 messages.  Now: noticed within a probe, a fresh client connects,
    and the QoS 1 messages given to the dead one go out on it."""
    cmd = participant_topic(field_id, "t1", "cmd")
    inbox = Inbox()
    observer = MqttLink(mqtt_url, client_id="test-observer")
    observer.subscribe(cmd, inbox, qos=1)
    observer.connect()
    link = MqttLink(mqtt_url, client_id="test-api").connect()
    try:
        wait_until(lambda: link.healthy, timeout_s=3)
        dead_id = link.client_id
        link._client.loop_stop()  # the network thread ends, as an exception would end it
        died_at = time.monotonic()
        for seq in range(30):
            control = ControlMsg(
                participant="t1", seq=seq, t=time.time(), cmd_id=f"c{seq}", action="estop"
            )
            link.publish(cmd, control, qos=1)
        wait_until(lambda: link.liveness_failures > 0, timeout_s=3)
        noticed_s = time.monotonic() - died_at
        assert noticed_s < link.probe_every_s + link.round_trip_limit_s + 0.2
        wait_until(lambda: link.healthy and link.fresh_clients == 1, timeout_s=5)
        assert link.client_id != dead_id
        wait_until(lambda: set(inbox.seqs()) >= set(range(30)), timeout_s=5)
        assert set(inbox.seqs()) >= set(range(30)), "every e-stop given to the dead client"
        assert link.liveness_failures == 1
    finally:
        link.close()
        observer.close()


def _publish_states_while(link: MqttLink, topic: str, first: int, until) -> int:  # type: ignore[no-untyped-def]
    """Publish t1's states at 20 Hz (QoS 1) while ``until()`` is false; the next seq."""
    seq = first
    while not until():
        link.publish(topic, _state("f", seq), qos=1)
        seq += 1
        time.sleep(0.05)
    return seq


@pytest.mark.broker
def test_a_connection_that_carries_nothing_is_not_connected(mqtt_url: str, field_id: str) -> None:
    """The socket stays open and paho's thread runs, but no byte moves (a broker that stopped
    serving the connection, a radio outage under TCP): ``connected`` turns false within ~1.5 s
    and true again once the link carries again; a 3 s outage costs no reconnect, and nothing
    sent meanwhile is lost."""
    topic = participant_topic(field_id, "t1", "state")
    inbox = Inbox()
    observer = MqttLink(mqtt_url, client_id="test-observer")
    observer.subscribe(topic, inbox, qos=1)
    observer.connect()
    proxy = FreezingProxy(mqtt_url).start()
    link = MqttLink(proxy.url, client_id="test-frozen").connect()
    try:
        wait_until(lambda: link.healthy, timeout_s=3)
        proxy.freeze("test-frozen", 3.0)
        frozen_at = time.monotonic()
        seq = _publish_states_while(link, topic, 0, lambda: not link.connected)
        noticed_s = time.monotonic() - frozen_at
        assert noticed_s < link.probe_every_s + link.round_trip_limit_s + 0.3, noticed_s
        assert not link.healthy
        seq = _publish_states_while(link, topic, seq, lambda: time.monotonic() - frozen_at > 3.0)
        wait_until(lambda: link.healthy, timeout_s=5)
        assert link.healthy and link.liveness_failures == 1
        assert link.forced_reconnects == 0 and link.fresh_clients == 0
        wait_until(lambda: len(inbox.seqs()) >= seq, timeout_s=5)
        assert inbox.seqs() == list(range(seq)), "in order, nothing lost, nothing twice"
    finally:
        link.close()
        observer.close()
        proxy.close()


@pytest.mark.broker
def test_flush_waits_for_the_broker_and_is_bounded_when_it_does_not_answer(
    mqtt_url: str, field_id: str
) -> None:
    """What the e-stop's caller waits on before its reply: true once the broker has every QoS 1
    message; false, after no more than the timeout, while the link carries nothing."""
    topic = participant_topic(field_id, "t1", "state")
    inbox = Inbox()
    observer = MqttLink(mqtt_url, client_id="test-flush-observer")
    observer.subscribe(topic, inbox, qos=1)
    observer.connect()
    proxy = FreezingProxy(mqtt_url).start()
    link = MqttLink(proxy.url, client_id="test-flush").connect()
    try:
        wait_until(lambda: link.healthy, timeout_s=3)
        for seq in range(5):
            link.publish(topic, _state(field_id, seq), qos=1)
        assert link.flush(2.0)
        wait_until(lambda: len(inbox.seqs()) == 5, timeout_s=3)
        proxy.freeze("test-flush", 1.0)
        link.publish(topic, _state(field_id, 5), qos=1)
        started = time.monotonic()
        assert not link.flush(0.2)
        assert time.monotonic() - started < 0.5
        wait_until(lambda: link.flush(0.05), timeout_s=5)  # delivered once the link carries
        wait_until(lambda: inbox.seqs() == list(range(6)), timeout_s=3)
    finally:
        link.close()
        observer.close()
        proxy.close()


@pytest.mark.broker
def test_a_connection_silent_for_long_is_reconnected(mqtt_url: str, field_id: str) -> None:
    """No PUBACK for ``reconnect_after_s``: the socket is shut down and paho reconnects, and
    sends again what was not acknowledged; nothing is lost."""
    topic = participant_topic(field_id, "t1", "state")
    inbox = Inbox()
    observer = MqttLink(mqtt_url, client_id="test-observer")
    observer.subscribe(topic, inbox, qos=1)
    observer.connect()
    proxy = FreezingProxy(mqtt_url).start()
    link = MqttLink(proxy.url, client_id="test-silent", reconnect_after_s=2.0).connect()
    try:
        wait_until(lambda: link.healthy, timeout_s=3)
        proxy.freeze("test-silent", 4.0)
        frozen_at = time.monotonic()
        seq = _publish_states_while(link, topic, 0, lambda: time.monotonic() - frozen_at > 4.0)
        assert link.forced_reconnects == 1
        wait_until(lambda: link.healthy, timeout_s=10)
        assert link.healthy and link.fresh_clients == 0
        wait_until(lambda: set(inbox.seqs()) >= set(range(seq)), timeout_s=5)
        assert set(inbox.seqs()) >= set(range(seq)), "nothing sent during the silence was lost"
    finally:
        link.close()
        observer.close()
        proxy.close()


@pytest.mark.broker
def test_a_link_can_end_its_process_instead(mqtt_url: str) -> None:
    """``exit_on_failure``: for processes that `troublemaker up` restarts."""
    script = textwrap.dedent(
        f"""
        import time
        from mqtt_bridge.client import MqttLink
        link = MqttLink({mqtt_url!r}, client_id="test-exit", exit_on_failure=True).connect()
        link._client.loop_stop()
        print("thread stopped", flush=True)
        time.sleep(30)
        """
    )
    process = subprocess.run(
        [sys.executable, "-c", script], cwd=ROOT, capture_output=True, timeout=20, text=True
    )
    assert process.returncode == -15, process.stderr  # SIGTERM: a graceful shutdown
    assert "thread stopped" in process.stdout
    assert "the supervisor restarts this process" in process.stderr


def test_every_account_may_write_its_own_liveness_topic(tmp_path: Path) -> None:
    accounts = access.generate_accounts(["vut", "t1"])
    acl = access.mosquitto_files(accounts, "field1", directory=tmp_path)["acl"]
    for account in accounts:
        topic = liveness_topic(account.username)
        assert topic in access.rules_for(account, "field1").write
        section = acl.split(f"user {account.username}\n", 1)[1].split("\n\n", 1)[0]
        assert f"topic write {topic}" in section.splitlines()
    # Outside the protocol's tree: no receiver of tm/v1/<field>/# ever sees a probe.
    assert not liveness_topic("t1").startswith("tm/v1/")


def test_a_connect_is_retried_while_the_broker_cannot_be_reached() -> None:
    address = BrokerAddress(host="127.0.0.1", port=9)
    attempts: list[int] = []

    def connect() -> str:
        attempts.append(1)
        if len(attempts) < 3:
            raise ConnectionRefusedError("refused")
        return "connected"

    assert connect_retrying(address, connect, timeout_s=10.0) == "connected"
    assert len(attempts) == 3


def test_a_refusal_is_not_retried_and_an_unreachable_broker_gives_up() -> None:
    address = BrokerAddress(host="127.0.0.1", port=9)
    attempts: list[int] = []

    def refused() -> None:
        attempts.append(1)
        raise LinkError("broker refused the connection: not authorised")

    with pytest.raises(LinkError, match=r"no MQTT broker at 127\.0\.0\.1:9: broker refused"):
        connect_retrying(address, refused, timeout_s=10.0)
    assert len(attempts) == 1

    def unreachable() -> None:
        raise ConnectionRefusedError("refused")

    with pytest.raises(LinkError, match=r"no MQTT broker at 127\.0\.0\.1:9: refused"):
        connect_retrying(address, unreachable, timeout_s=0.3)
