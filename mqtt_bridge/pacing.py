"""One fixed-rate loop for every periodic worker (the simulated field's physics, the solver
worker's 10 Hz cycle, the bridge's flushes): ticks start every ``period_s`` on the monotonic
clock, not ``period_s`` after the last tick's work ended (which would add the work's own
duration to every period).

A tick that starts more than ``overrun_s`` late is an overrun: counted, logged (at most once
per ``mqtt_bridge.client.LOG_EVERY_S``, with how many went unlogged), and the schedule starts
again from now rather than running the missed ticks back to back.  Lateness within
``overrun_s`` is caught up on the same grid.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from mqtt_bridge.client import ThrottledLog

log = logging.getLogger(__name__)


class FixedRate:
    """The schedule of one loop: call ``delay()`` (or ``wait()``) once after each tick's work.

    ``what`` names the loop in the overrun warning; ``logger`` is the caller's, so that the
    warning reads as the caller's own.  ``overruns`` and ``worst_overrun_s`` are there for a
    caller to report."""

    def __init__(
        self,
        period_s: float,
        *,
        what: str,
        overrun_s: float = 0.0,
        logger: logging.Logger = log,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if period_s <= 0:
            raise ValueError(f"period_s must be positive, not {period_s}")
        self.period_s = period_s
        self.what = what
        self.overrun_s = overrun_s
        self.overruns = 0
        self.worst_overrun_s = 0.0
        self._clock = clock
        self._throttled = ThrottledLog(logger, clock=clock)
        self._next = clock()

    def delay(self) -> float:
        """Seconds until the next tick is due (0.0 when it is due now), and that tick
        scheduled."""
        now = self._clock()
        self._next += self.period_s
        late = now - self._next
        if late > self.overrun_s:
            self.overruns += 1
            self.worst_overrun_s = max(self.worst_overrun_s, late)
            self._throttled.warning(
                "overrun",
                "%s missed its %.0f ms deadline by %.0f ms",
                self.what,
                1000 * self.period_s,
                1000 * late,
            )
            self._next = now
        return max(0.0, self._next - now)

    def wait(self, stop: threading.Event | None = None) -> bool:
        """Sleep until the next tick; whether ``stop`` is set (at once when it is set while
        waiting).  Without ``stop``, always False."""
        delay = self.delay()
        if stop is not None:
            return stop.wait(delay)
        if delay > 0:
            time.sleep(delay)
        return False
