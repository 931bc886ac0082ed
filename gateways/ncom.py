"""An OxTS inertial navigation system's NCOM output, from OxTS's published NCOM description (the
NCOM manual and OxTS's reference decoder, github.com/OxfordTechnicalSolutions/NCOMdecoder).

A packet is 72 bytes, little-endian, at the INS's output rate (100 Hz typically): one per UDP
datagram, to port 3000 by default, or back to back in a ``.ncom`` file.  Signed 24-bit fields
are two's complement; ``0x800000`` in one means "no value".

- Batch A, bytes 0-22: sync ``0xE7``; time (uint16, ms into the GPS minute, 0-59,999);
  acceleration x, y, z (int24, 1e-4 m/s²) and angular rate x, y, z (int24, 1e-5 rad/s) in the
  vehicle frame (x forward, y right, z down); the navigation status (byte 21); checksum 1.
- Batch B, bytes 23-61: latitude, longitude (float64, radians); altitude (float32, m, as the
  INS is configured to give it: docs/site.md, use the site's height system); velocity north,
  east, down (int24, 1e-4 m/s); heading, pitch, roll (int24, 1e-6 rad; heading clockwise from
  true north in ±π, pitch positive nose up); checksum 2.
- Batch S, bytes 62-71: a status channel's number (byte 62) and its 8 bytes, cycling through
  the channels packet by packet; checksum 3.
- Checksum k is the 8-bit sum of the bytes from byte 1 up to the one before it: checksum 1 of
  bytes 1-21, checksum 2 of 1-60 (checksum 1 included), checksum 3 of 1-70.  OxTS's decoder
  checks checksum 3 alone; all three are checked here, so a stray ``0xE7`` in garbage passes for
  a packet one time in 2^24 rather than in 256.

The navigation status: 0 nothing, 1 raw IMU only, 2 initialising (approximate GNSS-only
position and velocity, no attitude), 3 locking (strapdown navigation running, not yet to
specification), **4 locked: the real-time solution**, the only one to the INS's specification;
6 firmware expired, 7 blocked, 10 status only, 20-22 trigger packets (an event on an input, sent
between the regular packets; skipped silently); the rest are reserved.  A packet of any other
status than 4 is a ``Rejected`` with the status named, rather than a ``GnssFix`` of quality
"none": its position and heading are approximate or missing, so it is no solution at all, and
the estimator would only count it as "no fix", losing which state the INS is in and where in
the log it was (an INS locking for 40 s at start-up says so with its offsets).

Time: the GPS minute (int32, minutes since 1980-01-06 00:00 GPS) comes in status channel 0,
bytes 0-3, every few packets; in between it is counted on from the millisecond field wrapping
round.  A packet before the first channel 0 has no absolute time and is rejected.  ``t`` is
unix seconds of UTC, as the other readers give it: GPS time less GPS-UTC, which status channel
16 gives in byte 7 (bit 0 set when valid; the signed byte shifted right by one).  Until that
channel arrives it is taken as 18 s, the offset since 2017-01-01: only a leap second added
later would make the first packets of a log whole seconds out.  GPS time
has no days, so midnight UTC is no event here.

Also from channel 0: satellites (byte 4) and the GNSS position mode (byte 5; bit 7 set: not
valid) as the fix: RTK integer ``rtk_fixed``, RTK float ``rtk_float``, differential, SBAS,
OmniSTAR, CDGPS ``dgps``, SPS ``gps``, and none, search, Doppler, no data or blanked
``dead_reckoning``: the INS is locked, so its solution is good, but coasting on its IMU.

- **Speed** is horizontal, from the north and east velocities.
- **Heading** is the INS's: the vehicle's x axis, not the course over ground.
- **Acceleration** is forward, x: NCOM's accelerations are what the accelerometers measure
  (specific force), gravity included: OxTS's decoder adds the gravity vector to them (and takes
  the Coriolis term out) to derive the ISO 8855 vehicle accelerations.  So ``Ax − g sin(pitch)``;
  the Coriolis and transport terms, under 0.01 m/s² below 60 m/s, are left in.
- **Yaw rate** is the z rate in deg/s: z points down, so positive is clockwise seen from above,
  the sense of the heading.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator
from dataclasses import dataclass

from gateways.fix import FixQuality, GnssFix, Rejected

PACKET_LENGTH = 72
SYNC = 0xE7
UDP_PORT = 3000
G = 9.80665  # local gravity is within 0.3%: 0.003 m/s² of g sin(pitch) on a 10% grade
GPS_EPOCH_UNIX = 315964800  # 1980-01-06 00:00:00 UTC
DEFAULT_GPS_MINUS_UTC_S = 18  # since 2017-01-01, until status channel 16 says otherwise
MINUTE_MS = 60000
LOCKED = 4
TRIGGERS = (20, 21, 22)
NAVIGATION_STATUS = {
    0: "no data",
    1: "raw IMU measurements only",
    2: "initialising",
    3: "locking",
    5: "unlocked",
    6: "firmware expired",
    7: "firmware blocked",
    10: "status only",
}
POSITION_MODES: dict[int, FixQuality] = {
    0: "dead_reckoning",  # none
    1: "dead_reckoning",  # search
    2: "dead_reckoning",  # Doppler: velocity but no position from the GNSS
    3: "gps",  # SPS
    4: "dgps",  # differential
    5: "rtk_float",
    6: "rtk_fixed",  # RTK integer
    7: "dgps",  # WAAS
    8: "dgps",  # OmniSTAR (VBS)
    9: "dgps",  # OmniSTAR HP: decimetres, not RTK
    10: "dead_reckoning",  # no data
    11: "dead_reckoning",  # blanked
    12: "dead_reckoning",  # Doppler (post-processed; likewise up to 16)
    13: "gps",
    14: "dgps",
    15: "rtk_float",
    16: "rtk_fixed",
    17: "dgps",  # OmniSTAR XP
    18: "dgps",  # CDGPS
    20: "dead_reckoning",  # gx Doppler, SPS, differential, float, integer
    21: "gps",
    22: "dgps",
    23: "rtk_float",
    24: "rtk_fixed",
    25: "dead_reckoning",  # ix Doppler, SPS, differential, float, integer
    26: "gps",
    27: "dgps",
    28: "rtk_float",
    29: "rtk_fixed",
}
UNKNOWN_MODE: FixQuality = "gps"  # "not recognised", "unknown": claim no better than SPS
_INVALID_24 = -0x800000
# Batch A's time, accelerations, rates; batch B's position, velocities, angles.
_BATCH_A = struct.Struct("<xH9s9sB")
_BATCH_B = struct.Struct("<23xddf9s9s")


def _int24s(raw: bytes) -> list[int | None]:
    """Three little-endian signed 24-bit integers; None for the invalid value."""
    out: list[int | None] = []
    for i in range(0, 9, 3):
        value = int.from_bytes(raw[i : i + 3], "little", signed=True)
        out.append(None if value == _INVALID_24 else value)
    return out


def checksum_problem(packet: bytes) -> str | None:
    """What is wrong with a 72-byte packet's checksums, or None."""
    for number, at, batch in ((1, 22, "A"), (2, 61, "B"), (3, 71, "S")):
        if sum(packet[1:at]) & 0xFF != packet[at]:
            return f"checksum {number} (bytes 1-{at - 1}) does not match: batch {batch} is damaged"
    return None


@dataclass
class _Status:
    """What the status channels have said so far."""

    minutes: int | None = None
    millis: int | None = None
    gps_minus_utc_s: int = DEFAULT_GPS_MINUS_UTC_S
    satellites: int | None = None
    quality: FixQuality = UNKNOWN_MODE


class NcomReader:
    """Feed it one packet at a time (``push``): a UDP datagram, the INS sending one packet in
    each, or a packet ``read_ncom`` found in a file.  It keeps the status channels' time."""

    def __init__(self) -> None:
        self._status = _Status()

    def push(self, datagram: bytes, where: str) -> Iterator[GnssFix | Rejected]:
        if len(datagram) != PACKET_LENGTH:
            yield Rejected(where, f"{len(datagram)} bytes: an NCOM packet is {PACKET_LENGTH}")
            return
        if datagram[0] != SYNC:
            yield Rejected(where, f"starts with 0x{datagram[0]:02X}, not the sync byte 0xE7")
            return
        problem = checksum_problem(datagram)
        if problem is not None:
            yield Rejected(where, problem)
            return
        navigation = datagram[21]
        if navigation in TRIGGERS:
            return  # an input's event between the regular packets, not a solution of its own
        millis = datagram[1] | datagram[2] << 8
        if navigation in (2, 3, LOCKED) and millis >= MINUTE_MS:
            yield Rejected(where, f"time {millis} ms is not within a minute")
            return
        if navigation in (2, 3, LOCKED, 10):  # the others' time and status are not valid yet
            self._read_status(datagram, navigation)
        if navigation != LOCKED:
            state = NAVIGATION_STATUS.get(navigation, "reserved")
            yield Rejected(where, f"navigation status {navigation} ({state}): not real-time")
            return
        status = self._status
        if status.minutes is None or status.millis is None:
            yield Rejected(where, "no GPS time yet: no status channel 0 (GPS minutes) so far")
            return
        yield _fix(datagram, self._t(), status, where)

    def _read_status(self, packet: bytes, navigation: int) -> None:
        status = self._status
        if navigation != 10:  # a status-only packet's time field is not a time
            millis = packet[1] | packet[2] << 8
            wrapped = status.millis is not None and millis < status.millis - MINUTE_MS // 2
            if wrapped and status.minutes is not None:
                status.minutes += 1  # round the minute; a few ms back is reordering
            status.millis = millis
        channel, data = packet[62], packet[63:71]
        if channel == 0:
            status.minutes = int.from_bytes(data[0:4], "little", signed=True)
            status.satellites = None if data[4] & 0x80 else data[4]
            status.quality = (
                UNKNOWN_MODE if data[5] & 0x80 else POSITION_MODES.get(data[5], UNKNOWN_MODE)
            )
        elif channel == 16 and data[7] & 0x01:
            status.gps_minus_utc_s = int.from_bytes(data[7:8], "little", signed=True) >> 1

    def _t(self) -> float:
        status = self._status
        assert status.minutes is not None and status.millis is not None
        # Integer milliseconds first: the float keeps them exactly through the arithmetic.
        ms = status.minutes * MINUTE_MS + status.millis - status.gps_minus_utc_s * 1000
        return GPS_EPOCH_UNIX + ms / 1000.0


def _fix(packet: bytes, t: float, status: _Status, where: str) -> GnssFix | Rejected:
    _, accel, rates, _ = _BATCH_A.unpack_from(packet)
    lat, lon, alt, velocity, angles = _BATCH_B.unpack_from(packet)
    lat_deg, lon_deg = math.degrees(lat), math.degrees(lon)
    if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0 and math.isfinite(alt)):
        return Rejected(where, f"position {lat_deg}, {lon_deg}, {alt} m is not on Earth")
    ax, _, _ = _int24s(accel)
    _, _, wz = _int24s(rates)
    vn, ve, _ = _int24s(velocity)
    heading, pitch, _ = _int24s(angles)
    accel_mps2 = None
    if ax is not None and pitch is not None:
        accel_mps2 = ax * 1e-4 - G * math.sin(pitch * 1e-6)  # the gravity the x axis feels
    return GnssFix(
        t=t,
        lat_deg=lat_deg,
        lon_deg=lon_deg,
        alt_m=float(alt),
        speed_mps=None if vn is None or ve is None else math.hypot(vn, ve) * 1e-4,
        heading_deg=None if heading is None else math.degrees(heading * 1e-6) % 360.0,
        heading_is_attitude=True,
        accel_mps2=accel_mps2,
        yaw_rate_dps=None if wz is None else math.degrees(wz * 1e-5),
        quality=status.quality,
        satellites=status.satellites,
        where=where,
    )


def _valid_at(data: bytes, at: int) -> bool:
    packet = data[at : at + PACKET_LENGTH]
    return len(packet) == PACKET_LENGTH and checksum_problem(packet) is None


def read_ncom(data: bytes, *, name: str = "ncom") -> Iterator[GnssFix | Rejected]:
    """The solutions of an NCOM file, in order; a ``Rejected`` (``name@byte offset``) for each
    damaged packet, run of bytes that are no packet, truncated packet and unusable solution.

    Packets are found by their sync byte and checksums, so garbage between them costs only
    itself.  A packet whose checksums fail is reported as a damaged packet when the next one
    starts right after it (or the file ends there) and no valid packet starts inside it;
    otherwise its sync byte is taken for garbage and the search goes on from the next byte.
    """
    reader = NcomReader()
    at = 0
    skipped: int | None = None  # where the run of bytes that are no packet began

    def skip_report(end: int) -> Iterator[Rejected]:
        nonlocal skipped
        if skipped is not None:
            size = end - skipped
            if data[skipped] == SYNC and size < PACKET_LENGTH:
                reason = f"truncated packet: {size} of {PACKET_LENGTH} bytes"
            else:
                reason = f"{size} bytes skipped: no NCOM packet in them"
            yield Rejected(f"{name}@{skipped}", reason)
            skipped = None

    while at < len(data):
        start = data.find(SYNC, at)
        if start < 0:
            skipped = at if skipped is None else skipped
            break
        if start > at and skipped is None:
            skipped = at
        end = start + PACKET_LENGTH
        if end > len(data):
            yield from skip_report(start)
            yield Rejected(
                f"{name}@{start}", f"truncated packet: {len(data) - start} of {PACKET_LENGTH} bytes"
            )
            return
        damaged = checksum_problem(data[start:end]) is not None
        if damaged and not (
            (end == len(data) or data[end] == SYNC)
            and not any(_valid_at(data, i) for i in range(start + 1, end) if data[i] == SYNC)
        ):
            skipped = start if skipped is None else skipped
            at = start + 1
            continue
        yield from skip_report(start)
        yield from reader.push(data[start:end], f"{name}@{start}")
        at = end
    yield from skip_report(len(data))
