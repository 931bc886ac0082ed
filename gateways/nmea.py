"""Any GNSS receiver's NMEA 0183 output: GGA and RMC (VTG where present), checksums verified.

Parsing is pynmea2's; this module decides what one solution is.  A receiver sends one GGA and
one RMC per epoch, with the same time of day, in an order of its own; VTG carries no time and
belongs to the epoch it follows.  An epoch is passed on as soon as its GGA and RMC are both in
(nothing waits for a VTG), or when a sentence of the next epoch arrives first.

- Position from GGA (RMC where GGA is missing); the height is GGA's altitude above mean sea
  level plus its geoid separation, i.e. ellipsoidal, as solver/site.py wants it.
- GGA's quality: 4 ``rtk_fixed``, 5 ``rtk_float``, 2 ``dgps``, 1 ``gps``, 6 ``dead_reckoning``,
  0 ``none`` (3, PPS, as ``gps``); an RMC with status ``V`` is ``none``.
- Speed and course over ground from RMC (knots), or VTG (km/h) when it is there.
- The date from RMC; before the first RMC, the caller's ``date``.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import pynmea2

from gateways.fix import FixQuality, GnssFix, Rejected

KNOT_MPS = 1852.0 / 3600.0
GGA_QUALITY: dict[int, FixQuality] = {
    0: "none",
    1: "gps",
    2: "dgps",
    3: "gps",
    4: "rtk_fixed",
    5: "rtk_float",
    6: "dead_reckoning",
}


@dataclass
class _Epoch:
    time: dt.time
    where: str
    gga: pynmea2.GGA | None = None
    rmc: pynmea2.RMC | None = None
    vtg: pynmea2.VTG | None = None

    @property
    def complete(self) -> bool:
        return self.gga is not None and self.rmc is not None


class NmeaReader:
    """Feed it lines (``push``); it yields solutions and rejections as epochs complete."""

    def __init__(self, *, name: str = "nmea", date: dt.date | None = None) -> None:
        self.name = name
        self.date = date
        self._epoch: _Epoch | None = None
        self._previous: dt.datetime | None = None

    def push(self, line: str, where: str) -> Iterator[GnssFix | Rejected]:
        text = line.strip()
        if not text:
            return
        if not text.startswith("$"):
            yield Rejected(where, f"not an NMEA sentence: {text[:40]!r}")
            return
        try:
            sentence = pynmea2.parse(text, check=True)
        except pynmea2.ChecksumError as bad:
            yield Rejected(where, f"checksum: {bad.args[0]}")
            return
        except (pynmea2.ParseError, ValueError, TypeError) as bad:
            yield Rejected(where, f"unreadable sentence: {bad.args[0] if bad.args else bad}")
            return
        if isinstance(sentence, pynmea2.VTG):
            if self._epoch is not None:
                self._epoch.vtg = sentence
            return
        if not isinstance(sentence, pynmea2.GGA | pynmea2.RMC):
            return  # GSA, GSV, ... carry nothing a state needs
        stamp = getattr(sentence, "timestamp", None)
        if not isinstance(stamp, dt.time):
            yield Rejected(where, f"{sentence.sentence_type} without a time of day")
            return
        if self._epoch is not None and self._epoch.time != stamp:
            yield from self._flush()
        if self._epoch is None:
            self._epoch = _Epoch(stamp, where)
        if isinstance(sentence, pynmea2.GGA):
            self._epoch.gga = sentence
        else:
            self._epoch.rmc = sentence
            if isinstance(sentence.datestamp, dt.date):
                self.date = sentence.datestamp
        if self._epoch.complete:
            yield from self._flush()

    def finish(self) -> Iterator[GnssFix | Rejected]:
        """The last epoch, complete or not."""
        yield from self._flush()

    def _flush(self) -> Iterator[GnssFix | Rejected]:
        epoch, self._epoch = self._epoch, None
        if epoch is None:
            return
        if self.date is None:
            yield Rejected(epoch.where, "no date yet (no RMC so far): give the date of the log")
            return
        when = dt.datetime.combine(self.date, epoch.time.replace(tzinfo=None), tzinfo=dt.UTC)
        if self._previous is not None and when < self._previous - dt.timedelta(hours=12):
            when += dt.timedelta(days=1)  # past midnight before the next RMC's date
        self._previous = when
        try:
            yield _solution(epoch, when.timestamp())
        except (ValueError, TypeError) as bad:
            yield Rejected(epoch.where, f"unreadable field: {bad}")


def _solution(epoch: _Epoch, t: float) -> GnssFix:
    gga, rmc, vtg = epoch.gga, epoch.rmc, epoch.vtg
    source = gga if gga is not None and gga.lat else rmc
    assert source is not None
    if not source.lat or not source.lon:
        return GnssFix(
            t=t,
            lat_deg=0.0,
            lon_deg=0.0,
            alt_m=None,
            speed_mps=None,
            heading_deg=None,
            accel_mps2=None,
            quality="none",
            where=epoch.where,
        )
    quality: FixQuality = (
        GGA_QUALITY.get(int(gga.gps_qual or 0), "none") if gga is not None else "gps"
    )
    if rmc is not None and rmc.status == "V":
        quality = "none"
    alt = None
    if gga is not None and gga.altitude is not None:
        alt = float(gga.altitude) + float(gga.geo_sep or 0.0)
    speed = heading = None
    if vtg is not None and vtg.spd_over_grnd_kmph is not None:
        speed = float(vtg.spd_over_grnd_kmph) / 3.6
        heading = None if vtg.true_track is None else float(vtg.true_track)
    elif rmc is not None and rmc.spd_over_grnd is not None:
        speed = float(rmc.spd_over_grnd) * KNOT_MPS
    if heading is None and rmc is not None and rmc.true_course is not None:
        heading = float(rmc.true_course)
    return GnssFix(
        t=t,
        lat_deg=float(source.latitude),
        lon_deg=float(source.longitude),
        alt_m=alt,
        speed_mps=speed,
        heading_deg=heading,
        accel_mps2=None,
        quality=quality,
        satellites=int(gga.num_sats) if gga is not None and gga.num_sats else None,
        where=epoch.where,
    )


def read_nmea(
    lines: Iterable[str], *, name: str = "nmea", date: dt.date | None = None
) -> Iterator[GnssFix | Rejected]:
    """The solutions of an NMEA log, in order, with a ``Rejected`` per unusable sentence."""
    reader = NmeaReader(name=name, date=date)
    for number, line in enumerate(lines, start=1):
        yield from reader.push(line, f"{name}:{number}")
    yield from reader.finish()
