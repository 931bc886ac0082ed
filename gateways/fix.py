"""One GNSS/INS solution, whatever the device: what every parser yields and the gateway turns
into a state.  Units are SI and angles degrees as the devices give them; times are unix seconds
of GNSS (UTC) time."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

FixQuality = Literal["rtk_fixed", "rtk_float", "dgps", "gps", "dead_reckoning", "none"]
FIX_QUALITIES: tuple[FixQuality, ...] = (
    "rtk_fixed",
    "rtk_float",
    "dgps",
    "gps",
    "dead_reckoning",
    "none",
)


@dataclass(frozen=True)
class GnssFix:
    t: float
    """GNSS time (UTC), unix seconds."""
    lat_deg: float
    lon_deg: float
    alt_m: float | None
    """Height as the device gives it (docs/site.md: use the same height system as the site)."""
    speed_mps: float | None
    """Speed over ground."""
    heading_deg: float | None
    """Degrees clockwise from true north: the course over ground, or the INS's heading."""
    accel_mps2: float | None
    """Longitudinal acceleration, forward positive, when the device measures it."""
    heading_is_attitude: bool = False
    """The heading is the vehicle's own (an INS's), valid at rest; a course over ground is
    noise when the vehicle stands still."""
    yaw_rate_dps: float | None = None
    """Clockwise positive, as the heading (z down)."""
    quality: FixQuality = "gps"
    satellites: int | None = None
    where: str = ""
    """Where it came from, for reports: ``file:line`` in a replay, the port live."""


@dataclass(frozen=True)
class Rejected:
    """A record the parser skipped, and why (a bad checksum, a truncated line, ...)."""

    where: str
    reason: str


class DeviceFormatError(ValueError):
    """A device file that cannot be read at all (no data section, no position column)."""
