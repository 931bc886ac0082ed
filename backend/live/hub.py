"""The live view of a field: last state and status of every participant, link statistics, and
a fan-out of frames to any number of asyncio consumers (the WebSocket clients of /api/live).

Fed from an MQTT reader thread (``backend.live.feed.fast_subscriber``, or ``attach`` on a
paho link); consumers read on the API's event loop.  Three things keep this cheap at 20,000
states/s (docs/protocol.md, "Receiving at scale"):

- a frame is encoded to JSON text once, in the hub, whatever the number of consumers;
- a consumer's event loop is woken once per batch of frames, not once per frame;
- a consumer holds at most one pending state per participant: a newer state supersedes an
  unsent older one (counted in ``conflated``).  At 20 Hz that only happens to a consumer that
  has not taken its frames for 50 ms, i.e. one that is behind; then it catches up with every
  participant's newest state instead of a backlog of old ones.  Other frames (run, planner,
  field, queue) are kept in order, the oldest dropped beyond ``OTHER_FRAMES_MAX``.
"""

from __future__ import annotations

import asyncio
import bisect
import collections
import contextlib
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import msgspec
from pydantic import BaseModel

from backend.live.frames import LiveFrame, PlannerFrame, StateFrame
from mqtt_bridge.client import MqttLink
from mqtt_bridge.health import SERVICE_IDS
from mqtt_bridge.protocol import Message, PlannerMsg, StateMsg, StatusMsg
from mqtt_bridge.topics import Topic, all_participants, field_topic
from solver.scenario import Role

if TYPE_CHECKING:
    from mqtt_bridge.fastcodec import StateWire
    from mqtt_bridge.fastsub import FastSubscriber

RATE_WINDOW_S = 2.0
OTHER_FRAMES_MAX = 2000


def _model_as_dict(obj: Any) -> Any:
    # The run and field frames carry the API's pydantic models (RunOut, FieldStatus).
    if isinstance(obj, BaseModel):
        return obj.model_dump()
    raise NotImplementedError(f"cannot encode {type(obj).__name__} in a live frame")


_encode = msgspec.json.Encoder(enc_hook=_model_as_dict).encode


@dataclass
class ParticipantLink:
    """What the cloud knows of one participant right now.  ``state`` is the codec's
    ``StateMsg`` or the fast path's ``StateWire`` (the same fields, the same validation)."""

    id: str
    state: StateMsg | StateWire | None = None
    state_received_at: float | None = None
    status: StatusMsg | None = None
    arrivals: collections.deque[float] = field(
        default_factory=lambda: collections.deque(maxlen=200)
    )
    latency_s: float | None = None
    last_seq: int | None = None
    lost: int = 0

    def rate_hz(self, now: float) -> float:
        # list() copies atomically: the reader thread appends while the API asks.
        arrivals = list(self.arrivals)
        return (len(arrivals) - bisect.bisect_left(arrivals, now - RATE_WINDOW_S)) / RATE_WINDOW_S

    def age_s(self, now: float) -> float | None:
        return None if self.state_received_at is None else now - self.state_received_at


def state_frame(message: StateMsg | StateWire, role: Role | None) -> StateFrame:
    return {
        "type": "state",
        "participant": message.participant,
        "role": role,
        "t": message.t,
        "x": message.x_m,
        "y": message.y_m,
        "yaw_rad": message.yaw_rad,
        "speed_mps": message.speed_mps,
        "accel_mps2": message.accel_mps2,
        "seq": message.seq,
    }


def planner_frame(message: PlannerMsg) -> PlannerFrame:
    return {
        "type": "planner",
        "run_id": message.run_id,
        "participant": message.participant,
        "t": message.t,
        "predicted_pet_s": message.predicted_pet_s,
        "predicted_psi_s": message.predicted_psi_s,
        "strategy": message.strategy,
        "plan": list(message.plan_xy),
        "cycle_ms": message.cycle_ms,
        "alarm": message.alarm,
    }


def encode_frame(frame: LiveFrame) -> str:
    """A frame as the JSON text a WebSocket sends (datetimes as ISO 8601, NaN as null)."""
    return _encode(frame).decode()


class LiveConsumer:
    """One consumer's pending frames (JSON text).  Offered from any thread, taken on the
    consumer's event loop with ``await take()``."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self.loop = loop
        self._lock = threading.Lock()
        self._states: dict[str, str] = {}
        self._others: collections.deque[str] = collections.deque(maxlen=OTHER_FRAMES_MAX)
        self._ready = asyncio.Event()
        self._wake_scheduled = False
        self.offered = 0
        self.conflated = 0
        self.dropped = 0

    def offer_state(self, participant: str, text: str) -> None:
        with self._lock:
            self.offered += 1
            if participant in self._states:
                self.conflated += 1
            self._states[participant] = text
            wake = not self._wake_scheduled
            self._wake_scheduled = True
        if wake:
            self._wake()

    def offer(self, text: str) -> None:
        with self._lock:
            self.offered += 1
            if len(self._others) == OTHER_FRAMES_MAX:
                self.dropped += 1
            self._others.append(text)
            wake = not self._wake_scheduled
            self._wake_scheduled = True
        if wake:
            self._wake()

    def _wake(self) -> None:
        # RuntimeError: the loop closed under us, so nobody is waiting any more.
        with contextlib.suppress(RuntimeError):
            self.loop.call_soon_threadsafe(self._ready.set)

    def take_nowait(self) -> list[str]:
        """Every pending frame, oldest first (other frames before states); may be empty."""
        with self._lock:
            frames = [*self._others, *self._states.values()]
            self._others.clear()
            self._states = {}
            self._wake_scheduled = False
            self._ready.clear()
        return frames

    async def take(self) -> list[str]:
        """Wait until there is at least one frame, then return every pending one."""
        while True:
            frames = self.take_nowait()
            if frames:
                return frames
            await self._ready.wait()


class LiveHub:
    def __init__(self, field_id: str, roles: Mapping[str, Role] | None = None) -> None:
        self.field_id = field_id
        self.roles = dict(roles or {})
        self._links: dict[str, ParticipantLink] = {}
        self._lock = threading.Lock()
        self._consumers: tuple[LiveConsumer, ...] = ()
        self.last_planner: PlannerMsg | None = None
        self.feed: FastSubscriber | None = None
        """The connection feeding the hub, if it is ``livefeed.fast_subscriber`` (whose counts
        ``services`` shows)."""
        self._watched: dict[str, MqttLink] = {}

    def watch_link(self, service_id: str, link: MqttLink) -> None:
        """Show ``link``'s liveness (``MqttLink.healthy``, its round trip) among ``services``."""
        with self._lock:
            self._watched[service_id] = link

    def attach(self, link: MqttLink) -> None:
        """Feed from a paho link (decoded messages).  The API uses the fast subscriber
        (``backend.live.feed.fast_subscriber``) instead; this is for low rates and tests."""
        link.subscribe(all_participants(self.field_id, "state"), self.on_message)
        link.subscribe(all_participants(self.field_id, "status"), self.on_message, qos=1)
        link.subscribe(field_topic(self.field_id, "planner"), self.on_message)

    # -- input (network thread) ------------------------------------------------------------
    def on_state(self, state: StateMsg | StateWire, received: float) -> None:
        """A validated state (from either decoder), received at ``received`` (unix s)."""
        pid = state.participant
        with self._lock:
            link = self._links.get(pid)
            if link is None:
                link = self._links[pid] = ParticipantLink(pid)
            if link.last_seq is not None and state.seq > link.last_seq + 1:
                link.lost += state.seq - link.last_seq - 1
            link.last_seq = state.seq
            link.state, link.state_received_at = state, received
            link.arrivals.append(received)
            link.latency_s = received - state.t
        consumers = self._consumers
        if consumers:
            text = encode_frame(state_frame(state, self.roles.get(pid)))
            for consumer in consumers:
                consumer.offer_state(pid, text)

    def on_message(self, topic: Topic, message: Message, received: float) -> None:
        if isinstance(message, StateMsg):
            self.on_state(message, received)
        elif isinstance(message, StatusMsg):
            pid = message.participant
            with self._lock:
                link = self._links.get(pid)
                if link is None:
                    link = self._links[pid] = ParticipantLink(pid)
                link.status = message
        elif isinstance(message, PlannerMsg):
            self.last_planner = message
            self.broadcast(planner_frame(message))

    # -- output ----------------------------------------------------------------------------
    def broadcast(self, frame: LiveFrame) -> None:
        """Offer a (non-state) frame to every consumer; from any thread."""
        consumers = self._consumers
        if consumers:
            text = encode_frame(frame)
            for consumer in consumers:
                consumer.offer(text)

    def _link_services(self) -> list[dict[str, Any]]:
        with self._lock:
            watched = dict(self._watched)
        out = []
        for sid, link in watched.items():
            rtt = link.round_trip_s
            measured = "no round trip measured" if rtt is None else f"round trip {rtt * 1e3:.1f} ms"
            out.append(
                {
                    "id": sid,
                    "online": link.connected,
                    "healthy": link.healthy,
                    "detail": (
                        f"{measured}; {link.liveness_failures} liveness failures, rejected"
                        f" {link.rejected}, handler failures {link.handler_errors}"
                    ),
                    "t": time.time(),
                }
            )
        return out

    def _feed_service(self) -> dict[str, Any] | None:
        """The live feed as a service: connected, and what it received and refused."""
        feed = self.feed
        if feed is None:
            return None
        return {
            "id": "live",
            "online": feed.connected,
            "healthy": feed.connected,
            "detail": (
                f"received {feed.received}, rejected {feed.rejected},"
                f" hub failures {feed.handler_errors}"
            ),
            "t": time.time(),
        }

    def broadcast_to(self, consumer: LiveConsumer, frame: LiveFrame) -> None:
        """Offer a frame to one consumer."""
        consumer.offer(encode_frame(frame))

    def subscribe(self) -> LiveConsumer:
        """A new consumer on the running event loop."""
        consumer = LiveConsumer(asyncio.get_running_loop())
        with self._lock:
            self._consumers = (*self._consumers, consumer)
        return consumer

    def unsubscribe(self, consumer: LiveConsumer) -> None:
        with self._lock:
            self._consumers = tuple(c for c in self._consumers if c is not consumer)

    def links(self) -> dict[str, ParticipantLink]:
        with self._lock:
            return dict(self._links)

    def link(self, participant: str) -> ParticipantLink | None:
        with self._lock:
            return self._links.get(participant)

    def services(self) -> list[dict[str, Any]]:
        """Health of the cloud services that report on the wire (the bridge), of the live feed
        (``live``: its counts of received and rejected messages), and of the links given to
        ``watch_link`` (their liveness)."""
        out = []
        for sid, link in self.links().items():
            if sid in SERVICE_IDS and link.status is not None:
                out.append(
                    {
                        "id": sid,
                        "online": link.status.online,
                        "healthy": link.status.ready,
                        "detail": link.status.detail,
                        "t": link.status.t,
                    }
                )
        feed = self._feed_service()
        if feed is not None:
            out.append(feed)
        return out + self._link_services()

    def snapshot(self, participants: list[str]) -> list[dict[str, Any]]:
        """Link health of the given participants (and any other seen), for the field view."""
        now = time.time()
        links = {k: v for k, v in self.links().items() if k not in SERVICE_IDS}
        out = []
        for pid in dict.fromkeys([*participants, *links]):
            link = links.get(pid)
            status = link.status if link else None
            online = bool(status and status.online)
            out.append(
                {
                    "id": pid,
                    "role": self.roles.get(pid),
                    "online": online,
                    "age_s": link.age_s(now) if link else None,
                    "rate_hz": link.rate_hz(now) if link else 0.0,
                    "latency_s": link.latency_s if link else None,
                    "lost": link.lost if link else 0,
                    "ready": bool(status and status.ready and online),
                    "mode": status.mode if status else None,
                    "watchdog": status.watchdog if status else None,
                    "fix": link.state.fix if link and link.state else None,
                    "battery_pct": status.battery_pct if status and online else None,
                    "gnss_age_s": status.gnss_age_s if status and online else None,
                    "link_age_s": status.link_age_s if status and online else None,
                }
            )
        return out
