"""Known trajectories in a site's map frame, and device logs of them written from the vendors'
published formats (independently of the parsers under test)."""

from __future__ import annotations

import datetime as dt
import math
from dataclasses import dataclass

import numpy as np

from solver.site import Site

SITE = Site.from_dict(
    {
        "name": "test-track",
        "origin": {"lat_deg": 52.0389, "lon_deg": -0.5362, "alt_m": 130.0},
        "x_axis_bearing_deg": 37.5,
    }
)
START = dt.datetime(2026, 12, 18, 23, 59, 50, tzinfo=dt.UTC)  # crosses midnight UTC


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
