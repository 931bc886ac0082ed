import contextlib
import itertools
import socket
import threading
import time

import pytest

from mqtt_bridge.client import BrokerAddress, LinkError, MqttLink
from mqtt_bridge.fastsub import FastSubscriber, connect_packet, subscribe_packet
from tests.mqtt_bridge.helpers import wait_until
from troublemaker.services import free_port


def test_packets_follow_mqtt_3_1_1() -> None:
    assert connect_packet("c", 10, None, None) == b"\x10\x0d\x00\x04MQTT\x04\x02\x00\x0a\x00\x01c"
    with_user = connect_packet("c", 10, "u", "p")
    assert with_user[9] == 0xC2 and with_user.endswith(b"\x00\x01u\x00\x01p")
    assert subscribe_packet(1, {"a/#": 1}) == b"\x82\x08\x00\x01\x00\x03a/#\x01"


def test_only_qos_0_and_1() -> None:
    with pytest.raises(ValueError, match="QoS 0 or 1"):
        FastSubscriber("mqtt://127.0.0.1:1", client_id="x", filters={"#": 2}, on_publish=print)


def test_no_broker_is_a_link_error() -> None:
    sub = FastSubscriber(
        f"mqtt://127.0.0.1:{free_port()}", client_id="x", filters={"#": 0}, on_publish=print
    )
    with pytest.raises(LinkError, match="no MQTT broker"):
        sub.start(timeout_s=0.5)


@pytest.mark.broker
def test_receives_in_order_and_survives_handler_errors(mqtt_url: str, field_id: str) -> None:
    got: list[tuple[str, bytes]] = []

    def handler(topic: str, payload: bytes, received: float) -> None:
        assert received > 1e9
        if payload == b"boom":
            raise RuntimeError("handler bug")
        got.append((topic, payload))

    sub = FastSubscriber(
        mqtt_url, client_id="test-fast", filters={f"x/{field_id}/#": 1}, on_publish=handler
    ).start()
    pub = MqttLink(mqtt_url, client_id="test-pub").connect()
    try:
        for k in range(300):
            pub.publish_raw(f"x/{field_id}/{k % 3}", str(k).encode() * (k % 50 + 1), qos=k % 2)
        pub.publish_raw(f"x/{field_id}/z", b"boom", qos=1)
        pub.publish_raw(f"x/{field_id}/big", b"b" * 60_000, qos=1)
        wait_until(lambda: len(got) >= 301)
    finally:
        pub.close()
        sub.stop()
    sent = [str(k).encode() * (k % 50 + 1) for k in range(300)]
    payloads = [p for _, p in got]
    # MQTT keeps order within one QoS level, not across them.
    for qos in (0, 1):
        assert [p for p in payloads if p in sent[qos::2]] == sent[qos::2]
    assert (f"x/{field_id}/big", b"b" * 60_000) in got and len(got) == 301
    assert sub.handler_errors == 1 and sub.received == 302


class DroppingProxy:
    """A TCP proxy to the broker whose connections the test can cut, as a flaky link would."""

    def __init__(self, target: tuple[str, int]) -> None:
        self.target = target
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        self.sockets: list[socket.socket] = []
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            try:
                client, _ = self.server.accept()
            except OSError:
                return
            upstream = socket.create_connection(self.target)
            self.sockets += [client, upstream]
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    @staticmethod
    def _pump(src: socket.socket, dst: socket.socket) -> None:
        with contextlib.suppress(OSError):
            while data := src.recv(65536):
                dst.sendall(data)
        for s in (src, dst):
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)

    def drop(self) -> None:
        for s in self.sockets:
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)

    def close(self) -> None:
        self.drop()
        self.server.close()
        for s in self.sockets:
            s.close()


@pytest.mark.broker
def test_reconnects_after_the_link_drops(mqtt_url: str, field_id: str) -> None:
    address = BrokerAddress.from_url(mqtt_url)
    proxy = DroppingProxy((address.host, address.port))
    got: list[bytes] = []
    sub = FastSubscriber(
        f"mqtt://127.0.0.1:{proxy.port}",
        client_id="test-fast",
        filters={f"r/{field_id}/#": 1},
        on_publish=lambda t, p, r: got.append(p),
    ).start()
    pub = MqttLink(mqtt_url, client_id="test-pub").connect()
    try:
        proxy.drop()
        wait_until(lambda: sub.reconnects >= 1 and sub.connected)
        assert sub.connected and sub.reconnects >= 1
        pub.publish_raw(f"r/{field_id}/1", b"after", qos=1)
        wait_until(lambda: got == [b"after"])
    finally:
        pub.close()
        sub.stop()
        proxy.close()
    assert got == [b"after"]


def test_pings_while_busy_receiving() -> None:
    """Keepalive counts what the client sends: a QoS 0 stream must not starve the PINGREQ."""
    got: list[bytes] = []
    sub = FastSubscriber(
        "mqtt://127.0.0.1:1",
        client_id="x",
        filters={"#": 0},
        on_publish=lambda t, p, r: got.append(p),
        keepalive_s=1,
    )
    client, broker = socket.socketpair()
    client.setblocking(False)
    reader = threading.Thread(target=sub._read_loop, args=(client,), daemon=True)
    reader.start()
    publish = b"\x30\x05\x00\x01a" + b"xy"  # QoS 0 on topic "a", payload "xy"
    from_client = b""
    deadline = time.monotonic() + 2.0
    broker.settimeout(0.005)
    while time.monotonic() < deadline:
        broker.sendall(publish * 20)
        with contextlib.suppress(TimeoutError):
            from_client += broker.recv(100)
    sub._stop.set()
    reader.join(5)
    client.close()
    broker.close()
    assert from_client.count(b"\xc0\x00") >= 2
    assert got and set(got) == {b"xy"}


def test_pings_every_half_second_and_gives_up_on_a_silent_broker() -> None:
    """A broker (or a link) that stops answering is found within 1.5 s, whatever the
    keepalive: PINGREQ every 0.5 s, and nothing back within 1 s of one is a dead link."""
    sub = FastSubscriber(
        "mqtt://127.0.0.1:1", client_id="x", filters={"#": 0}, on_publish=print, keepalive_s=10
    )
    client, broker = socket.socketpair()
    client.setblocking(False)
    failure: list[BaseException] = []

    def read() -> None:
        try:
            sub._read_loop(client)
        except LinkError as exc:
            failure.append(exc)

    started = time.monotonic()
    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    pings: list[float] = []
    broker.settimeout(0.05)
    while reader.is_alive() and time.monotonic() - started < 5.0:
        with contextlib.suppress(TimeoutError):
            pings += [time.monotonic() - started] * broker.recv(100).count(b"\xc0\x00")
    reader.join(1)
    gave_up = time.monotonic() - started
    sub._stop.set()
    client.close()
    broker.close()
    assert failure and "no answer from the broker" in str(failure[0])
    assert 1.0 < gave_up < 1.8, gave_up
    assert pings and pings[0] <= 0.6 and all(b - a <= 0.6 for a, b in itertools.pairwise(pings))


def _forget_session(url: str, client_id: str) -> None:
    """Connect once with a clean session: the broker drops what it kept for ``client_id``."""
    address = BrokerAddress.from_url(url)
    with socket.create_connection((address.host, address.port), timeout=5) as sock:
        sock.sendall(connect_packet(client_id, 5, None, None, clean_session=True))
        assert sock.recv(4)[:2] == b"\x20\x02"
        sock.sendall(b"\xe0\x00")


@pytest.mark.broker
def test_a_persistent_subscriber_gets_what_it_did_not_acknowledge_and_what_it_missed(
    mqtt_url: str, field_id: str
) -> None:
    topic = f"p/{field_id}/x"
    client_id = f"persistent-{field_id}"

    def subscriber(into: list[bytes]) -> FastSubscriber:
        return FastSubscriber(
            mqtt_url,
            client_id=client_id,
            filters={topic: 1},
            on_publish=lambda t, payload, r: into.append(payload),
            persistent=True,
            defer_acks=True,
        ).start()

    first: list[bytes] = []
    sub = subscriber(first)
    pub = MqttLink(mqtt_url, client_id="test-pub").connect()
    try:
        for k in range(10):
            pub.publish_raw(topic, b"%d" % k, qos=1)
        wait_until(lambda: len(first) == 10 and sub.handled == 10)
        sub.acknowledge(4)  # the first four are safe; the broker keeps the other six
        time.sleep(0.3)
        sub.stop()
        for k in range(10, 13):  # while nobody listens: queued for the session
            pub.publish_raw(topic, b"%d" % k, qos=1)
        time.sleep(0.3)
        second: list[bytes] = []
        sub = subscriber(second)
        wait_until(lambda: len(second) >= 9)
        time.sleep(0.3)
    finally:
        pub.close()
        sub.stop()
        _forget_session(mqtt_url, client_id)
    assert first == [b"%d" % k for k in range(10)]
    assert second == [b"%d" % k for k in range(4, 13)]


def test_a_reconnect_backs_off_until_the_broker_is_back_and_ends_when_stopped() -> None:
    sub = FastSubscriber("mqtt://127.0.0.1:1", client_id="x", filters={"#": 0}, on_publish=print)
    pauses: list[float] = []
    sub._pause = pauses.append  # type: ignore[method-assign]
    back = socket.socket()
    outcomes: list[object] = [OSError("refused"), LinkError("not yet"), OSError("refused"), back]

    def connect() -> socket.socket:
        outcome = outcomes.pop(0)
        if isinstance(outcome, Exception):
            raise outcome
        return back

    sub._open = connect  # type: ignore[method-assign]
    try:
        assert sub._reconnect() is back
    finally:
        back.close()
    assert sub.reconnects == 1 and sub.last_error == "refused"
    assert pauses == pytest.approx([0.1, 0.2, 0.4])
    sub._stop.set()
    assert sub._reconnect() is None and sub.reconnects == 1
