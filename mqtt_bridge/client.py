"""One long-lived MQTT connection per process, with reconnects and a liveness check, on paho-mqtt 2.

Receiving
    Handlers run on paho's network thread; they get decoded, validated messages only.  Nothing
    that arrives may end that thread (a payload that made ``json.loads`` raise ``RecursionError``
    once did, silently: issue 13, item 1).  A payload the codec refuses, or any exception while
    decoding it, is counted in ``rejected``; an exception in a handler in ``handler_errors``; each
    is logged at most once per topic per ``LOG_EVERY_S`` with the number not logged since, not a
    traceback per message at 20 Hz; then the next message is handled as usual.

Liveness
    paho's "connected" only says that no error was seen.  A dead network thread, or a broker that
    keeps a connection open but no longer serves it, leaves it true while nothing goes out: paho
    writes at most 20 QoS 1 messages without their PUBACK, then queues the rest in memory.  So
    every link checks itself every ``PROBE_EVERY_S``:

    - paho's network thread is running (``Client._thread``: paho has no public accessor; it
      sets it to None when the thread ends), and
    - a QoS 1 PUBLISH of an empty payload on ``liveness_topic`` (no subscriber; the ACL lets each
      account write its own, ``access.rules_for``) is acknowledged within ``ROUND_TRIP_LIMIT_S``.

    Why a QoS 1 PUBACK and not PINGREQ/PINGRESP: the PUBACK goes the very way an e-stop goes —
    the same in-flight window (a full one delays the probe as it delays the e-stop), the same
    socket, the broker's publish path and its ACL check — and it proves that paho's thread reads
    what comes back.  A PINGRESP proves less (a broker answers pings on a connection whose
    publishes it no longer handles), paho sends PINGREQ only when idle, exposes neither the time
    nor a way to ask for one.  It costs a ~30-byte PUBLISH and a 4-byte PUBACK per 0.5 s.
    The probe is published whatever the link otherwise does, so a publish-only link (the API's
    command link, the e-stop link) is checked like any other.

    When the check fails, ``connected`` is false at once (true again with the next PUBACK), and
    either the process exits (``exit_on_failure``, for processes that ``troublemaker up``
    restarts) or the link reconnects:

    - paho's thread died: a fresh paho client (a new thread, socket and client id) takes over
      at once, and QoS 1 messages given to the dead one in the last ``RESEND_WINDOW_S`` and not
      acknowledged are published again on it (at least once: a receiver may see one twice);
    - paho's thread runs but nothing comes back: after ``reconnect_after_s`` (5 s, the
      keepalive) without a PUBACK, its socket is shut down and paho reconnects on its own,
      sending again, in order, every QoS 1 message not acknowledged.  Not sooner: while the
      network is out a new connection cannot get through either, and cutting a TCP connection
      that survives the outage would throw away what it holds (tests/integration/test_link_drop).

    ``round_trip_s`` is the last measured PUBACK round trip; ``healthy`` says that one within
    the limit was measured lately.
"""

from __future__ import annotations

import collections
import contextlib
import itertools
import logging
import math
import os
import signal
import socket
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar
from urllib.parse import urlparse

import paho.mqtt.client as mqtt
import tenacity

from mqtt_bridge.protocol import Message, ProtocolError, decode_for_topic, encode
from mqtt_bridge.topics import Topic

log = logging.getLogger(__name__)
T = TypeVar("T")

Handler = Callable[[Topic, Message, float], None]
"""Called with the parsed topic, the message and the local receive time (unix s)."""

LOG_EVERY_S = 5.0
PROBE_EVERY_S = 0.5
ROUND_TRIP_LIMIT_S = 1.0
RECONNECT_AFTER_S = 5.0
RESEND_WINDOW_S = 5.0
KEEPALIVE_S = 5
CONNECT_RETRY_S = 0.2
EXIT_GRACE_S = 10.0
_LIVENESS_ROOT = "tm/liveness"


def liveness_topic(name: str) -> str:
    """The topic a link probes the broker on: its MQTT user name (or, on a broker without
    accounts, its client id).  Outside ``tm/v1/``, so no receiver of the protocol sees it."""
    return f"{_LIVENESS_ROOT}/{name}"


class LinkError(RuntimeError):
    """The broker could not be reached or refused us."""


def connect_retrying(address: BrokerAddress, connect: Callable[[], T], timeout_s: float) -> T:
    """``connect()``, tried again every ``CONNECT_RETRY_S`` while the broker cannot be reached
    (an ``OSError``: not listening yet, restarting), for up to ``timeout_s``.  Raises
    ``LinkError`` then, or at once if ``connect`` raises one (the broker refused us)."""
    retrying = tenacity.Retrying(
        retry=tenacity.retry_if_exception_type(OSError),
        stop=tenacity.stop_after_delay(timeout_s),
        wait=tenacity.wait_fixed(CONNECT_RETRY_S),
        reraise=True,
    )
    try:
        return retrying(connect)
    except (OSError, LinkError) as exc:
        raise LinkError(f"no MQTT broker at {address.host}:{address.port}: {exc}") from None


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


class ThrottledLog:
    """A recurring problem logged at most once per key (a topic) per ``every_s``, saying how
    many were not logged since; thread-safe.  ``exc_info`` as for ``logging``."""

    _MAX_KEYS = 10_000

    def __init__(
        self,
        logger: logging.Logger,
        every_s: float = LOG_EVERY_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._log = logger
        self.every_s = every_s
        self._clock = clock
        self._lock = threading.Lock()
        self._last: dict[str, tuple[float, int]] = {}

    def warning(self, key: str, msg: str, *args: object, exc_info: bool = False) -> bool:
        """Log unless ``key`` was logged less than ``every_s`` ago; whether it logged."""
        now = self._clock()
        with self._lock:
            last, skipped = self._last.get(key, (-math.inf, 0))
            if now - last < self.every_s:
                self._last[key] = (last, skipped + 1)
                return False
            if len(self._last) >= self._MAX_KEYS:
                self._last.clear()
            self._last[key] = (now, 0)
        if skipped:
            msg += " (%d more since the last report)"
            args = (*args, skipped)
        self._log.warning(msg, *args, exc_info=exc_info)
        return True


@dataclass
class _Unacked:
    """A QoS 1 publish not yet known to be acknowledged."""

    at: float  # monotonic s
    info: mqtt.MQTTMessageInfo
    topic: str
    payload: bytes
    qos: int
    retain: bool


def _acked(info: mqtt.MQTTMessageInfo) -> bool:
    try:
        return info.is_published()
    except (RuntimeError, ValueError):  # queued while disconnected, or the queue was full
        return False


def _network_thread_alive(client: mqtt.Client) -> bool:
    # paho sets _thread to None when its network thread ends (Client._thread_main).
    thread: threading.Thread | None = client._thread
    return thread is not None and thread.is_alive()


def exit_process(reason: str) -> None:
    """SIGTERM to this process (a graceful shutdown), and ``os._exit`` after ``EXIT_GRACE_S``
    if that shutdown hangs: the supervisor (``troublemaker up``) starts it again."""
    log.critical("exiting: %s; the supervisor restarts this process", reason)
    timer = threading.Timer(EXIT_GRACE_S, os._exit, args=(70,))
    timer.daemon = True
    timer.start()
    os.kill(os.getpid(), signal.SIGTERM)


class MqttLink:
    """A connected client: publish protocol messages and subscribe handlers to topic filters.

    ``exit_on_failure``: when the liveness check fails, end the process (``exit_process``)
    instead of reconnecting.  ``probe_every_s``, ``round_trip_limit_s`` and
    ``reconnect_after_s`` tune the check (module docstring)."""

    def __init__(
        self,
        url: str,
        *,
        client_id: str,
        will: tuple[str, Message] | None = None,
        username: str | None = None,
        password: str | None = None,
        exit_on_failure: bool = False,
        probe_every_s: float = PROBE_EVERY_S,
        round_trip_limit_s: float = ROUND_TRIP_LIMIT_S,
        reconnect_after_s: float = RECONNECT_AFTER_S,
    ) -> None:
        self.address = BrokerAddress.from_url(url)
        self._base_id = client_id
        self._will = None if will is None else (will[0], encode(will[1]))
        self._username = username or self.address.username
        self._password = password or self.address.password
        self.exit_on_failure = exit_on_failure
        self.probe_every_s = probe_every_s
        self.round_trip_limit_s = round_trip_limit_s
        self.reconnect_after_s = reconnect_after_s
        self._subscriptions: dict[str, tuple[int, Handler]] = {}
        self._lock = threading.Lock()  # subscriptions
        # Which paho client is current, and the QoS 1 publishes not known to be acknowledged.
        self._client_lock = threading.Lock()
        self._unacked: collections.deque[_Unacked] = collections.deque()
        self._client = self._new_client()
        self._session = threading.Event()  # paho's view: CONNACK received, no disconnect since
        self._alive = True  # the liveness check's view: the last probe was acknowledged
        self._ever_connected = False
        self._stop = threading.Event()
        self._watchdog: threading.Thread | None = None
        self._seq = itertools.count()
        self._throttled = ThrottledLog(log)
        self.rejected = 0
        self.handler_errors = 0
        self.liveness_failures = 0
        self.fresh_clients = 0
        self.forced_reconnects = 0
        self.round_trip_s: float | None = None
        self._last_ack_at = time.monotonic()
        self.on_reconnect: Callable[[], None] | None = None

    @property
    def client_id(self) -> str:
        """The current paho client's id (``client_id`` + a random suffix, new per client)."""
        return _id_of(self._client)

    def _new_client(self) -> mqtt.Client:
        client_id = f"{self._base_id}-{uuid.uuid4().hex[:6]}"
        client = mqtt.Client(
            mqtt.CallbackAPIVersion.VERSION2,
            client_id=client_id,
            clean_session=True,
            userdata=client_id,
        )
        # Our callbacks catch everything themselves; this keeps paho's thread alive should one
        # of them still raise (paho then logs it instead of re-raising).
        client.suppress_exceptions = True
        if self._username:
            client.username_pw_set(self._username, self._password)
        if self._will is not None:
            client.will_set(self._will[0], self._will[1], qos=1, retain=True)
        client.reconnect_delay_set(min_delay=0.1, max_delay=2.0)  # type: ignore[arg-type]
        client.on_connect = self._on_connect
        client.on_disconnect = self._on_disconnect
        client.on_message = self._on_message
        return client

    # -- lifecycle -------------------------------------------------------------------------
    def connect(self, timeout_s: float = 10.0) -> MqttLink:
        deadline = time.monotonic() + timeout_s
        connect_retrying(
            self.address,
            lambda: self._client.connect(
                self.address.host, self.address.port, keepalive=KEEPALIVE_S
            ),
            timeout_s,
        )
        self._client.loop_start()
        if not self._session.wait(max(0.1, deadline - time.monotonic())):
            self.close()
            raise LinkError(f"broker {self.address.host}:{self.address.port} did not accept us")
        self._watchdog = threading.Thread(
            target=self._watch, daemon=True, name=f"mqtt-liveness-{self._base_id}"
        )
        self._watchdog.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._watchdog is not None and self._watchdog is not threading.current_thread():
            self._watchdog.join(timeout=2 * self.round_trip_limit_s + self.probe_every_s)
        _dispose(self._client)
        self._session.clear()

    @property
    def connected(self) -> bool:
        """Connected, and not known to be dead: false from the moment a liveness probe goes
        unacknowledged until one is acknowledged again (or paho connects afresh)."""
        return self._session.is_set() and self._alive

    @property
    def healthy(self) -> bool:
        """Connected, with a PUBACK round trip within the limit measured in the last
        ``probe_every_s + 2 * round_trip_limit_s``."""
        recent = time.monotonic() - self._last_ack_at <= (
            self.probe_every_s + 2 * self.round_trip_limit_s
        )
        rtt = self.round_trip_s
        return self.connected and recent and rtt is not None and rtt <= self.round_trip_limit_s

    def next_seq(self) -> int:
        return next(self._seq)

    # -- traffic ---------------------------------------------------------------------------
    def publish(self, topic: str, message: Message, *, qos: int = 0, retain: bool = False) -> None:
        self._publish(topic, encode(message), qos=qos, retain=retain)

    def publish_raw(
        self, topic: str, payload: bytes, *, qos: int = 0, retain: bool = False
    ) -> None:
        """For tests and fuzzing only: send bytes that may not be a valid message."""
        self._publish(topic, payload, qos=qos, retain=retain)

    def _publish(self, topic: str, payload: bytes, *, qos: int, retain: bool) -> None:
        with self._client_lock:
            info = self._client.publish(topic, payload, qos=qos, retain=retain)
            if qos > 0:
                self._unacked.append(_Unacked(time.monotonic(), info, topic, payload, qos, retain))

    def flush(self, timeout_s: float) -> bool:
        """Wait, at most ``timeout_s``, until the broker has acknowledged every QoS 1 message
        published so far; whether it has.

        The caller's thread waits with the GIL released, so paho's network thread writes the
        messages now; otherwise a caller that goes on computing (the API building its reply)
        holds the GIL and the messages wait in paho's queue for up to the interpreter's 5 ms
        switch interval (measured: p99 publish-to-receipt 10 ms behind a 10 ms busy caller,
        0.9 ms idle).
        """
        deadline = time.monotonic() + timeout_s
        with self._client_lock:
            pending = [u.info for u in self._unacked]
        for info in pending:
            left = deadline - time.monotonic()
            if left <= 0:
                return all(i.is_published() for i in pending)
            if info.rc != mqtt.MQTT_ERR_SUCCESS:
                continue  # not on the wire (no connection): queued for the reconnect
            with contextlib.suppress(RuntimeError, ValueError):
                info.wait_for_publish(left)
        return all(i.is_published() for i in pending)

    def subscribe(self, topic_filter: str, handler: Handler, *, qos: int = 0) -> None:
        with self._lock:
            self._subscriptions[topic_filter] = (qos, handler)
        if self._session.is_set():
            self._client.subscribe(topic_filter, qos=qos)

    # -- liveness --------------------------------------------------------------------------
    def _watch(self) -> None:
        while not self._stop.is_set():
            try:
                self._check()
            except Exception:  # the watchdog must outlive any bug of its own, too
                self._throttled.warning("liveness", "liveness check failed", exc_info=True)
            self._stop.wait(self.probe_every_s)

    def _check(self) -> None:
        with self._client_lock:
            client = self._client
            self._forget_acknowledged()
        if not _network_thread_alive(client):
            self._failed("paho's network thread is not running")
            if not self.exit_on_failure:
                self._replace_dead_client(client)
            return
        if not self._session.is_set():
            return  # paho saw the connection drop and reconnects by itself
        sent = time.monotonic()
        probe = client.publish(liveness_topic(self._username or self.client_id), b"", qos=1)
        if probe.rc == mqtt.MQTT_ERR_NO_CONN:
            return  # disconnected meanwhile: as above
        with contextlib.suppress(RuntimeError, ValueError):  # not queued: _acked says False
            probe.wait_for_publish(self.round_trip_limit_s)
        if self._stop.is_set() or client is not self._client:
            return
        if _acked(probe):
            self.round_trip_s = time.monotonic() - sent
            self._last_ack_at = time.monotonic()
            if not self._alive:
                log.warning("MQTT link %s is alive again", self.client_id)
            self._alive = True
            return
        self._failed(f"no PUBACK from the broker within {self.round_trip_limit_s} s")
        silent_s = time.monotonic() - self._last_ack_at
        if not self.exit_on_failure and silent_s >= self.reconnect_after_s:
            self._force_reconnect(client, silent_s)

    def _failed(self, reason: str) -> None:
        """The check failed: not connected; exit if asked to (once per failure, not per probe)."""
        was_alive, self._alive = self._alive, False
        if not was_alive:
            return
        self.liveness_failures += 1
        what = f"MQTT link {self.client_id} to {self.address.host}:{self.address.port}"
        if self.exit_on_failure:
            exit_process(f"{what} is not alive: {reason}")
        else:
            log.error("%s is not alive: %s", what, reason)

    def _force_reconnect(self, client: mqtt.Client, silent_s: float) -> None:
        """Shut the socket down under paho's running thread: it reconnects as after any lost
        connection, keeping (and then sending again) its unacknowledged QoS 1 messages."""
        log.error(
            "MQTT link %s: nothing acknowledged for %.1f s; reconnecting", self.client_id, silent_s
        )
        self.forced_reconnects += 1
        self._last_ack_at = time.monotonic()  # give the new connection its own grace
        sock = client.socket()
        if isinstance(sock, socket.socket):
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)

    def _replace_dead_client(self, dead: mqtt.Client) -> None:
        """A fresh paho client in place of one whose thread ended; what the dead one held of
        the last ``RESEND_WINDOW_S`` (QoS 1, not acknowledged) is handed to the fresh one,
        which sends it once connected."""
        fresh = self._new_client()
        with self._client_lock:
            self._forget_acknowledged()
            resend, self._unacked = list(self._unacked), collections.deque()
            self._client = fresh
            self.fresh_clients += 1
            self._session.clear()
        for u in resend:  # queued by paho until the fresh client is connected
            self._publish(u.topic, u.payload, qos=u.qos, retain=u.retain)
        log.error(
            "MQTT link %s replaces %s, whose network thread ended (%d unacknowledged messages"
            " handed over)",
            _id_of(fresh),
            _id_of(dead),
            len(resend),
        )
        _dispose(dead)  # nothing reads or writes it any more: say goodbye (no last will)
        fresh.connect_async(self.address.host, self.address.port, keepalive=KEEPALIVE_S)
        fresh.loop_start()

    def _forget_acknowledged(self) -> None:
        """Drop acknowledged and too old entries (caller holds ``_client_lock``)."""
        horizon = time.monotonic() - RESEND_WINDOW_S
        kept = [u for u in self._unacked if u.at >= horizon and not _acked(u.info)]
        self._unacked = collections.deque(kept)

    # -- paho callbacks (on a network thread; they must never raise) -----------------------
    def _on_connect(self, client, userdata, flags, reason_code, properties) -> None:  # type: ignore[no-untyped-def]
        if client is not self._client:
            return  # a client we replaced
        if reason_code.is_failure:
            log.error("broker refused connection: %s", reason_code)
            return
        with self._lock:
            subs = list(self._subscriptions.items())
        for topic_filter, (qos, _) in subs:
            client.subscribe(topic_filter, qos=qos)
        first = not self._ever_connected
        self._ever_connected = True
        # A CONNACK is a round trip too: the new connection starts alive.
        self._last_ack_at = time.monotonic()
        self._alive = True
        self._session.set()
        if not first and self.on_reconnect is not None:
            try:
                self.on_reconnect()
            except Exception:
                log.exception("on_reconnect failed")

    def _on_disconnect(self, client, userdata, flags, reason_code, properties) -> None:  # type: ignore[no-untyped-def]
        if client is not self._client:
            return
        self._session.clear()
        if reason_code != 0:
            log.warning("lost the MQTT broker (%s); reconnecting", reason_code)

    def _on_message(self, client, userdata, msg: mqtt.MQTTMessage) -> None:  # type: ignore[no-untyped-def]
        # Messages of a client being replaced are still handled: an e-stop may be among them.
        received = time.time()
        try:
            topic, message = decode_for_topic(msg.topic, bytes(msg.payload))
        except ProtocolError as exc:
            self.rejected += 1
            self._throttled.warning(
                msg.topic, "rejected message on %s (%d so far): %s", msg.topic, self.rejected, exc
            )
            return
        except Exception as exc:  # a codec bug: the message is refused, the thread lives on
            self.rejected += 1
            self._throttled.warning(
                msg.topic,
                "rejected message on %s (%d so far): the codec failed: %r",
                msg.topic,
                self.rejected,
                exc,
                exc_info=True,
            )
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
                self.handler_errors += 1
                self._throttled.warning(
                    f"handler {msg.topic}",
                    "handler failed on %s (%d failures so far)",
                    msg.topic,
                    self.handler_errors,
                    exc_info=True,
                )


def _id_of(client: mqtt.Client) -> str:
    client_id: str = client.user_data_get()  # set to the client id by MqttLink._new_client
    return client_id


def _dispose(client: mqtt.Client) -> None:
    """Disconnect (a DISCONNECT: the broker sends no last will for a client we end on purpose),
    stop its network thread, close its sockets."""
    with contextlib.suppress(OSError):  # a socket that is already gone
        client.disconnect()
    client.loop_stop()
    # paho leaves its wake-up socket pair to the garbage collector; close it now.
    client._reset_sockets()
