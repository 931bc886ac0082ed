"""A receive-only MQTT 3.1.1 subscriber for the high-rate paths (the bridge, the live stream).

Why not paho: paho reads one packet per ``select`` with four ``recv`` calls and a dozen Python
frames around it, about 30 µs of CPU per message on the 2-core reference machine, which is 60 %
of a core at 20,000 states/s before any decoding.  This client reads the socket in 256 KiB chunks
and cuts the frames out in one loop (a few µs per message).  It does only what a subscriber
needs: CONNECT, SUBSCRIBE, PUBLISH at QoS 0 and 1 (acknowledged), PINGREQ, and reconnects.
Everything that publishes keeps using ``MqttLink`` (paho); this is no general MQTT client.

``on_publish(topic, payload, received)`` runs on this client's thread with the raw bytes and
the local receive time (unix s) of the chunk the frame came in.  Exceptions in it are logged and
counted, never allowed to stop the reader.

Liveness: a PINGREQ goes out every 0.5 s whatever else flows, and a link on which nothing (no
PINGRESP, no packet at all) has arrived for 1 s after a ping is dropped and reconnected: a
frozen broker or a half-open connection is found within 1.5 s, not after a TCP timeout.

For the bridge (``persistent=True, defer_acks=True``): a fixed client id and
``clean_session=False``, so the broker keeps the subscription and queues what arrives while the
subscriber is away; and a QoS 1 message is acknowledged only when the owner says it is safe
(``acknowledge``), so what was received but not yet stored is redelivered after a crash.
"""

from __future__ import annotations

import contextlib
import logging
import select
import socket
import struct
import threading
import time
import uuid
from collections import deque
from collections.abc import Callable

import tenacity

from mqtt_bridge.client import BrokerAddress, LinkError, ThrottledLog, connect_retrying

log = logging.getLogger(__name__)

RawHandler = Callable[[str, bytes, float], None]
"""Called with the topic, the payload bytes and the local receive time (unix s)."""

_RECV_BYTES = 256 * 1024
_CONNACK_CODES = {
    1: "unacceptable protocol version",
    2: "client id rejected",
    3: "server unavailable",
    4: "bad user name or password",
    5: "not authorised",
}


def remaining_length(n: int) -> bytes:
    """MQTT's variable-length encoding of a packet's remaining length (1 to 4 bytes)."""
    out = bytearray()
    while True:
        byte, n = n % 128, n // 128
        out.append(byte | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _utf8(s: str) -> bytes:
    raw = s.encode()
    return struct.pack("!H", len(raw)) + raw


PING_EVERY_S = 0.5
"""A PINGREQ at least this often."""
PONG_TIMEOUT_S = 1.0
"""No packet for this long after a PINGREQ: the link is dead, reconnect."""
SEND_TIMEOUT_S = 5.0
"""A send the broker does not take within this long: the link is dead, reconnect."""


def connect_packet(
    client_id: str,
    keepalive_s: int,
    username: str | None,
    password: str | None,
    *,
    clean_session: bool = True,
) -> bytes:
    flags = 0x02 if clean_session else 0x00
    payload = _utf8(client_id)
    if username:
        flags |= 0x80
        payload += _utf8(username)
        if password:
            flags |= 0x40
            payload += _utf8(password)
    body = _utf8("MQTT") + bytes([4, flags]) + struct.pack("!H", keepalive_s) + payload
    return b"\x10" + remaining_length(len(body)) + body


def subscribe_packet(packet_id: int, filters: dict[str, int]) -> bytes:
    body = struct.pack("!H", packet_id) + b"".join(
        _utf8(f) + bytes([qos]) for f, qos in filters.items()
    )
    return b"\x82" + remaining_length(len(body)) + body


class FastSubscriber:
    """One connection that subscribes ``filters`` (topic filter → QoS 0 or 1) and hands on
    every PUBLISH.  ``start()`` returns once subscribed; reconnects on its own afterwards.

    ``persistent``: ``client_id`` as given (else a random suffix is added) and
    ``clean_session=False``.  ``defer_acks``: QoS 1 messages are acknowledged only through
    ``acknowledge(n)``, once the first ``n`` messages handed to ``on_publish`` (see ``handled``)
    are safe; the broker redelivers the rest when this client reconnects, so the owner must
    tolerate duplicates.
    """

    def __init__(
        self,
        url: str,
        *,
        client_id: str,
        filters: dict[str, int],
        on_publish: RawHandler,
        username: str | None = None,
        password: str | None = None,
        keepalive_s: int = 5,
        persistent: bool = False,
        defer_acks: bool = False,
    ) -> None:
        if any(qos not in (0, 1) for qos in filters.values()):
            raise ValueError("FastSubscriber subscribes at QoS 0 or 1 only")
        self.address = BrokerAddress.from_url(url)
        self.client_id = client_id if persistent else f"{client_id}-{uuid.uuid4().hex[:6]}"
        self.persistent = persistent
        self.defer_acks = defer_acks
        self.filters = dict(filters)
        self.on_publish = on_publish
        self._username = username or self.address.username
        self._password = password or self.address.password
        self.keepalive_s = keepalive_s
        self._stop = threading.Event()
        self._subscribed = threading.Event()
        self._thread: threading.Thread | None = None
        self._sock: socket.socket | None = None
        # Wakes the reader when there are acknowledgements to send (created by start()).
        self._wake: tuple[socket.socket, socket.socket] | None = None
        # (delivery number, packet id) of QoS 1 messages not yet acknowledged, oldest first;
        # only the reader thread touches it.
        self._unacked: deque[tuple[int, bytes]] = deque()
        self._ack_through = 0
        self.handled = 0
        """PUBLISH packets handed to ``on_publish`` whose call has returned (since start)."""
        self.received = 0
        self.handler_errors = 0
        # At 20,000 messages/s a handler bug must not also flood the log with tracebacks.
        self._failures = ThrottledLog(log)
        self.rejected = 0  # for handlers that validate: payloads they refused
        self.reconnects = 0
        self.last_error: str | None = None

    # -- lifecycle -------------------------------------------------------------------------
    def start(self, timeout_s: float = 10.0) -> FastSubscriber:
        """Connect and subscribe; raises ``LinkError`` if that does not happen in time."""
        deadline = time.monotonic() + timeout_s
        sock = connect_retrying(self.address, self._open, timeout_s)
        if self.defer_acks:
            self._wake = socket.socketpair()
            for end in self._wake:
                end.setblocking(False)
        self._thread = threading.Thread(
            target=self._run, args=(sock,), daemon=True, name=f"mqtt-{self.client_id}"
        )
        self._thread.start()
        if not self._subscribed.wait(max(0.1, deadline - time.monotonic())):
            self.stop()
            raise LinkError(f"broker {self.address.host}:{self.address.port} did not SUBACK")
        return self

    def stop(self) -> None:
        self._stop.set()
        sock = self._sock
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.sendall(b"\xe0\x00")  # DISCONNECT
        if self._thread is not None:
            self._thread.join(timeout=5)
        if self._wake is not None:
            for end in self._wake:
                end.close()
            self._wake = None

    @property
    def connected(self) -> bool:
        return self._subscribed.is_set()

    def acknowledge(self, through: int) -> None:
        """The first ``through`` messages handed to ``on_publish`` are safe: acknowledge those
        of them that came at QoS 1 on the current connection (any thread; sent by the reader
        at once).  Only with ``defer_acks``."""
        if not self.defer_acks:
            raise RuntimeError("acknowledge() is for a subscriber with defer_acks=True")
        if through <= self._ack_through:
            return
        self._ack_through = through
        wake = self._wake
        if wake is not None:
            with contextlib.suppress(OSError):  # a full pipe is already a pending wake-up
                wake[1].send(b"\x00")

    # -- the connection --------------------------------------------------------------------
    def _open(self) -> socket.socket:
        sock = socket.create_connection((self.address.host, self.address.port), timeout=5)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        # No SO_RCVBUF: setting it turns off the kernel's receive autotuning (up to tcp_rmem's
        # maximum, 6-32 MiB), which is what rides out a pause of the reader without the
        # broker's per-client queue overflowing (and dropping QoS 0 messages).
        sock.sendall(
            connect_packet(
                self.client_id,
                self.keepalive_s,
                self._username,
                self._password,
                clean_session=not self.persistent,
            )
        )
        connack = b""
        while len(connack) < 4:
            chunk = sock.recv(4 - len(connack))
            if not chunk:
                sock.close()
                raise OSError("broker closed the connection before CONNACK")
            connack += chunk
        if connack[0] != 0x20 or connack[3] != 0:
            sock.close()
            reason = _CONNACK_CODES.get(connack[3], f"code {connack[3]}")
            raise LinkError(f"broker refused the connection: {reason}")
        # Subscribe even when the broker kept our session (CONNACK's session-present flag):
        # the filters may have changed since, and the retained messages it sends again are
        # duplicates the owner already tolerates.
        sock.sendall(subscribe_packet(1, self.filters))
        sock.settimeout(None)
        sock.setblocking(False)
        return sock

    def _run(self, sock: socket.socket | None) -> None:
        while sock is not None and not self._stop.is_set():
            self._sock = sock
            try:
                self._read_loop(sock)
            except (OSError, LinkError) as exc:
                if self._stop.is_set():
                    break
                self.last_error = str(exc)
                log.warning("lost the MQTT broker (%s); reconnecting", exc)
            finally:
                self._subscribed.clear()
                self._sock = None
                sock.close()
            sock = self._reconnect()

    def _reconnect(self) -> socket.socket | None:
        """A new connection, tried again after 0.1 s, doubling up to 2 s, until one is made;
        None once stopped."""
        retrying = tenacity.Retrying(
            retry=tenacity.retry_if_exception_type((OSError, LinkError)),
            wait=tenacity.wait_exponential(multiplier=0.1, max=2.0),
            stop=tenacity.stop_when_event_set(self._stop),
            sleep=self._pause,
            before_sleep=self._note_reconnect_failure,
        )
        try:
            for attempt in retrying:
                with attempt:
                    if self._stop.is_set():  # while waiting to try again
                        return None
                    sock = self._open()
        except tenacity.RetryError:
            return None
        self.reconnects += 1
        return sock

    def _pause(self, seconds: float) -> None:
        self._stop.wait(seconds)

    def _note_reconnect_failure(self, state: tenacity.RetryCallState) -> None:
        error = state.outcome.exception() if state.outcome is not None else None
        self.last_error = str(error)

    def _read_loop(self, sock: socket.socket) -> None:
        buf = b""
        topics: dict[bytes, str] = {}
        # What was not acknowledged on an earlier connection the broker sends again.
        self._unacked.clear()
        unacked = self._unacked
        wake = self._wake[0] if self._wake is not None else None
        watched = [sock] if wake is None else [sock, wake]
        last_ping = time.monotonic()
        waiting_since: float | None = None  # a PINGREQ went out and nothing has come since
        ping_every = min(PING_EVERY_S, self.keepalive_s / 2)
        handler = self.on_publish
        defer = self.defer_acks
        while not self._stop.is_set():
            readable, _, _ = select.select(watched, [], [], 0.1)
            now_mono = time.monotonic()
            # Keepalive counts what *we* send: a subscriber busy receiving QoS 0 sends nothing,
            # so the ping is due whether or not data is waiting.
            if now_mono - last_ping >= ping_every:
                self._send(sock, b"\xc0\x00")  # PINGREQ
                last_ping = now_mono
                if waiting_since is None:
                    waiting_since = now_mono
            if wake is not None and wake in readable:
                with contextlib.suppress(BlockingIOError):
                    wake.recv(4096)
                self._send_deferred_acks(sock)
            if sock not in readable:
                if waiting_since is not None and now_mono - waiting_since > PONG_TIMEOUT_S:
                    raise LinkError(f"no answer from the broker for {PONG_TIMEOUT_S:.0f} s")
                continue
            try:
                chunk = sock.recv(_RECV_BYTES)
            except BlockingIOError:
                continue
            if not chunk:
                raise LinkError("broker closed the connection")
            received = time.time()
            waiting_since = None
            data = buf + chunk if buf else chunk
            end = len(data)
            pos = 0
            acks: list[bytes] = []
            while pos + 2 <= end:
                header = data[pos]
                # Remaining length: 1 to 4 bytes, 7 bits each.
                length = 0
                shift = 0
                i = pos + 1
                while True:
                    if i >= end:
                        length = -1
                        break
                    byte = data[i]
                    length |= (byte & 0x7F) << shift
                    i += 1
                    if not byte & 0x80:
                        break
                    shift += 7
                    if shift > 21:
                        raise LinkError("malformed packet length from the broker")
                if length < 0 or i + length > end:
                    break
                kind = header >> 4
                if kind == 3:  # PUBLISH
                    tlen = (data[i] << 8) | data[i + 1]
                    tstart = i + 2
                    traw = data[tstart : tstart + tlen]
                    topic = topics.get(traw)
                    if topic is None:
                        topic = traw.decode("utf-8", "replace")
                        if len(topics) < 100_000:
                            topics[traw] = topic
                    body = tstart + tlen
                    number = self.handled + 1
                    if header & 0x06:  # QoS 1 (2 is never granted: we subscribe at most 1)
                        packet_id = data[body : body + 2]
                        if defer:
                            unacked.append((number, packet_id))
                        else:
                            acks.append(b"\x40\x02" + packet_id)
                        body += 2
                    self.received += 1
                    try:
                        handler(topic, data[body : i + length], received)
                    except Exception:  # a handler bug must not kill the reader
                        self.handler_errors += 1
                        self._failures.warning(topic, "handler failed on %s", topic, exc_info=True)
                    finally:
                        self.handled = number
                elif kind == 9:  # SUBACK
                    codes = data[i + 2 : i + length]
                    if any(code == 0x80 for code in codes):
                        raise LinkError(f"broker refused the subscription to {list(self.filters)}")
                    self._subscribed.set()
                elif kind == 13:  # PINGRESP
                    pass
                else:
                    log.debug("ignoring MQTT packet type %d", kind)
                pos = i + length
            buf = data[pos:] if pos < end else b""
            if acks:
                self._send(sock, b"".join(acks))
            if defer and unacked and unacked[0][0] <= self._ack_through:
                self._send_deferred_acks(sock)

    def _send_deferred_acks(self, sock: socket.socket) -> None:
        """PUBACK, in order, every QoS 1 message up to ``acknowledge()``'s mark."""
        through, unacked = self._ack_through, self._unacked
        acks = []
        while unacked and unacked[0][0] <= through:
            acks.append(b"\x40\x02" + unacked.popleft()[1])
        if acks:
            self._send(sock, b"".join(acks))

    @staticmethod
    def _send(sock: socket.socket, data: bytes) -> None:
        # Blocking, but bounded: a broker that stops reading must not hang the reader.  Longer
        # than the ping rule, because a busy Mosquitto reads one packet per client per loop and
        # a burst of PUBACKs may wait in its socket buffer for a while; a dead one is found by
        # the ping rule as soon as this returns.
        sock.settimeout(SEND_TIMEOUT_S)
        try:
            sock.sendall(data)
        finally:
            sock.setblocking(False)
