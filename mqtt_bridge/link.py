"""What any component needs from its connection to the field, real (``MqttLink``) or
simulated (``sim.transport.MemoryLink``): the one interface both clocks share."""

from __future__ import annotations

from typing import Protocol

from mqtt_bridge.client import Handler
from mqtt_bridge.protocol import Message


class Link(Protocol):
    def publish(
        self, topic: str, message: Message, *, qos: int = 0, retain: bool = False
    ) -> None: ...

    def subscribe(self, topic_filter: str, handler: Handler, *, qos: int = 0) -> None: ...

    def next_seq(self) -> int: ...

    def flush(self, timeout_s: float) -> bool:
        """Wait (at most ``timeout_s``) until what was published is off this process; whether
        it is."""
        ...

    def close(self) -> None: ...
