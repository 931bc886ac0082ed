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

from backend.live.hub import LiveHub
from mqtt_bridge.client import ThrottledLog
from mqtt_bridge.fastcodec import StateWire, decode_fast
from mqtt_bridge.fastsub import FastSubscriber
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
    ``hub`` (which shows its counts among its services, ``LiveHub.services``).

    Nothing ends its reader: a payload that does not decode, whatever the exception, is counted
    in ``.rejected``; an exception in the hub in ``.handler_errors``; each logged at most once per
    topic per 5 s (at 20 Hz a traceback per message would be the log's only content)."""
    throttled = ThrottledLog(log)

    def feed(topic: str, payload: bytes, received: float) -> None:
        try:
            parsed, message = decode_fast(topic, payload)
        except ProtocolError as exc:
            subscriber.rejected += 1
            throttled.warning(
                topic, "rejected message on %s (%d so far): %s", topic, subscriber.rejected, exc
            )
            return
        except Exception as exc:  # a codec bug: refuse the payload, keep reading
            subscriber.rejected += 1
            throttled.warning(
                topic,
                "rejected message on %s (%d so far): the codec failed: %r",
                topic,
                subscriber.rejected,
                exc,
                exc_info=True,
            )
            return
        try:
            if isinstance(message, StateWire):
                hub.on_state(message, received)
            else:
                hub.on_message(parsed, message, received)
        except Exception:
            subscriber.handler_errors += 1
            throttled.warning(
                f"hub {topic}",
                "the live hub failed on %s (%d failures so far)",
                topic,
                subscriber.handler_errors,
                exc_info=True,
            )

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
    hub.feed = subscriber
    return subscriber
