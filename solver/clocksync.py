"""How far a sender's clock is from ours, from what arrives: a per-link clock-offset estimate.

A track participant stamps every message with its own clock (``t``: VBOX GPS time, a chassis
PC), which can be off by seconds.  For each message the receiver knows
``d = t_recv - t_sent = latency - skew`` (skew: how far the sender's clock is ahead of ours).
The latency is never negative, so the smallest ``d`` seen is the tightest upper bound on
``-skew`` one-way timing can give:

    offset_s = min over the window of (t_recv - t_sent)        (s)
    t_ours  ~= t_sent + offset_s

A sender's time moved onto our clock this way is late by the link's minimum one-way latency
(unknown without a round trip: about a millisecond on loopback, tens over a cellular modem),
never early, whatever the skew.  Two senders with similar links therefore get consistent times
(a PET between them is off by the difference of their minimum latencies), and a state's age
``now - (t_sent + offset_s)`` is its receive age plus how much later than the fastest it came.

Robust to a step of the sender's clock: a step forward (``d`` falls) is taken at once; a step
back (``d`` rises) only once the window has forgotten the old minimum (``window_s``).  In
between, the sender's states look older than they are, never fresher: the safe side for a
freshness check.  A sustained rise in latency looks exactly like a clock stepping back and is
treated the same way; the window bounds how long either can go unnoticed.

Pure: no clock of its own, times are arguments.  Not thread-safe (``ClockBook`` is).
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass

WINDOW_S = 10.0
BUCKETS = 5


@dataclass(frozen=True)
class OffsetEstimate:
    offset_s: float
    """Add to the sender's time to get ours (s); the minimum of ``t_recv - t_sent``."""
    uncertainty_s: float | None
    """Spread of the per-bucket minima over the window (s): how much the floor of
    ``t_recv - t_sent`` moved (latency jitter, drift, a clock step in progress).  None until
    the window holds two buckets.  It does not include the minimum one-way latency itself,
    which one-way timing cannot see."""
    samples: int
    """Messages in the window."""


class ClockOffset:
    """The clock offset of one sender, estimated over a sliding window of receive time."""

    def __init__(self, *, window_s: float = WINDOW_S, buckets: int = BUCKETS) -> None:
        if window_s <= 0.0 or buckets < 2:
            raise ValueError(f"need window_s > 0 and buckets >= 2 (got {window_s}, {buckets})")
        self.bucket_s = window_s / buckets
        self.buckets = buckets
        # (bucket index on our clock, min d in it, count), oldest first.
        self._mins: deque[tuple[int, float, int]] = deque()

    def observe(self, t_sent: float, t_recv: float) -> None:
        """One message: sent at ``t_sent`` (the sender's clock), received at ``t_recv`` (ours)."""
        d = t_recv - t_sent
        if not math.isfinite(d):
            return
        index = math.floor(t_recv / self.bucket_s)
        if self._mins and index <= self._mins[-1][0]:
            # Same bucket, or our own clock stepped back: both count towards the newest one.
            last, low, n = self._mins[-1]
            self._mins[-1] = (last, min(low, d), n + 1)
        else:
            self._mins.append((index, d, 1))
        newest = self._mins[-1][0]
        while self._mins[0][0] <= newest - self.buckets:
            self._mins.popleft()

    def offset_s(self) -> float | None:
        """``estimate().offset_s`` without the rest of the estimate (per message: O(buckets),
        no allocation of an estimate); None before the first message."""
        if not self._mins:
            return None
        return min(low for _, low, _ in self._mins)

    def estimate(self) -> OffsetEstimate | None:
        """The current estimate, None before the first message."""
        if not self._mins:
            return None
        lows = [low for _, low, _ in self._mins]
        return OffsetEstimate(
            offset_s=min(lows),
            uncertainty_s=max(lows) - min(lows) if len(lows) >= 2 else None,
            samples=sum(n for _, _, n in self._mins),
        )


class ClockBook:
    """Clock offsets of every sender on a field, safe to feed and read from different threads.

    A sender never heard from has offset 0: its clock is taken as ours until it says otherwise.
    """

    def __init__(self, *, window_s: float = WINDOW_S, buckets: int = BUCKETS) -> None:
        self._window_s, self._buckets = window_s, buckets
        self._clocks: dict[str, ClockOffset] = {}
        self._lock = threading.Lock()

    def observe(self, sender: str, t_sent: float, t_recv: float) -> None:
        with self._lock:
            clock = self._clocks.get(sender)
            if clock is None:
                clock = self._clocks[sender] = ClockOffset(
                    window_s=self._window_s, buckets=self._buckets
                )
            clock.observe(t_sent, t_recv)

    def estimate(self, sender: str) -> OffsetEstimate | None:
        with self._lock:
            clock = self._clocks.get(sender)
            return None if clock is None else clock.estimate()

    def offset_s(self, sender: str) -> float:
        with self._lock:
            clock = self._clocks.get(sender)
            offset = None if clock is None else clock.offset_s()
        return 0.0 if offset is None else offset

    def to_local(self, sender: str, t_sender: float) -> float:
        """A time on ``sender``'s clock, on ours (s)."""
        return t_sender + self.offset_s(sender)

    def to_sender(self, sender: str, t_local: float) -> float:
        """A time on our clock, on ``sender``'s (s): e.g. a trajectory's ``t0``."""
        return t_local - self.offset_s(sender)
