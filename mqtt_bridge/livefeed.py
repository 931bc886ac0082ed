"""The high-rate path for the API's live stream: fast subscriber → fast codec → a ``LiveHub``
that wakes each consumer's event loop once per batch of frames instead of once per frame.

``LiveHub.broadcast`` calls ``loop.call_soon_threadsafe`` for every frame and consumer: a
self-pipe write and an event-loop turn per state.  Through a socket pair with one consumer, the
whole path (fast subscriber, fast codec, hub, consumer) costs about 21 µs of CPU per state with
``LiveHub`` and 15 µs with ``CoalescingLiveHub`` on the 2-core reference machine; paho and the
pydantic codec add some 45 µs more.  ``CoalescingLiveHub`` keeps one pending list per consumer
loop and schedules a delivery only when the list was empty: at low rates a frame goes out at
once, under load the frames that arrive while the loop is busy go out together.  Consumers see
the same API (``subscribe()`` returns an asyncio queue of frames; a slow consumer loses its
oldest frames).
"""

from __future__ import annotations

import asyncio
import logging
import threading
from typing import Any

from mqtt_bridge.fastcodec import decode_for_topic_fast
from mqtt_bridge.fastsub import FastSubscriber
from mqtt_bridge.live import CONSUMER_QUEUE, LiveHub
from mqtt_bridge.protocol import ProtocolError
from mqtt_bridge.topics import all_participants, field_topic

log = logging.getLogger(__name__)


class CoalescingLiveHub(LiveHub):
    """A ``LiveHub`` whose broadcast costs one event-loop wake-up per batch, not per frame."""

    def __init__(self, field_id: str, roles: dict[str, str] | None = None) -> None:
        super().__init__(field_id, roles)
        self._pending: dict[asyncio.AbstractEventLoop, list[dict[str, Any]]] = {}
        self._pending_lock = threading.Lock()

    def broadcast(self, frame: dict[str, Any]) -> None:
        loops = {loop for loop, _ in list(self._consumers)}
        for loop in loops:
            with self._pending_lock:
                pending = self._pending.setdefault(loop, [])
                wake = not pending
                pending.append(frame)
            if wake:
                try:
                    loop.call_soon_threadsafe(self._deliver, loop)
                except RuntimeError:  # the loop closed under us: its consumers are gone
                    with self._pending_lock:
                        self._pending.pop(loop, None)

    def _deliver(self, loop: asyncio.AbstractEventLoop) -> None:
        with self._pending_lock:
            frames = self._pending.pop(loop, [])
        queues = [q for lp, q in list(self._consumers) if lp is loop]
        for queue in queues:
            # Only the newest CONSUMER_QUEUE frames can survive a full queue anyway.
            for frame in frames[-CONSUMER_QUEUE:]:
                if queue.full():
                    queue.get_nowait()  # drop the oldest: live data, not history
                queue.put_nowait(frame)


def fast_subscriber(
    hub: LiveHub,
    url: str,
    *,
    client_id: str = "tm-live",
    username: str | None = None,
    password: str | None = None,
) -> FastSubscriber:
    """A (not yet started) fast subscriber to what ``LiveHub.attach`` subscribes, decoding on
    the fast path into ``hub.on_message``.  Invalid payloads are counted in ``.rejected``."""

    def feed(topic: str, payload: bytes, received: float) -> None:
        try:
            parsed, message = decode_for_topic_fast(topic, payload)
        except ProtocolError as exc:
            subscriber.rejected += 1
            log.debug("rejected message on %s: %s", topic, exc)
            return
        hub.on_message(parsed, message, received)

    subscriber = FastSubscriber(
        url,
        client_id=client_id,
        filters={
            all_participants(hub.field_id, "state"): 0,
            all_participants(hub.field_id, "status"): 1,
            field_topic(hub.field_id, "planner"): 0,
        },
        on_publish=feed,
        username=username,
        password=password,
    )
    return subscriber
