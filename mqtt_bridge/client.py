"""One long-lived MQTT connection per process, with reconnects, on paho-mqtt 2.

Handlers run on paho's network thread; they get decoded, validated messages only.  A payload that
fails validation is counted and logged, never passed on (``rejected``).
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from urllib.parse import urlparse

import paho.mqtt.client as mqtt

from mqtt_bridge.protocol import Message, ProtocolError, decode_for_topic, encode
from mqtt_bridge.topics import Topic

log = logging.getLogger(__name__)

Handler = Callable[[Topic, Message, float], None]
"""Called with the parsed topic, the message and the local receive time (unix s)."""


class LinkError(RuntimeError):
    """The broker could not be reached or refused us."""


@dataclass(frozen=True)
class BrokerAddress:
    host: str
    port: int
    username: str | None = None
    password: str | None = None

    @classmethod
    def from_url(cls, url: str) -> BrokerAddress:
        parsed = urlparse(url)
        if parsed.scheme not in ("mqtt", "tcp"):
            raise LinkError(f"MQTT_URL {url!r}: scheme must be mqtt:// (TLS is not supported yet)")
        if not parsed.hostname:
            raise LinkError(f"MQTT_URL {url!r} has no host")
        return cls(
            host=parsed.hostname,
            port=parsed.port or 1883,
            username=parsed.username,
            password=parsed.password,
        )


class MqttLink:
    """A connected client: publish protocol messages and subscribe handlers to topic filters."""

    def __init__(
        self,
        url: str,
        *,
        client_id: str,
        will: tuple[str, Message] | None = None,
        username: str | None = None,
        password: str | None = None,
    ) -> None:
        self.address = BrokerAddress.from_url(url)
        self.client_id = f"{client_id}-{uuid.uuid4().hex[:6]}"
        self._client = mqtt.Client(
            mqtt.CallbackAPIVersion.VERSION2, client_id=self.client_id, clean_session=True
        )
        user = username or self.address.username
        if user:
            self._client.username_pw_set(user, password or self.address.password)
        if will is not None:
            topic, message = will
            self._client.will_set(topic, encode(message), qos=1, retain=True)
        self._client.reconnect_delay_set(min_delay=0.1, max_delay=2.0)
        self._client.on_connect = self._on_connect
        self._client.on_disconnect = self._on_disconnect
        self._client.on_message = self._on_message
        self._subscriptions: dict[str, tuple[int, Handler]] = {}
        self._lock = threading.Lock()
        self._connected = threading.Event()
        self._ever_connected = False
        self._seq = itertools.count()
        self.rejected = 0
        self.on_reconnect: Callable[[], None] | None = None

    # -- lifecycle -------------------------------------------------------------------------
    def connect(self, timeout_s: float = 10.0) -> MqttLink:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self._client.connect(self.address.host, self.address.port, keepalive=5)
                break
            except OSError as exc:
                if time.monotonic() > deadline:
                    raise LinkError(
                        f"no MQTT broker at {self.address.host}:{self.address.port}: {exc}"
                    ) from None
                time.sleep(0.2)
        self._client.loop_start()
        if not self._connected.wait(max(0.1, deadline - time.monotonic())):
            self.close()
            raise LinkError(f"broker {self.address.host}:{self.address.port} did not accept us")
        return self

    def close(self) -> None:
        self._client.disconnect()
        self._client.loop_stop()
        # paho leaves its wake-up socket pair to the garbage collector; close it now.
        self._client._reset_sockets()

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    def next_seq(self) -> int:
        return next(self._seq)

    # -- traffic ---------------------------------------------------------------------------
    def publish(self, topic: str, message: Message, *, qos: int = 0, retain: bool = False) -> None:
        self._client.publish(topic, encode(message), qos=qos, retain=retain)

    def publish_raw(self, topic: str, payload: bytes, *, qos: int = 0) -> None:
        """For tests and fuzzing only: send bytes that may not be a valid message."""
        self._client.publish(topic, payload, qos=qos)

    def subscribe(self, topic_filter: str, handler: Handler, *, qos: int = 0) -> None:
        with self._lock:
            self._subscriptions[topic_filter] = (qos, handler)
        if self.connected:
            self._client.subscribe(topic_filter, qos=qos)

    # -- paho callbacks --------------------------------------------------------------------
    def _on_connect(self, client, userdata, flags, reason_code, properties) -> None:  # type: ignore[no-untyped-def]
        if reason_code.is_failure:
            log.error("broker refused connection: %s", reason_code)
            return
        with self._lock:
            subs = list(self._subscriptions.items())
        for topic_filter, (qos, _) in subs:
            client.subscribe(topic_filter, qos=qos)
        first = not self._ever_connected
        self._ever_connected = True
        self._connected.set()
        if not first and self.on_reconnect is not None:
            self.on_reconnect()

    def _on_disconnect(self, client, userdata, flags, reason_code, properties) -> None:  # type: ignore[no-untyped-def]
        self._connected.clear()
        if reason_code != 0:
            log.warning("lost the MQTT broker (%s); reconnecting", reason_code)

    def _on_message(self, client, userdata, msg: mqtt.MQTTMessage) -> None:  # type: ignore[no-untyped-def]
        received = time.time()
        try:
            topic, message = decode_for_topic(msg.topic, msg.payload)
        except ProtocolError as exc:
            self.rejected += 1
            log.warning("rejected message on %s: %s", msg.topic, exc)
            return
        with self._lock:
            handlers = [
                h
                for f, (_, h) in self._subscriptions.items()
                if mqtt.topic_matches_sub(f, msg.topic)
            ]
        for handler in handlers:
            try:
                handler(topic, message, received)
            except Exception:  # a handler bug must not kill the network thread
                log.exception("handler failed on %s", msg.topic)
