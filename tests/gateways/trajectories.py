"""Known trajectories in a site's map frame, and device logs of them written from the vendors'
published formats (independently of the parsers under test)."""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass

import numpy as np

from gateways.fix import GnssFix, Rejected
from gateways.states import GatewayState, StateEstimator
from solver.site import Site

SITE = Site.from_dict(
    {
        "name": "test-track",
        "origin": {"lat_deg": 52.0389, "lon_deg": -0.5362, "alt_m": 130.0},
        "x_axis_bearing_deg": 37.5,
    }
)
START = dt.datetime(2026, 12, 18, 23, 59, 50, tzinfo=dt.UTC)  # crosses midnight UTC


def states_of(
    items: list[GnssFix | Rejected], rate_hz: float = 20.0, site: Site | None = None
) -> list[GatewayState]:
    """What a gateway would publish for ``items``."""
    estimator = StateEstimator(site or SITE, rate_hz=rate_hz)
    out = []
    for item in items:
        if isinstance(item, GnssFix) and isinstance(state := estimator.push(item), GatewayState):
            out.append(state)
    return out


@dataclass(frozen=True)
class Truth:
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    accel: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    alt: np.ndarray
    heading: np.ndarray


def left_turn(rate_hz: float = 100.0, duration_s: float = 20.0, site: Site = SITE) -> Truth:
    """From rest, 1.5 m/s² to 12 m/s along x, then a 25 m-radius left turn, then straight."""
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    accel = np.where(t < 8.0, 1.5, 0.0)
    speed = np.cumsum(accel) / rate_hz
    s = np.cumsum(speed) / rate_hz
    curvature = np.where((s > 60.0) & (s < 60.0 + 25.0 * math.pi / 2), 1 / 25.0, 0.0)
    yaw = np.cumsum(curvature * speed) / rate_hz + 0.3
    x = np.cumsum(speed * np.cos(yaw)) / rate_hz - 40.0
    y = np.cumsum(speed * np.sin(yaw)) / rate_hz + 15.0
    alt = 130.0 + 0.01 * x
    lat, lon, h = site.to_wgs84(x, y, alt - site.origin.alt_m)
    heading = site.heading_from_yaw(yaw)
    return Truth(START.timestamp() + t, x, y, yaw, speed, accel, lat, lon, h, heading)


def vbo_text(truth: Truth, *, extra_lines: dict[int, str] | None = None) -> str:
    """Racelogic's VBO structure: latitude and longitude in minutes, longitude positive west,
    velocity km/h, heading degrees from north, time UTC HHMMSS.SS, long accel in g."""
    lines = [
        f"File created on {START:%d/%m/%Y} @ {START:%H:%M}",
        "",
        "[header]",
        "satellites",
        "time",
        "latitude",
        "longitude",
        "velocity kmh",
        "heading",
        "height",
        "Long accel g",
        "Solution type",
        "",
        "[comments]",
        "VBOX 3i log, written by the test",
        "",
        "[column names]",
        "sats time lat long velocity heading height Longacc Solution_Type",
        "",
        "[data]",
    ]
    for i in range(len(truth.t)):
        when = dt.datetime.fromtimestamp(round(truth.t[i], 2), tz=dt.UTC)
        stamp = f"{when:%H%M%S}.{when.microsecond // 10000:02d}"
        lines.append(
            f"013 {stamp} {truth.lat[i] * 60:+.8f} {-truth.lon[i] * 60:+.8f} "
            f"{truth.speed[i] * 3.6:07.3f} {truth.heading[i]:06.2f} {truth.alt[i]:+09.3f} "
            f"{truth.accel[i] / 9.80665:+.4f} 4"
        )
        if extra_lines and i in extra_lines:
            lines.append(extra_lines[i])
    return "\n".join(lines) + "\n"


def _nmea(body: str) -> str:
    checksum = 0
    for ch in body:
        checksum ^= ord(ch)
    return f"${body}*{checksum:02X}"


def _dm(value: float, degree_digits: int) -> str:
    """NMEA's ddmm.mmmmmmm / dddmm.mmmmmmm, unsigned (the hemisphere is its own field)."""
    value = abs(value)
    degrees = int(value)
    return f"{degrees:0{degree_digits}d}{(value - degrees) * 60:010.7f}"


def nmea_lines(truth: Truth, *, quality: int = 4, geoid_sep_m: float = 47.1) -> list[str]:
    """NMEA 0183: per epoch a GGA (MSL altitude + geoid separation), an RMC (knots, course,
    DDMMYY) and a VTG (km/h), talker GN, checksums as the standard defines them."""
    lines = []
    for i in range(len(truth.t)):
        when = dt.datetime.fromtimestamp(round(truth.t[i], 2), tz=dt.UTC)
        hms = f"{when:%H%M%S}.{when.microsecond // 10000:02d}"
        lat = _dm(truth.lat[i], 2) + ("," + ("N" if truth.lat[i] >= 0 else "S"))
        lon = _dm(truth.lon[i], 3) + ("," + ("E" if truth.lon[i] >= 0 else "W"))
        msl = truth.alt[i] - geoid_sep_m
        knots = truth.speed[i] * 3600 / 1852
        lines.append(
            _nmea(
                f"GNGGA,{hms},{lat},{lon},{quality},14,0.7,{msl:.3f},M,{geoid_sep_m:.1f},M,1.0,0000"
            )
        )
        lines.append(
            _nmea(f"GNRMC,{hms},A,{lat},{lon},{knots:.3f},{truth.heading[i]:.2f},{when:%d%m%y},,,D")
        )
        lines.append(
            _nmea(f"GNVTG,{truth.heading[i]:.2f},T,,M,{knots:.3f},N,{truth.speed[i] * 3.6:.3f},K,D")
        )
    return lines


def assert_within_bounds(truth: Truth, states: list[GatewayState]) -> np.ndarray:
    """The issue's bounds for a device's log of ``truth``: GNSS time to the millisecond,
    map-frame position p99 <= 5 cm, speed <= 0.05 m/s, yaw <= 1 deg while moving.  Returns the
    sample of ``truth`` each state is."""
    index = np.searchsorted(truth.t, [s.t for s in states])
    assert np.abs(truth.t[index] - [s.t for s in states]).max() < 1e-3
    position = np.hypot(
        truth.x[index] - [s.x_m for s in states], truth.y[index] - [s.y_m for s in states]
    )
    assert np.percentile(position, 99) <= 0.05, position.max()
    assert np.abs(truth.speed[index] - [s.speed_mps for s in states]).max() <= 0.05
    moving = truth.speed[index] > 0.5
    yaw_error = np.angle(np.exp(1j * (truth.yaw[index] - [s.yaw_rad for s in states])))
    assert np.degrees(np.abs(yaw_error[moving])).max() <= 1.0
    return np.asarray(index)
