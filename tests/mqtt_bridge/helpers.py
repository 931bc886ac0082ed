"""Small helpers shared by the bridge's tests."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from mqtt_bridge.fastcodec import StateWire, decode_fast, to_state_msg
from mqtt_bridge.protocol import Message
from mqtt_bridge.topics import Topic


def wait_until(predicate: Callable[[], object], timeout_s: float = 10.0) -> None:
    """Poll ``predicate`` until it is true or ``timeout_s`` passed (the caller asserts)."""
    deadline = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.02)


def decode_for_topic_fast(topic: str, payload: bytes) -> tuple[Topic, Message]:
    """``decode_fast`` with its states as the codec's messages, to compare the two decoders."""
    parsed, message = decode_fast(topic, payload)
    return parsed, to_state_msg(message) if isinstance(message, StateWire) else message


def listening_addresses(port: int) -> set[str]:
    """IPv4 addresses with a socket listening on ``port`` (Linux /proc/net/tcp)."""
    found = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        address, hex_port = fields[1].split(":")
        if fields[3] == "0A" and int(hex_port, 16) == port:
            found.add(".".join(str(int(address[i : i + 2], 16)) for i in (6, 4, 2, 0)))
    return found
