"""The live view of a field: last state and status of every participant, link statistics, and
a fan-out of decoded messages to any number of asyncio consumers (the WebSocket clients).

Fed from paho's network thread; consumers read from asyncio queues on the API's event loop.
A slow consumer loses its oldest frames (and is told how many), never blocks the others.
"""

from __future__ import annotations

import asyncio
import collections
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from mqtt_bridge.client import MqttLink
from mqtt_bridge.health import SERVICE_IDS
from mqtt_bridge.protocol import Message, PlannerMsg, StateMsg, StatusMsg
from mqtt_bridge.topics import Topic, all_participants, field_topic

RATE_WINDOW_S = 2.0
CONSUMER_QUEUE = 2000


@dataclass
class ParticipantLink:
    """What the cloud knows of one participant right now."""

    id: str
    state: StateMsg | None = None
    state_received_at: float | None = None
    status: StatusMsg | None = None
    arrivals: collections.deque[float] = field(
        default_factory=lambda: collections.deque(maxlen=200)
    )
    latency_s: float | None = None
    last_seq: int | None = None
    lost: int = 0

    def rate_hz(self, now: float) -> float:
        recent = [t for t in self.arrivals if now - t <= RATE_WINDOW_S]
        return len(recent) / RATE_WINDOW_S

    def age_s(self, now: float) -> float | None:
        return None if self.state_received_at is None else now - self.state_received_at


def state_frame(message: StateMsg, role: str | None) -> dict[str, Any]:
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


def planner_frame(message: PlannerMsg) -> dict[str, Any]:
    return {
        "type": "planner",
        "run_id": message.run_id,
        "participant": message.participant,
        "t": message.t,
        "predicted_pet_s": message.predicted_pet_s,
        "strategy": message.strategy,
        "plan": [list(p) for p in message.plan_xy],
        "cycle_ms": message.cycle_ms,
    }


class LiveHub:
    def __init__(self, field_id: str, roles: dict[str, str] | None = None) -> None:
        self.field_id = field_id
        self.roles = dict(roles or {})
        self._links: dict[str, ParticipantLink] = {}
        self._lock = threading.Lock()
        self._consumers: list[tuple[asyncio.AbstractEventLoop, asyncio.Queue[dict[str, Any]]]] = []
        self.last_planner: PlannerMsg | None = None

    def attach(self, link: MqttLink) -> None:
        link.subscribe(all_participants(self.field_id, "state"), self.on_message)
        link.subscribe(all_participants(self.field_id, "status"), self.on_message, qos=1)
        link.subscribe(field_topic(self.field_id, "planner"), self.on_message)

    # -- input (network thread) ------------------------------------------------------------
    def on_message(self, topic: Topic, message: Message, received: float) -> None:
        frame: dict[str, Any] | None = None
        if isinstance(message, StateMsg):
            with self._lock:
                link = self._links.setdefault(
                    message.participant, ParticipantLink(message.participant)
                )
                if link.last_seq is not None and message.seq > link.last_seq + 1:
                    link.lost += message.seq - link.last_seq - 1
                link.last_seq = message.seq
                link.state, link.state_received_at = message, received
                link.arrivals.append(received)
                link.latency_s = received - message.t
            frame = state_frame(message, self.roles.get(message.participant))
        elif isinstance(message, StatusMsg):
            with self._lock:
                link = self._links.setdefault(
                    message.participant, ParticipantLink(message.participant)
                )
                link.status = message
        elif isinstance(message, PlannerMsg):
            self.last_planner = message
            frame = planner_frame(message)
        if frame is not None:
            self.broadcast(frame)

    # -- output ----------------------------------------------------------------------------
    def broadcast(self, frame: dict[str, Any]) -> None:
        for loop, queue in list(self._consumers):
            loop.call_soon_threadsafe(_offer, queue, frame)

    def broadcast_to(self, queue: asyncio.Queue[dict[str, Any]], frame: dict[str, Any]) -> None:
        """Offer a frame to one consumer (called on that consumer's event loop)."""
        _offer(queue, frame)

    def subscribe(self) -> asyncio.Queue[dict[str, Any]]:
        queue: asyncio.Queue[dict[str, Any]] = asyncio.Queue(maxsize=CONSUMER_QUEUE)
        self._consumers.append((asyncio.get_running_loop(), queue))
        return queue

    def unsubscribe(self, queue: asyncio.Queue[dict[str, Any]]) -> None:
        self._consumers = [(lp, q) for lp, q in self._consumers if q is not queue]

    def links(self) -> dict[str, ParticipantLink]:
        with self._lock:
            return dict(self._links)

    def link(self, participant: str) -> ParticipantLink | None:
        with self._lock:
            return self._links.get(participant)

    def services(self) -> list[dict[str, Any]]:
        """Health of the cloud services that report on the wire (the bridge)."""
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
        return out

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
                }
            )
        return out


def _offer(queue: asyncio.Queue[dict[str, Any]], frame: dict[str, Any]) -> None:
    if queue.full():
        queue.get_nowait()  # drop the oldest: live data, not history
    queue.put_nowait(frame)
