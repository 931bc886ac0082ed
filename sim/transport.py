"""How participants talk: the ``Link`` interface, an in-memory bus, and link impairments.

``mqtt_bridge.client.MqttLink`` is the real-time implementation of ``Link``.  ``MemoryBus``
hands out links with the same interface that deliver on a caller-driven clock (lockstep: no
network, one process, as fast as the CPU allows).  Messages on the bus go through the protocol
codec (``encode`` / ``decode_for_topic``), so lockstep runs validate exactly what MQTT would.
``ImpairedLink`` wraps either kind with Gamma-distributed latency, packet loss, a skewed
sender clock and outages of one participant's link.
"""

from __future__ import annotations

import functools
import heapq
import itertools
import logging
import math
import random
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from mqtt_bridge.link import Link
from mqtt_bridge.protocol import Message, TrajectoryMsg, decode_for_topic, encode
from mqtt_bridge.topics import Topic

log = logging.getLogger(__name__)

Handler = Callable[[Topic, Message, float], None]
"""Called with the parsed topic, the message and the receive time (s, on the link's clock)."""


# -- schedulers ------------------------------------------------------------------------------
class Scheduler(Protocol):
    def now(self) -> float: ...

    def call_at(self, t_s: float, fn: Callable[[], None]) -> None: ...


class ManualScheduler:
    """Runs callbacks when the owner of the simulated clock says time has come (lockstep)."""

    def __init__(self, t0_s: float) -> None:
        self._t = t0_s
        self._heap: list[tuple[float, int, Callable[[], None]]] = []
        self._order = itertools.count()

    def now(self) -> float:
        return self._t

    def call_at(self, t_s: float, fn: Callable[[], None]) -> None:
        heapq.heappush(self._heap, (t_s, next(self._order), fn))

    def advance(self, t_s: float) -> None:
        """Set the clock to ``t_s`` and run everything due by then, in time order (callbacks may
        schedule more work; what falls due by ``t_s`` runs too)."""
        if t_s < self._t:
            raise ValueError(f"the simulated clock cannot go back ({t_s} < {self._t})")
        while self._heap and self._heap[0][0] <= t_s:
            due, _, fn = heapq.heappop(self._heap)
            self._t = max(self._t, due)
            fn()
        self._t = t_s


class ThreadScheduler:
    """Runs callbacks at wall-clock times on one daemon thread (real time)."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, Callable[[], None]]] = []
        self._order = itertools.count()
        self._cv = threading.Condition()
        self._closed = False
        self._thread = threading.Thread(target=self._loop, name="link-delay", daemon=True)
        self._thread.start()

    def now(self) -> float:
        return time.time()

    def call_at(self, t_s: float, fn: Callable[[], None]) -> None:
        with self._cv:
            heapq.heappush(self._heap, (t_s, next(self._order), fn))
            self._cv.notify()

    def close(self) -> None:
        with self._cv:
            self._closed = True
            self._cv.notify()
        self._thread.join(timeout=2.0)

    def _loop(self) -> None:
        while True:
            with self._cv:
                while not self._closed and (not self._heap or self._heap[0][0] > time.time()):
                    wait = self._heap[0][0] - time.time() if self._heap else None
                    self._cv.wait(timeout=wait)
                if self._closed:
                    return
                _, _, fn = heapq.heappop(self._heap)
            try:
                fn()
            except Exception:  # one failed delivery must not stop the others
                log.exception("delayed delivery failed")


# -- the in-memory bus -------------------------------------------------------------------------
def topic_matches(topic_filter: str, topic: str) -> bool:
    """MQTT topic-filter matching with ``+`` and ``#``."""
    f_parts, t_parts = topic_filter.split("/"), topic.split("/")
    for i, f in enumerate(f_parts):
        if f == "#":
            return True
        if i >= len(t_parts) or (f != "+" and f != t_parts[i]):
            return False
    return len(f_parts) == len(t_parts)


class MemoryBus:
    """A broker in the same process: retained messages, wildcards, delivery on a ManualScheduler.

    A message published at t is delivered at t (plus any impairment) the next time the scheduler
    advances, never inside ``publish``: handlers then run in a deterministic order and cannot
    re-enter the publisher.
    """

    def __init__(self, scheduler: ManualScheduler) -> None:
        self.scheduler = scheduler
        self._subs: list[tuple[str, Handler]] = []
        self._retained: dict[str, bytes] = {}
        self.delivered = 0

    def link(self, client_id: str) -> MemoryLink:
        return MemoryLink(self, client_id)

    def _publish(self, topic: str, payload: bytes, retain: bool) -> None:
        if retain:
            self._retained[topic] = payload
        self.scheduler.call_at(self.scheduler.now(), lambda: self._deliver(topic, payload))

    def _deliver(self, topic: str, payload: bytes) -> None:
        parsed, message = decode_for_topic(topic, payload)
        t = self.scheduler.now()
        for topic_filter, handler in list(self._subs):
            if topic_matches(topic_filter, topic):
                self.delivered += 1
                handler(parsed, message, t)

    def _subscribe(self, topic_filter: str, handler: Handler) -> None:
        self._subs.append((topic_filter, handler))
        for topic, payload in list(self._retained.items()):
            if topic_matches(topic_filter, topic):
                self.scheduler.call_at(
                    self.scheduler.now(), functools.partial(self._replay, handler, topic, payload)
                )

    def _replay(self, handler: Handler, topic: str, payload: bytes) -> None:
        parsed, message = decode_for_topic(topic, payload)
        handler(parsed, message, self.scheduler.now())


class MemoryLink:
    """One client on a MemoryBus; same interface as MqttLink."""

    def __init__(self, bus: MemoryBus, client_id: str) -> None:
        self.bus = bus
        self.client_id = client_id
        self._closed = False
        self._seq = itertools.count()

    def next_seq(self) -> int:
        """A per-client sequence number, as ``MqttLink.next_seq``."""
        return next(self._seq)

    def flush(self, timeout_s: float) -> bool:
        return True  # a publish on the bus is delivered before it returns

    def publish(self, topic: str, message: Message, *, qos: int = 0, retain: bool = False) -> None:
        if not self._closed:
            self.bus._publish(topic, encode(message), retain)

    def subscribe(self, topic_filter: str, handler: Handler, *, qos: int = 0) -> None:
        def guarded(topic: Topic, message: Message, t: float) -> None:
            if not self._closed:
                handler(topic, message, t)

        self.bus._subscribe(topic_filter, guarded)

    def close(self) -> None:
        self._closed = True


# -- impairment --------------------------------------------------------------------------------
QOS0_TYPES = frozenset({"trajectory", "planner"})
"""Message types protocol v1 publishes at QoS 0 (a newer one follows within 100 ms).  States go
at QoS 1, so that every one reaches the recorder."""


@dataclass(frozen=True)
class Impairment:
    """One-way latency and loss applied to a link, in both directions, and skewed clocks.

    Latency is Gamma-distributed with the given mean and standard deviation (``jitter_s``);
    delivery stays in order per direction, as over one TCP connection (a late message holds up
    the ones behind it, so the measured mean is a little above the configured one at high
    message rates).  Loss drops QoS 0 messages (trajectories, planner output) with probability
    ``loss``; QoS 1 messages (state, control, ack, status) are never lost, MQTT retransmits
    them, but such a message arrives ``retransmit_s`` later and holds up what follows it.

    ``clock_offsets_s``: per participant, how far its clock is ahead of the true time (s; a
    VBOX or chassis PC that is not synchronised).  Added to the ``t`` of everything it sends;
    the times in what it receives (``t``, a trajectory's ``t0``) are read on its clock, i.e.
    the offset is taken off them before the participant, which lives on the true time, sees
    them.
    """

    mean_latency_s: float = 0.0
    jitter_s: float = 0.0
    loss: float = 0.0
    retransmit_s: float = 0.2
    clock_offsets_s: Mapping[str, float] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        if self.mean_latency_s < 0.0 or self.jitter_s < 0.0:
            raise ValueError("latency mean and jitter must not be negative")
        if self.jitter_s > 0.0 and self.mean_latency_s == 0.0:
            raise ValueError("jitter needs a positive mean latency")
        if not 0.0 <= self.loss < 1.0:
            raise ValueError(f"loss must be in [0, 1), got {self.loss}")
        if not all(math.isfinite(v) for v in self.clock_offsets_s.values()):
            raise ValueError("clock offsets must be finite")

    @property
    def delays(self) -> bool:
        """Whether messages are held back or dropped (latency or loss)."""
        return self.mean_latency_s > 0.0 or self.loss > 0.0

    @property
    def active(self) -> bool:
        return self.delays or any(v != 0.0 for v in self.clock_offsets_s.values())

    def sample_latency_s(self, rng: random.Random) -> float:
        if self.mean_latency_s == 0.0:
            return 0.0
        if self.jitter_s == 0.0:
            return self.mean_latency_s
        shape = (self.mean_latency_s / self.jitter_s) ** 2
        return rng.gammavariate(shape, self.mean_latency_s / shape)


class LinkOutage:
    """One participant's radio gone for a while, under a TCP connection that survives it.

    Nothing sent in either direction during an outage is lost: TCP holds it and delivers it,
    in order, in a burst when the link returns, late by the outage.  That is a short outage on
    a real field (a cellular handover, a shadowed antenna); one longer than the MQTT keep-alive
    (1.5 x 5 s) would end in the broker dropping the connection and publishing the last will,
    which this does not model.  Thread-safe: a test cuts the link while the field runs.
    """

    def __init__(self) -> None:
        self._spans: list[tuple[float, float]] = []
        self._lock = threading.Lock()

    def cut(self, start_s: float, duration_s: float) -> None:
        """The link is down from ``start_s`` for ``duration_s`` (s, on the link's clock)."""
        if duration_s <= 0.0:
            raise ValueError(f"an outage needs a positive duration, got {duration_s}")
        with self._lock:
            self._spans.append((start_s, start_s + duration_s))

    def held_until(self, t_s: float) -> float:
        """When a message sent at ``t_s`` can leave: ``t_s``, or the end of its outage."""
        with self._lock:
            return max([end for start, end in self._spans if start <= t_s < end], default=t_s)

    def down(self, t_s: float) -> bool:
        return self.held_until(t_s) > t_s


class _Direction:
    """Delay and loss for one direction of one link, keeping order."""

    def __init__(
        self,
        impairment: Impairment,
        scheduler: Scheduler,
        rng: random.Random,
        outage: LinkOutage | None,
    ) -> None:
        self.impairment = impairment
        self.scheduler = scheduler
        self.rng = rng
        self.outage = outage
        self._last_due = -math.inf
        self._lock = threading.Lock()
        self.dropped = 0

    def send(self, qos: int, deliver: Callable[[float], None]) -> None:
        """Schedule ``deliver(t_arrival)`` or drop it."""
        imp = self.impairment
        with self._lock:
            lost = imp.loss > 0.0 and self.rng.random() < imp.loss
            if lost and qos == 0:
                self.dropped += 1
                return
            delay = imp.sample_latency_s(self.rng) + (imp.retransmit_s if lost else 0.0)
            now = self.scheduler.now()
            leaves = now if self.outage is None else self.outage.held_until(now)
            due = max(leaves + delay, self._last_due)
            self._last_due = due
        self.scheduler.call_at(due, lambda: deliver(due))


class ImpairedLink:
    """A Link with latency, loss and outages on what it publishes and on what it receives, and
    the clock of the participant it belongs to (``participant``) skewed as ``impairment`` says.
    """

    def __init__(
        self,
        inner: Link,
        impairment: Impairment,
        scheduler: Scheduler,
        *,
        seed: int = 0,
        participant: str | None = None,
        outage: LinkOutage | None = None,
    ) -> None:
        self.inner = inner
        self.impairment = impairment
        self.clock_offset_s = (
            impairment.clock_offsets_s.get(participant, 0.0) if participant else 0.0
        )
        # Without delays, messages go straight through: a skewed clock alone must not change
        # when anything arrives.
        self._direct = not impairment.delays and outage is None
        rng = random.Random(seed)
        self.uplink = _Direction(impairment, scheduler, random.Random(rng.random()), outage)
        self.downlink = _Direction(impairment, scheduler, random.Random(rng.random()), outage)

    def publish(self, topic: str, message: Message, *, qos: int = 0, retain: bool = False) -> None:
        message = _shift_times(message, self.clock_offset_s)
        if self._direct:
            self.inner.publish(topic, message, qos=qos, retain=retain)
            return
        self.uplink.send(qos, lambda _t: self.inner.publish(topic, message, qos=qos, retain=retain))

    def subscribe(self, topic_filter: str, handler: Handler, *, qos: int = 0) -> None:
        def delayed(topic: Topic, message: Message, t_recv: float) -> None:
            message = _shift_times(message, -self.clock_offset_s)
            if self._direct:
                handler(topic, message, t_recv)
                return
            # The delivery QoS is the lower of publisher's and subscriber's; the handler does
            # not see the publisher's, but protocol v1 fixes it per message type.
            effective = 0 if message.type in QOS0_TYPES else min(qos, 1)
            self.downlink.send(effective, lambda t_arrival: handler(topic, message, t_arrival))

        self.inner.subscribe(topic_filter, delayed, qos=qos)

    def next_seq(self) -> int:
        return self.inner.next_seq()  # type: ignore[attr-defined]

    def flush(self, timeout_s: float) -> bool:
        return self.inner.flush(timeout_s)

    def close(self) -> None:
        self.inner.close()


def _shift_times(message: Message, offset_s: float) -> Message:
    """``message`` with its clock readings moved by ``offset_s``."""
    if offset_s == 0.0:
        return message
    update = {"t": message.t + offset_s}
    if isinstance(message, TrajectoryMsg):
        update["t0"] = message.t0 + offset_s
    return message.model_copy(update=update)


def parse_clock_offsets(specs: Sequence[str], participants: Sequence[str]) -> dict[str, float]:
    """``["vut=2.5", "t1=-0.3"]`` → {"vut": 2.5, "t1": -0.3} (s ahead of the true time), or a
    ValueError naming the bad item."""
    out: dict[str, float] = {}
    for spec in specs:
        pid, sep, value = spec.partition("=")
        if not sep:
            raise ValueError(f"clock offset {spec!r}: expected PARTICIPANT=SECONDS, e.g. vut=2.5")
        if pid not in participants:
            raise ValueError(
                f"clock offset {spec!r}: no participant {pid!r}; choose one of: "
                f"{', '.join(participants)}"
            )
        try:
            seconds = float(value)
        except ValueError:
            seconds = math.nan
        if not math.isfinite(seconds):
            raise ValueError(f"clock offset {spec!r}: {value!r} is not a finite number of seconds")
        out[pid] = seconds
    return out
