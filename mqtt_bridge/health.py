"""Cloud services report their health on the wire like participants do: a retained status on
``tm/v1/<field>/<service>/status`` every second, with a last will saying they went away."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import StatusMsg
from mqtt_bridge.topics import participant_topic

SERVICE_IDS = frozenset({"bridge"})
Describe = Callable[[], tuple[bool, str]]
"""Returns (healthy, detail)."""


def offline_will(field_id: str, service_id: str) -> tuple[str, StatusMsg]:
    return participant_topic(field_id, service_id, "status"), StatusMsg(
        participant=service_id, seq=0, t=time.time(), online=False, detail="service stopped"
    )


def heartbeat(
    link: MqttLink,
    field_id: str,
    service_id: str,
    describe: Describe,
    stop: threading.Event,
    period_s: float = 1.0,
) -> threading.Thread:
    topic = participant_topic(field_id, service_id, "status")

    def loop() -> None:
        while True:
            healthy, detail = describe()
            link.publish(
                topic,
                StatusMsg(
                    participant=service_id,
                    seq=link.next_seq(),
                    t=time.time(),
                    online=True,
                    mode="running",
                    ready=healthy,
                    detail=detail[:500],
                ),
                qos=1,
                retain=True,
            )
            if stop.wait(period_s):
                return

    thread = threading.Thread(target=loop, name=f"{service_id}-heartbeat", daemon=True)
    thread.start()
    return thread
