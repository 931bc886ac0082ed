"""Link statistics of a field, as seen from the cloud: per participant the state rate, one-way
latency, loss by sequence gaps, and the round-trip time of its commands; plus a lag histogram.

One ``LinkStats`` is fed from one thread (an MQTT reader); ``snapshot()`` may be called from any
other.  The hot path (``on_state``) is a few attribute updates and two deque appends, because at
20,000 states/s every microsecond is 2 % of a core.

Latency is ``received − t`` (receiver clock minus sender clock): meaningful when the clocks are
synchronised (GNSS on the field, NTP in the cloud), as docs/protocol.md says.  Round-trip time is
``ack received − control t``: both are cloud clocks.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

WINDOW = 64
"""Samples kept per link for the rate and latency figures (3.2 s at 20 Hz)."""
RATE_WINDOW_S = 2.0
ACK_TIMEOUT_S = 10.0
"""A control without an ack after this long counts as unacknowledged."""


def quantile(values: list[float], q: float) -> float | None:
    """The ``q`` quantile (nearest rank) of ``values``, None when empty."""
    if not values:
        return None
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, math.ceil(q * len(ordered)) - 1))]


@dataclass
class LinkMeter:
    """One participant's link.  Counters are totals since the bridge started."""

    participant: str
    states: int = 0
    last_seq: int | None = None
    lost: int = 0
    duplicates: int = 0
    restarts: int = 0
    last_received: float | None = None
    arrivals: deque[float] = field(default_factory=lambda: deque(maxlen=WINDOW))
    latencies_s: deque[float] = field(default_factory=lambda: deque(maxlen=WINDOW))
    rtts_s: deque[float] = field(default_factory=lambda: deque(maxlen=WINDOW))
    commands: int = 0
    acks: int = 0
    nacks: int = 0
    unacked: int = 0

    def snapshot(self, now: float) -> dict[str, Any]:
        # list(deque) copies in one C call, under the GIL: the reader thread may be appending.
        arrivals = list(self.arrivals)
        latencies = [x * 1e3 for x in list(self.latencies_s)]
        rtts = [x * 1e3 for x in list(self.rtts_s)]
        recent = [t for t in arrivals if now - t <= RATE_WINDOW_S]
        return {
            "participant": self.participant,
            "rate_hz": len(recent) / RATE_WINDOW_S,
            "age_s": None if self.last_received is None else now - self.last_received,
            "latency_ms_p50": quantile(latencies, 0.5),
            "latency_ms_p99": quantile(latencies, 0.99),
            "latency_ms_last": latencies[-1] if latencies else None,
            "states": self.states,
            "last_seq": self.last_seq,
            "lost": self.lost,
            "duplicates": self.duplicates,
            "restarts": self.restarts,
            "commands": self.commands,
            "acks": self.acks,
            "nacks": self.nacks,
            "unacked": self.unacked,
            "rtt_ms_last": rtts[-1] if rtts else None,
            "rtt_ms_p50": quantile(rtts, 0.5),
            "rtt_ms_max": max(rtts) if rtts else None,
        }


class LinkStats:
    """Every participant's ``LinkMeter`` of one field."""

    def __init__(self) -> None:
        self.links: dict[str, LinkMeter] = {}
        # cmd_id -> (participant, control's t): controls waiting for their ack.
        self._pending: dict[str, tuple[str, float]] = {}

    def _link(self, participant: str) -> LinkMeter:
        link = self.links.get(participant)
        if link is None:
            link = self.links[participant] = LinkMeter(participant)
        return link

    def on_state(self, participant: str, seq: int, t_sent: float, received: float) -> None:
        link = self.links.get(participant) or self._link(participant)
        last = link.last_seq
        if last is not None:
            if seq > last + 1:
                link.lost += seq - last - 1
            elif seq == last:
                link.duplicates += 1
                return
            elif seq < last:
                link.restarts += 1  # the sender restarted its counter: no loss to infer
        link.last_seq = seq
        link.states += 1
        link.last_received = received
        link.arrivals.append(received)
        link.latencies_s.append(received - t_sent)

    def on_control(self, participant: str, cmd_id: str, t_sent: float, received: float) -> None:
        """A control sent to ``participant`` (it will be acknowledged)."""
        self._link(participant).commands += 1
        self._pending[cmd_id] = (participant, t_sent)
        if len(self._pending) > 1000:
            self.expire(received)

    def on_ack(self, participant: str, cmd_id: str, ok: bool, received: float) -> None:
        link = self._link(participant)
        if ok:
            link.acks += 1
        else:
            link.nacks += 1
        pending = self._pending.pop(cmd_id, None)
        if pending is not None:
            link.rtts_s.append(received - pending[1])

    def expire(self, now: float) -> None:
        """Count controls older than ``ACK_TIMEOUT_S`` without an ack as unacknowledged."""
        for cmd_id, (participant, t_sent) in list(self._pending.items()):
            # pop, not del: the reader thread may expire or ack the same control meanwhile.
            if now - t_sent > ACK_TIMEOUT_S and self._pending.pop(cmd_id, None) is not None:
                self._link(participant).unacked += 1

    def snapshot(self, now: float | None = None) -> list[dict[str, Any]]:
        now = time.time() if now is None else now
        self.expire(now)
        return [link.snapshot(now) for link in list(self.links.values())]

    def totals(self) -> dict[str, int]:
        links = list(self.links.values())
        return {
            "states": sum(link.states for link in links),
            "lost": sum(link.lost for link in links),
            "duplicates": sum(link.duplicates for link in links),
            "restarts": sum(link.restarts for link in links),
        }


class LagHistogram:
    """Lags in fixed bins (``resolution_ms`` wide up to ``max_ms``; above counts as ``max_ms``),
    so that p50 / p99 over millions of samples cost one array."""

    def __init__(self, *, resolution_ms: float = 0.1, max_ms: float = 60_000.0) -> None:
        self.resolution_ms = resolution_ms
        self._bins = int(max_ms / resolution_ms) + 1
        self._counts = np.zeros(self._bins, dtype=np.int64)
        self.count = 0
        self.max_ms = 0.0

    def add(self, lags_s: np.ndarray | list[float]) -> None:
        lags_ms = np.asarray(lags_s, dtype=np.float64) * 1e3
        if lags_ms.size == 0:
            return
        index = np.clip(lags_ms / self.resolution_ms, 0, self._bins - 1).astype(np.int64)
        # In place: a bincount would allocate and add all the bins (600,001 by default,
        # ~1 ms) for every batch, however few lags it holds.
        np.add.at(self._counts, index, 1)
        self.count += int(lags_ms.size)
        self.max_ms = max(self.max_ms, float(lags_ms.max()))

    def quantile_ms(self, q: float) -> float | None:
        if self.count == 0:
            return None
        rank = max(1, math.ceil(q * self.count))
        index = int(np.searchsorted(np.cumsum(self._counts), rank))
        return (index + 1) * self.resolution_ms  # upper edge of the bin: never optimistic

    def summary(self) -> dict[str, float | int | None]:
        return {
            "count": self.count,
            "p50": self.quantile_ms(0.5),
            "p99": self.quantile_ms(0.99),
            "max": self.max_ms if self.count else None,
        }
