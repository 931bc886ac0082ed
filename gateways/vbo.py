"""Racelogic VBOX ``.vbo`` logs, from Racelogic's published file structure.

A VBO file is text: an optional ``File created on DD/MM/YYYY @ HH:MM`` line, then sections
headed ``[header]`` (one channel name per line, sometimes with its unit, e.g. ``velocity
knots``), ``[channel units]``, ``[comments]``, ``[module information]``, ... ``[column names]``
(the data's column names, space separated) and ``[data]`` (one sample per line, space
separated, in those columns).  The columns read here:

- ``sats``: satellites in use;
- ``time``: UTC since midnight, ``HHMMSS.SS``;
- ``lat``: latitude in **minutes**, north positive (``+3119.408424`` is 51.99014° N);
- ``long``: longitude in **minutes**, **west positive** (``+00062.635139`` is 1.04392° W);
- ``velocity``: km/h (knots where the header says ``velocity knots``);
- ``heading``: degrees clockwise from north;
- ``height``: metres above sea level, as the VBOX's GNSS engine models it;
- optional: ``longacc`` (longitudinal acceleration, g, forward positive), ``solution_type``
  (0 none, 1 GNSS only, 2 DGPS, 3 RTK float, 4 RTK fixed, 5 fixed position, 6 IMU coast),
  ``date`` (``DDMMYY``), ``yawrate`` (deg/s) — names compared without case, ``_``, ``-``.

The date of the samples comes from a ``date`` column, else the ``File created`` line, else the
caller (``date=``).  A sample that cannot be read is skipped with its line and the reason.
"""

from __future__ import annotations

import datetime as dt
import math
import re
from collections.abc import Iterable, Iterator
from typing import Any

from gateways.fix import DeviceFormatError, FixQuality, GnssFix, Rejected

G = 9.80665
KNOT_MPS = 1852.0 / 3600.0
SOLUTION_TYPES: dict[int, FixQuality] = {
    0: "none",
    1: "gps",
    2: "dgps",
    3: "rtk_float",
    4: "rtk_fixed",
    5: "gps",  # a surveyed, locked position: a base station's mode, not a vehicle's
    6: "dead_reckoning",
}
_CREATED = re.compile(r"file created on\s+(\d{1,2})/(\d{1,2})/(\d{4})", re.IGNORECASE)
_SECTION = re.compile(r"^\[(.+)\]$")
_ALIASES = {
    "sats": "sats",
    "satellites": "sats",
    "time": "time",
    "lat": "lat",
    "latitude": "lat",
    "long": "long",
    "lon": "long",
    "longitude": "long",
    "velocity": "velocity",
    "heading": "heading",
    "height": "height",
    "longacc": "longacc",
    "longaccel": "longacc",
    "longaccg": "longacc",
    "solutiontype": "solution_type",
    "date": "date",
    "yawrate": "yawrate",
}
REQUIRED = ("time", "lat", "long")


def _key(name: str) -> str:
    return re.sub(r"[\s_\-]", "", name).lower()


def read_vbo(
    lines: Iterable[str], *, name: str = "vbo", date: dt.date | None = None
) -> Iterator[GnssFix | Rejected]:
    """The samples of a VBO file, in order; ``Rejected`` for each line that cannot be read.

    Raises ``DeviceFormatError`` for a file that is not a VBO log at all.
    """
    section = ""
    header: list[str] = []
    columns: dict[str, int] | None = None
    knots = False
    created: dt.date | None = None
    previous_s: float | None = None
    day_offset = 0
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        where = f"{name}:{number}"
        if not line:
            continue
        if section != "data":
            match = _CREATED.search(line)
            if match and created is None:
                day, month, year = (int(g) for g in match.groups())
                try:
                    created = dt.date(year, month, day)
                except ValueError:
                    raise DeviceFormatError(f"{where}: no such date in {line!r}") from None
                continue
        heading = _SECTION.match(line)
        if heading:
            section = heading.group(1).strip().lower()
            if section == "data":
                if columns is None:
                    raise DeviceFormatError(f"{where}: [data] before [column names]")
                knots = any(_key(h).startswith("velocity") and "knot" in h.lower() for h in header)
            continue
        if section == "header":
            header.append(line)
        elif section == "column names":
            names = [_ALIASES.get(_key(n)) for n in line.split()]
            columns = {n: i for i, n in enumerate(names) if n is not None}
            missing = [c for c in REQUIRED if c not in columns]
            if missing:
                raise DeviceFormatError(
                    f"{where}: the columns have no {', '.join(missing)} ({line!r})"
                )
        elif section == "data":
            assert columns is not None
            try:
                fix_s, fix = _sample(line.split(), columns, knots, where)
            except _Bad as bad:
                yield Rejected(where, str(bad))
                continue
            log_day = fix.pop("day", None) or created or date
            if log_day is None:
                raise DeviceFormatError(
                    f"{where}: no date in the file (no date column, no 'File created on' "
                    "line): give the date of the log"
                )
            if previous_s is not None and fix_s < previous_s - 43200.0:
                day_offset += 1  # past midnight
            previous_s = fix_s
            midnight = dt.datetime.combine(
                log_day + dt.timedelta(days=day_offset), dt.time(), tzinfo=dt.UTC
            )
            yield GnssFix(t=midnight.timestamp() + fix_s, where=where, **fix)
    if columns is None:
        raise DeviceFormatError(f"{name}: no [column names] section: not a VBO file")


class _Bad(ValueError):
    pass


def _sample(
    fields: list[str], columns: dict[str, int], knots: bool, where: str
) -> tuple[float, dict[str, Any]]:
    if len(fields) <= max(columns.values()):
        raise _Bad(f"truncated: {len(fields)} fields, the columns need {max(columns.values()) + 1}")

    def number(column: str) -> float | None:
        index = columns.get(column)
        if index is None:
            return None
        try:
            value = float(fields[index])
        except ValueError:
            raise _Bad(f"{column}: {fields[index]!r} is not a number") from None
        if not math.isfinite(value):
            raise _Bad(f"{column}: {fields[index]!r} is not a finite number")
        return value

    stamp = fields[columns["time"]]
    if not re.fullmatch(r"\d{6}(\.\d+)?", stamp):
        raise _Bad(f"time: {stamp!r} is not HHMMSS.SS")
    hours, minutes, seconds = int(stamp[0:2]), int(stamp[2:4]), float(stamp[4:])
    if hours > 23 or minutes > 59 or seconds >= 60.0:
        raise _Bad(f"time: {stamp!r} is not a time of day")
    lat_min, lon_min_west = number("lat"), number("long")
    assert lat_min is not None and lon_min_west is not None
    lat_deg, lon_deg = lat_min / 60.0, -lon_min_west / 60.0
    if not (-90.0 <= lat_deg <= 90.0) or not (-180.0 <= lon_deg <= 180.0):
        raise _Bad(f"position {lat_min} / {lon_min_west} minutes is not on Earth")
    velocity = number("velocity")
    accel_g = number("longacc")
    solution = number("solution_type")
    sats = number("sats")
    quality: FixQuality
    if solution is not None:
        quality = SOLUTION_TYPES.get(int(solution), "none")
    else:
        quality = "gps" if sats is None or sats >= 4 else "none"
    fix: dict[str, Any] = {
        "lat_deg": lat_deg,
        "lon_deg": lon_deg,
        "alt_m": number("height"),
        "speed_mps": None if velocity is None else velocity * (KNOT_MPS if knots else 1 / 3.6),
        "heading_deg": number("heading"),
        "accel_mps2": None if accel_g is None else accel_g * G,
        "yaw_rate_dps": number("yawrate"),
        "quality": quality,
        "satellites": None if sats is None else int(sats) & 0x3F,  # high bits: flags
    }
    if "date" in columns:
        stamp = fields[columns["date"]]
        try:
            fix["day"] = dt.datetime.strptime(stamp, "%d%m%y").date()
        except ValueError:
            raise _Bad(f"date: {stamp!r} is not DDMMYY") from None
    return hours * 3600.0 + minutes * 60.0 + seconds, fix
