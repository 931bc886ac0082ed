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
from collections.abc import Callable

from mqtt_bridge.client import BrokerAddress, LinkError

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


def connect_packet(
    client_id: str, keepalive_s: int, username: str | None, password: str | None
) -> bytes:
    flags = 0x02  # clean session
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
    every PUBLISH.  ``start()`` returns once subscribed; reconnects on its own afterwards."""

    def __init__(
        self,
        url: str,
        *,
        client_id: str,
        filters: dict[str, int],
        on_publish: RawHandler,
        username: str | None = None,
        password: str | None = None,
        keepalive_s: int = 10,
    ) -> None:
        if any(qos not in (0, 1) for qos in filters.values()):
            raise ValueError("FastSubscriber subscribes at QoS 0 or 1 only")
        self.address = BrokerAddress.from_url(url)
        self.client_id = f"{client_id}-{uuid.uuid4().hex[:6]}"
        self.filters = dict(filters)
        self.on_publish = on_publish
        self._username = username or self.address.username
        self._password = password or self.address.password
        self.keepalive_s = keepalive_s
        self._stop = threading.Event()
        self._subscribed = threading.Event()
        self._thread: threading.Thread | None = None
        self._sock: socket.socket | None = None
        self.received = 0
        self.handler_errors = 0
        self.rejected = 0  # for handlers that validate: payloads they refused
        self.reconnects = 0
        self.last_error: str | None = None

    # -- lifecycle -------------------------------------------------------------------------
    def start(self, timeout_s: float = 10.0) -> FastSubscriber:
        """Connect and subscribe; raises ``LinkError`` if that does not happen in time."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                sock = self._open()
                break
            except (OSError, LinkError) as exc:
                if isinstance(exc, LinkError) or time.monotonic() > deadline:
                    raise LinkError(
                        f"no MQTT broker at {self.address.host}:{self.address.port}: {exc}"
                    ) from None
                time.sleep(0.2)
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

    @property
    def connected(self) -> bool:
        return self._subscribed.is_set()

    # -- the connection --------------------------------------------------------------------
    def _open(self) -> socket.socket:
        sock = socket.create_connection((self.address.host, self.address.port), timeout=5)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        # No SO_RCVBUF: setting it turns off the kernel's receive autotuning (up to tcp_rmem's
        # maximum, 6-32 MiB), which is what rides out a pause of the reader without the
        # broker's per-client queue overflowing (and dropping QoS 0 messages).
        sock.sendall(
            connect_packet(self.client_id, self.keepalive_s, self._username, self._password)
        )
        connack = b""
        while len(connack) < 4:
            chunk = sock.recv(4 - len(connack))
            if not chunk:
                raise OSError("broker closed the connection before CONNACK")
            connack += chunk
        if connack[0] != 0x20 or connack[3] != 0:
            sock.close()
            reason = _CONNACK_CODES.get(connack[3], f"code {connack[3]}")
            raise LinkError(f"broker refused the connection: {reason}")
        sock.sendall(subscribe_packet(1, self.filters))
        sock.settimeout(None)
        sock.setblocking(False)
        return sock

    def _run(self, sock: socket.socket) -> None:
        delay = 0.1
        while not self._stop.is_set():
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
            while not self._stop.is_set():
                try:
                    sock = self._open()
                    self.reconnects += 1
                    delay = 0.1
                    break
                except (OSError, LinkError) as exc:
                    self.last_error = str(exc)
                    self._stop.wait(delay)
                    delay = min(2.0, delay * 2)

    def _read_loop(self, sock: socket.socket) -> None:
        buf = b""
        topics: dict[bytes, str] = {}
        last_rx = last_tx = time.monotonic()
        ping_every = self.keepalive_s / 2
        handler = self.on_publish
        while not self._stop.is_set():
            readable, _, _ = select.select([sock], [], [], 0.25)
            now_mono = time.monotonic()
            # Keepalive counts what *we* send: a subscriber busy receiving QoS 0 sends nothing,
            # so the ping is due whether or not data is waiting.
            if now_mono - last_tx > ping_every:
                self._send(sock, b"\xc0\x00")  # PINGREQ
                last_tx = now_mono
            if not readable:
                if now_mono - last_rx > 1.5 * self.keepalive_s:
                    raise LinkError(f"no packet from the broker for {1.5 * self.keepalive_s} s")
                continue
            try:
                chunk = sock.recv(_RECV_BYTES)
            except BlockingIOError:
                continue
            if not chunk:
                raise LinkError("broker closed the connection")
            received = time.time()
            last_rx = now_mono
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
                    if header & 0x06:  # QoS 1 (2 is never granted: we subscribe at most 1)
                        acks.append(b"\x40\x02" + data[body : body + 2])
                        body += 2
                    self.received += 1
                    try:
                        handler(topic, data[body : i + length], received)
                    except Exception:  # a handler bug must not kill the reader
                        self.handler_errors += 1
                        log.exception("handler failed on %s", topic)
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
                last_tx = now_mono

    @staticmethod
    def _send(sock: socket.socket, data: bytes) -> None:
        sock.setblocking(True)
        try:
            sock.sendall(data)
        finally:
            sock.setblocking(False)
