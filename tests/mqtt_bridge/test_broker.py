"""The embedded broker does what the safety chain needs of it (issue 13, item 4: what amqtt got
wrong), tested on the Mosquitto `troublemaker up` starts, with its accounts, ACL and limits.

The clients here are bare MQTT 3.1.1 on a socket, so each test decides exactly what a client
sends and when (a paho client would ping, reconnect and add a suffix to its id).
"""

from __future__ import annotations

import socket
import struct
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from mqtt_bridge.access import Account, generate_accounts
from mqtt_bridge.fastsub import FastSubscriber, remaining_length, subscribe_packet
from mqtt_bridge.topics import participant_topic
from tests.mqtt_bridge.helpers import wait_until
from troublemaker.services import EmbeddedBroker, free_port

pytestmark = pytest.mark.broker
FIELD = "brk"


@dataclass(frozen=True)
class Packet:
    kind: int
    flags: int
    body: bytes

    @property
    def topic(self) -> str:
        (n,) = struct.unpack("!H", self.body[:2])
        return self.body[2 : 2 + n].decode()

    @property
    def payload(self) -> bytes:
        (n,) = struct.unpack("!H", self.body[:2])
        return self.body[2 + n + (2 if self.flags & 0x06 else 0) :]


def _utf8(raw: bytes) -> bytes:
    return struct.pack("!H", len(raw)) + raw


def _packet(kind_and_flags: int, body: bytes) -> bytes:
    return bytes([kind_and_flags]) + remaining_length(len(body)) + body


class RawClient:
    """One MQTT 3.1.1 connection; after CONNECT it sends only what the test tells it to."""

    def __init__(
        self,
        port: int,
        client_id: str,
        account: Account | None,
        *,
        keepalive_s: int = 10,
        password: str | None = None,
        will: tuple[str, bytes] | None = None,
    ) -> None:
        flags, payload = 0x02, _utf8(client_id.encode())
        if will is not None:
            flags |= 0x04 | (1 << 3) | 0x20  # a will, QoS 1, retained
            payload += _utf8(will[0].encode()) + _utf8(will[1])
        if account is not None:
            flags |= 0xC0
            payload += _utf8(account.username.encode())
            payload += _utf8((password or account.password).encode())
        body = _utf8(b"MQTT") + bytes([4, flags]) + struct.pack("!H", keepalive_s) + payload
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        self.sock.sendall(_packet(0x10, body))
        self._buf = b""
        connack = self.next_packet(5.0)
        assert connack is not None and connack.kind == 2, connack
        self.return_code = connack.body[1]

    def subscribe(self, topic_filter: str, qos: int = 0) -> None:
        self.sock.sendall(subscribe_packet(1, {topic_filter: qos}))

    def publish(self, topic: str, payload: bytes, *, retain: bool = False) -> None:
        self.sock.sendall(_packet(0x30 | (0x01 if retain else 0), _utf8(topic.encode()) + payload))

    def next_packet(self, timeout_s: float) -> Packet | None:
        """The next packet within ``timeout_s``, or None (also when the broker closed)."""
        deadline = time.monotonic() + timeout_s
        while True:
            packet = self._cut()
            if packet is not None:
                return packet
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            self.sock.settimeout(remaining)
            try:
                chunk = self.sock.recv(65536)
            except TimeoutError:
                return None
            if not chunk:
                return None
            self._buf += chunk

    def packets(self, duration_s: float) -> list[Packet]:
        deadline = time.monotonic() + duration_s
        out = []
        while (packet := self.next_packet(max(0.0, deadline - time.monotonic()))) is not None:
            out.append(packet)
        return out

    def closed_by_broker(self, timeout_s: float) -> bool:
        self.sock.settimeout(timeout_s)
        try:
            return self.sock.recv(1) == b""
        except TimeoutError:
            return False
        except ConnectionResetError:
            return True

    def _cut(self) -> Packet | None:
        buf = self._buf
        if len(buf) < 2:
            return None
        length, shift, i = 0, 0, 1
        while True:
            if i >= len(buf):
                return None
            length |= (buf[i] & 0x7F) << shift
            i += 1
            if not buf[i - 1] & 0x80:
                break
            shift += 7
        if len(buf) < i + length:
            return None
        self._buf = buf[i + length :]
        return Packet(buf[0] >> 4, buf[0] & 0x0F, buf[i : i + length])

    def close(self) -> None:
        self.sock.close()


@pytest.fixture(scope="module")
def accounts() -> dict[str, Account]:
    return {a.username: a for a in generate_accounts(["vut", "t1", "t2"])}


@pytest.fixture(scope="module")
def port(accounts: dict[str, Account], tmp_path_factory: pytest.TempPathFactory) -> Iterator[int]:
    broker = EmbeddedBroker(
        free_port(),
        accounts=list(accounts.values()),
        field_id=FIELD,
        directory=Path(tmp_path_factory.mktemp("broker")) / "mosquitto",
    ).start()
    yield broker.port
    broker.stop()


def test_a_refused_login_with_a_live_clients_id_does_not_cut_it_off(
    port: int, accounts: dict[str, Account]
) -> None:
    got: list[bytes] = []
    victim = FastSubscriber(
        f"mqtt://127.0.0.1:{port}",
        client_id="t1-chassis",
        filters={participant_topic(FIELD, "t1", "cmd"): 1},
        on_publish=lambda topic, payload, received: got.append(payload),
        username="t1",
        password=accounts["t1"].password,
        persistent=True,  # its id exactly as given
    ).start()
    api = RawClient(port, "cloud-api-test", accounts["cloud-api"])
    try:
        for password in ("wrong-password-of-some-length", None):
            impostor = RawClient(
                port, "t1-chassis", accounts["t1"] if password else None, password=password
            )
            assert impostor.return_code in (4, 5)  # bad credentials / not authorised
            assert impostor.closed_by_broker(2.0)
            impostor.close()
        api.publish(participant_topic(FIELD, "t1", "cmd"), b"still here?")
        wait_until(lambda: got == [b"still here?"], timeout_s=3)
        assert victim.reconnects == 0 and victim.connected
    finally:
        api.close()
        victim.stop()


def test_wildcard_subscription_gets_no_retained_message_it_may_not_read(
    port: int, accounts: dict[str, Account]
) -> None:
    t2 = RawClient(port, "t2-status", accounts["t2"])
    api = RawClient(port, "api-retained", accounts["cloud-api"])
    snooper = None
    try:
        t2.publish(participant_topic(FIELD, "t2", "status"), b"t2 secret", retain=True)
        # A retained message t1 may read, so that the wildcard is shown to deliver at all.
        api.publish(participant_topic(FIELD, "t1", "cmd"), b"for t1", retain=True)
        time.sleep(0.3)
        snooper = RawClient(port, "t1-snoop", accounts["t1"])
        snooper.subscribe("#")
        packets = snooper.packets(1.5)
        published = {(p.topic, p.payload) for p in packets if p.kind == 3}
        assert published == {(participant_topic(FIELD, "t1", "cmd"), b"for t1")}
    finally:
        # Clear the retained messages: they would outlive this test in the module's broker.
        t2.publish(participant_topic(FIELD, "t2", "status"), b"", retain=True)
        api.publish(participant_topic(FIELD, "t1", "cmd"), b"", retain=True)
        time.sleep(0.2)
        for client in (t2, api, snooper):
            if client is not None:
                client.close()


def test_a_silent_client_is_dropped_and_its_will_published(
    port: int, accounts: dict[str, Account]
) -> None:
    """MQTT: the broker drops a client silent for 1.5 x its keepalive.  Mosquitto 2.0 (Debian
    12 ships 2.0.11) looks for such clients every 5 s, in whole seconds, so the will may come
    up to 6 s after that (Mosquitto 2.1 checks every second); amqtt never sent it."""
    status = participant_topic(FIELD, "vut", "status")
    watcher = RawClient(port, "api-watch", accounts["cloud-api"])
    watcher.subscribe(status, 1)
    assert watcher.next_packet(2.0) is not None  # SUBACK
    keepalive_s = 1
    silent = RawClient(
        port, "vut-frozen", accounts["vut"], keepalive_s=keepalive_s, will=(status, b"link lost")
    )
    frozen_at = time.monotonic()  # from here it neither reads nor writes
    try:
        will = watcher.next_packet(15.0)
        waited = time.monotonic() - frozen_at
        assert will is not None and will.kind == 3, "the will never came"
        assert will.payload == b"link lost"
        assert 1.5 * keepalive_s <= waited < 1.5 * keepalive_s + 6.5, f"will after {waited:.2f} s"
        assert silent.closed_by_broker(1.0)
    finally:
        silent.close()
        watcher.close()
        cleaner = RawClient(port, "vut-cleaner", accounts["vut"])
        cleaner.publish(status, b"", retain=True)  # the will is retained
        time.sleep(0.1)
        cleaner.close()


def test_clients_connecting_while_messages_flow_cost_no_subscriber_a_message(
    port: int, accounts: dict[str, Account]
) -> None:
    """A run start is a burst of connections while states flow: nothing may go missing."""
    topic = participant_topic(FIELD, "vut", "state")
    got: list[bytes] = []
    subscriber = FastSubscriber(
        f"mqtt://127.0.0.1:{port}",
        client_id="bridge-like",
        filters={topic: 0},
        on_publish=lambda t, payload, received: got.append(payload),
        username="cloud-bridge",
        password=accounts["cloud-bridge"].password,
    ).start()
    publisher = RawClient(port, "vut-publisher", accounts["vut"])
    count = 3000
    churn_errors: list[BaseException] = []
    stop = threading.Event()

    def churn(worker: int) -> None:
        k = 0
        try:
            while not stop.is_set():
                account = accounts[("t1", "t2", "cloud-worker")[k % 3]]
                client = RawClient(port, f"churn-{worker}-{k}", account)
                assert client.return_code == 0
                client.subscribe(f"tm/v1/{FIELD}/#" if k % 2 else f"tm/v1/{FIELD}/+/cmd")
                client.close()
                k += 1
        except BaseException as exc:
            churn_errors.append(exc)

    threads = [threading.Thread(target=churn, args=(w,), daemon=True) for w in range(4)]
    for thread in threads:
        thread.start()
    try:
        for seq in range(count):
            publisher.publish(topic, str(seq).encode())
            if seq % 100 == 99:
                time.sleep(0.01)
        wait_until(lambda: len(got) >= count, timeout_s=10)
    finally:
        stop.set()
        for thread in threads:
            thread.join(5)
        publisher.close()
        subscriber.stop()
    assert not churn_errors, churn_errors[0]
    assert got == [str(seq).encode() for seq in range(count)]
