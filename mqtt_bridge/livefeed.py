"""The API's feed of the live hub: a ``FastSubscriber`` whose states go through the fast
validated decode (``mqtt_bridge.fastcodec``) straight into ``LiveHub.on_state``, everything
else through the codec into ``LiveHub.on_message``.

Why not ``LiveHub.attach`` on the API's paho link: paho and the pydantic codec cost some 45 µs
of CPU per state on the 2-core reference machine, about a core at 20,000 states/s; this feed
costs a few µs (frame cutting and msgspec decoding), so the hub and the WebSockets keep the
API's event loop and the GIL for themselves (measured by ``benchmarks/bridge.py``).
"""

from __future__ import annotations

import logging

from mqtt_bridge.fastcodec import StateWire, decode_fast
from mqtt_bridge.fastsub import FastSubscriber
from mqtt_bridge.live import LiveHub
from mqtt_bridge.protocol import ProtocolError
from mqtt_bridge.topics import all_participants, field_topic

log = logging.getLogger(__name__)


def fast_subscriber(
    hub: LiveHub,
    url: str,
    *,
    client_id: str = "tm-live",
    username: str | None = None,
    password: str | None = None,
) -> FastSubscriber:
    """A (not yet started) fast subscriber to what ``LiveHub.attach`` subscribes, feeding
    ``hub``.  Invalid payloads are counted in ``.rejected`` (and logged at debug level)."""

    def feed(topic: str, payload: bytes, received: float) -> None:
        try:
            parsed, message = decode_fast(topic, payload)
        except ProtocolError as exc:
            subscriber.rejected += 1
            log.debug("rejected message on %s: %s", topic, exc)
            return
        if isinstance(message, StateWire):
            hub.on_state(message, received)
        else:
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
