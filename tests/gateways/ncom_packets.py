"""NCOM packets of a known trajectory, written from OxTS's published NCOM description
independently of gateways/ncom.py: the test's INS.

72 bytes, little-endian: sync 0xE7; ms into the GPS minute (uint16); acceleration and angular
rate x, y, z (int24, 1e-4 m/s², 1e-5 rad/s); navigation status; checksum 1; latitude, longitude
(float64, rad); altitude (float32, m); velocity north, east, down (int24, 1e-4 m/s); heading,
pitch, roll (int24, 1e-6 rad); checksum 2; status channel number and 8 bytes; checksum 3.
Each checksum is the sum, modulo 256, of every byte from byte 1 up to it.
"""

from __future__ import annotations

import math
import struct

import numpy as np

from tests.gateways.trajectories import Truth

GPS_EPOCH_UNIX = 315964800  # 1980-01-06 00:00:00 UTC
G = 9.80665
GRADE = 0.01  # trajectories.left_turn: altitude 130 m + 0.01 x


def int24(value: float, unit: float) -> bytes:
    """A value in units of ``unit`` as a two's complement 24-bit integer, little-endian."""
    count = round(value / unit)
    assert -(2**23) < count < 2**23, f"{value} does not fit in 24 bits of {unit}"
    return struct.pack("<i", count)[:3]


def with_checksums(packet: bytearray) -> bytes:
    for at in (22, 61, 71):
        packet[at] = sum(packet[1:at]) % 256
    return bytes(packet)


def packet(
    *,
    ms: int,
    lat_rad: float,
    lon_rad: float,
    alt_m: float,
    velocity_ned: tuple[float, float, float] = (0.0, 0.0, 0.0),
    angles_rad: tuple[float, float, float] = (0.0, 0.0, 0.0),
    accel: tuple[float, float, float] = (0.0, 0.0, -G),
    rates_rps: tuple[float, float, float] = (0.0, 0.0, 0.0),
    navigation: int = 4,
    channel: tuple[int, bytes] = (255, bytes(8)),
) -> bytes:
    number, status = channel
    assert len(status) == 8
    body = bytearray(
        struct.pack("<BH", 0xE7, ms)
        + b"".join(int24(a, 1e-4) for a in accel)
        + b"".join(int24(w, 1e-5) for w in rates_rps)
        + struct.pack("<BBddf", navigation, 0, lat_rad, lon_rad, alt_m)
        + b"".join(int24(v, 1e-4) for v in velocity_ned)
        + b"".join(int24(a, 1e-6) for a in angles_rad)
        + struct.pack("<BB", 0, number)
        + status
        + b"\x00"
    )
    assert len(body) == 72
    return with_checksums(body)


def channel_0(gps_minutes: int, satellites: int = 14, position_mode: int = 6) -> tuple[int, bytes]:
    """Status channel 0: GPS minutes, satellites, position / velocity / attitude modes."""
    return 0, struct.pack("<iBBBB", gps_minutes, satellites, position_mode, position_mode, 0x80)


def channel_16(gps_minus_utc_s: int) -> tuple[int, bytes]:
    """Status channel 16: IMU-to-vehicle angles (valid: byte 6 zero), GPS-UTC in byte 7."""
    return 16, struct.pack("<hhhBb", 0, 0, 0, 0, (gps_minus_utc_s << 1) | 1)


def gps_time(t_unix: float, gps_minus_utc_s: int = 18) -> tuple[int, int]:
    """GPS minutes since the GPS epoch and ms into the minute of a UTC unix time."""
    total_ms = round((t_unix - GPS_EPOCH_UNIX) * 1000) + gps_minus_utc_s * 1000
    minutes, ms = divmod(total_ms, 60000)
    return minutes, ms


def ncom_log(
    truth: Truth,
    *,
    gps_minus_utc_s: int = 18,
    send_utc_offset: bool = True,
    channel_0_every: int = 8,
    first_channel_0: int = 0,
    position_mode: int = 6,
    navigation: list[int] | None = None,
) -> list[bytes]:
    """One packet per sample, cycling the status channels as an INS does: channel 0 every
    ``channel_0_every`` packets (from ``first_channel_0``), 16 half-way between, others
    (innovations, accuracies: zeros here) in the remaining slots."""
    dt = np.gradient(truth.t)
    heading_rate = -np.gradient(np.unwrap(truth.yaw)) / dt  # yaw is counter-clockwise
    pitch = np.arctan(GRADE * np.cos(truth.yaw))  # nose up going up the grade
    out = []
    for i in range(len(truth.t)):
        minutes, ms = gps_time(float(truth.t[i]), gps_minus_utc_s)
        slot = (i - first_channel_0) % channel_0_every
        channel: tuple[int, bytes] = (1 + slot % 3, bytes(8))
        if i >= first_channel_0 and slot == 0:
            channel = channel_0(minutes, position_mode=position_mode)
        elif send_utc_offset and slot == channel_0_every // 2:
            channel = channel_16(gps_minus_utc_s)
        heading = math.radians(float(truth.heading[i]))
        heading = math.atan2(math.sin(heading), math.cos(heading))  # ±π as the INS sends it
        v = float(truth.speed[i])
        p = float(pitch[i])
        # Specific force: what accelerometers feel, gravity included.
        specific_force = (
            float(truth.accel[i]) + G * math.sin(p),
            v * float(heading_rate[i]),  # centripetal, to the right when turning right
            -G * math.cos(p),
        )
        out.append(
            packet(
                ms=ms,
                lat_rad=math.radians(float(truth.lat[i])),
                lon_rad=math.radians(float(truth.lon[i])),
                alt_m=float(truth.alt[i]),
                velocity_ned=(
                    v * math.cos(heading),
                    v * math.sin(heading),
                    -v * GRADE * math.cos(float(truth.yaw[i])),
                ),
                angles_rad=(heading, p, 0.0),
                accel=specific_force,
                rates_rps=(0.0, 0.0, float(heading_rate[i])),
                navigation=4 if navigation is None else navigation[i],
                channel=channel,
            )
        )
    return out
