"""From a device's solutions to a participant's states in the site's map frame, at the rate the
field wants them.

- **Position** through the site (solver/site.py): WGS84 → map frame, with the device's height.
- **Yaw** from the device's heading.  Below ``STILL_MPS`` a GNSS course over ground is noise, so
  a vehicle at rest keeps the last yaw it had while moving (an INS's heading is its attitude,
  valid at rest, and is always taken).
- **Speed** from the device; where it gives none, from successive positions.
- **Acceleration** from the device where it measures it (a VBOX's ``longacc``, an INS);
  otherwise *estimated*: the slope of a least-squares line through the last
  ``ACCEL_WINDOW_S`` of speeds (docs/site.md says so next to the figures).
- **Rate**: a 100 Hz device gives a 20 Hz field every fifth solution: the first solution of
  each 1/rate slot of GNSS time is passed on the moment it arrives, so decimation adds no
  latency.
- **Rejected**: a solution without a fix, or a position jump no vehicle can make (faster than
  ``MAX_SPEED_MPS`` from the last accepted one), is not passed on; it is counted by reason.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field

import numpy as np

from gateways.fix import FixQuality, GnssFix
from solver.site import Site

STILL_MPS = 0.5
MAX_SPEED_MPS = 85.0  # beyond any test-track vehicle; a faster jump is a bad solution
ACCEL_WINDOW_S = 0.25


@dataclass(frozen=True)
class GatewayState:
    t: float
    x_m: float
    y_m: float
    yaw_rad: float
    speed_mps: float
    accel_mps2: float
    fix: FixQuality
    accel_estimated: bool


@dataclass
class StateEstimator:
    site: Site
    rate_hz: float = 20.0
    rejected: collections.Counter[str] = field(default_factory=collections.Counter)
    _last: tuple[float, float, float] | None = None  # t, x, y of the last accepted solution
    _yaw: float | None = None
    _speeds: collections.deque[tuple[float, float]] = field(
        default_factory=lambda: collections.deque(maxlen=64)
    )
    _next_slot: float = -math.inf

    def __post_init__(self) -> None:
        if not (0.0 < self.rate_hz <= 1000.0):
            raise ValueError(f"rate {self.rate_hz} Hz: between 0 and 1,000 Hz")

    def push(self, fix: GnssFix) -> GatewayState | str | None:
        """The state to publish for ``fix``; ``"kind: details"`` if it is rejected; None if it
        falls in a slot already published (decimation) — it still updates the estimates."""
        if fix.quality == "none":
            self.rejected["no fix"] += 1
            return "no fix"
        x, y, _ = self.site.to_map(fix.lat_deg, fix.lon_deg, fix.alt_m)
        x_m, y_m = float(x), float(y)
        if self._last is not None:
            t0, x0, y0 = self._last
            dt = fix.t - t0
            if dt <= 0.0:
                self.rejected["time not increasing"] += 1
                return f"time not increasing: {fix.t:.3f} after {t0:.3f}"
            jump = math.hypot(x_m - x0, y_m - y0)
            if jump / dt > MAX_SPEED_MPS:
                self.rejected["position jump"] += 1
                return f"position jump: {jump:.1f} m in {dt * 1000:.0f} ms"
            derived_speed = jump / dt
        else:
            derived_speed = 0.0
        speed = fix.speed_mps if fix.speed_mps is not None else derived_speed
        if fix.heading_deg is not None and (
            speed >= STILL_MPS or self._yaw is None or fix.heading_is_attitude
        ):
            self._yaw = float(self.site.yaw_from_heading(fix.heading_deg))
        elif fix.heading_deg is None and self._last is not None and derived_speed >= STILL_MPS:
            self._yaw = math.atan2(y_m - self._last[2], x_m - self._last[1])
        self._last = (fix.t, x_m, y_m)
        self._speeds.append((fix.t, speed))
        if fix.accel_mps2 is not None:
            accel, estimated = fix.accel_mps2, False
        else:
            accel, estimated = self._estimated_accel(fix.t), True
        if fix.t < self._next_slot:
            return None
        period = 1.0 / self.rate_hz
        self._next_slot = (math.floor(fix.t / period + 1e-9) + 1) * period
        return GatewayState(
            t=fix.t,
            x_m=x_m,
            y_m=y_m,
            yaw_rad=0.0 if self._yaw is None else self._yaw,
            speed_mps=speed,
            accel_mps2=accel,
            fix=fix.quality,
            accel_estimated=estimated,
        )

    def _estimated_accel(self, now: float) -> float:
        recent = [(t, v) for t, v in self._speeds if now - t <= ACCEL_WINDOW_S + 1e-9]
        if len(recent) < 2:
            return 0.0
        t, v = np.array(recent).T
        t = t - t.mean()
        spread = float((t * t).sum())
        return 0.0 if spread <= 0.0 else float((t * (v - v.mean())).sum() / spread)
