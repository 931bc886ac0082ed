"""``troublemaker gateway vbox|nmea|ncom``: a real device as one participant of the field.

Each reads its device (a log to replay, a serial port, a UDP port), turns what it reads into
the participant's states in the site's map frame (gateways/), and either publishes them on the
field in real time, or, with ``--out``, writes them to a file, one protocol-v1 JSON object a
line, and publishes nothing.  A replay without ``--out`` is paced by the log's GNSS time, as
the device sent it.  Whatever it cannot read is skipped, counted, and reported with its place
(file and line, or byte offset) on stderr; live, the participant's status says why.
"""

from __future__ import annotations

import datetime as dt
import logging
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING, Annotated, Any, TextIO

import typer

from config.settings import get_settings

if TYPE_CHECKING:  # the gateways (numpy, PROJ, shapely) load only when a gateway runs
    from gateways.fix import GnssFix, Rejected
    from gateways.runtime import Gateway
    from solver.site import Site

log = logging.getLogger("troublemaker.gateway")
NCOM_UDP_PORT = 3000  # gateways.ncom.UDP_PORT, without importing it for --help
app = typer.Typer(no_args_is_help=True, help="Attach a real device (VBOX, GNSS, OxTS INS).")
Items = Iterator["GnssFix | Rejected"]

SiteOpt = Annotated[Path, typer.Option("--site", help="The site file (docs/site.md).")]
ParticipantOpt = Annotated[str, typer.Option("--participant", help="Participant id: vut, t1, …")]
ReplayOpt = Annotated[Path | None, typer.Option("--replay", help="A log to replay.")]
SerialOpt = Annotated[
    str | None, typer.Option("--serial", help="Serial device, e.g. /dev/ttyUSB0.")
]
BaudOpt = Annotated[int, typer.Option("--baud", help="Serial speed.")]
UdpOpt = Annotated[int | None, typer.Option("--udp", help="UDP port to listen on.")]
OutOpt = Annotated[
    Path | None, typer.Option("--out", help="Write the states here (JSON lines); publish nothing.")
]
RateOpt = Annotated[float, typer.Option("--rate", min=0.1, max=1000.0, help="States per second.")]
DateOpt = Annotated[
    str | None, typer.Option("--date", help="YYYY-MM-DD of a log that does not say its date.")
]


def load_site(path: Path) -> Site:
    from solver.site import SiteError, read_site

    try:
        return read_site(path.read_text())
    except OSError as exc:
        raise typer.BadParameter(f"{path}: {exc.strerror}", param_hint="--site") from None
    except SiteError as exc:
        raise typer.BadParameter(f"{path}: {exc}", param_hint="--site") from None


def _date(text: str | None) -> dt.date | None:
    if text is None:
        return None
    try:
        return dt.date.fromisoformat(text)
    except ValueError:
        raise typer.BadParameter(f"{text!r} is not YYYY-MM-DD", param_hint="--date") from None


def _one_source(replay: Path | None, serial: str | None, udp: int | None) -> None:
    if sum(x is not None for x in (replay, serial, udp)) != 1:
        raise typer.BadParameter("give exactly one of --replay, --serial, --udp")


def _serial_lines(device: str, baud: int, stop: threading.Event) -> Iterator[tuple[str, str]]:
    import serial  # pyserial: only a live serial gateway needs it

    with serial.Serial(device, baudrate=baud, timeout=0.2) as port:
        number = 0
        while not stop.is_set():
            raw = port.readline()
            if raw:
                number += 1
                yield raw.decode("ascii", errors="replace"), f"{device}:{number}"


def _udp_datagrams(port: int, stop: threading.Event) -> Iterator[tuple[bytes, str]]:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("0.0.0.0", port))  # a device on the track network sends to this host
        sock.settimeout(0.2)
        number = 0
        while not stop.is_set():
            try:
                data, _ = sock.recvfrom(65535)
            except TimeoutError:
                continue
            number += 1
            yield data, f"udp:{port}#{number}"


def _nmea_live(lines: Iterable[tuple[str, str]], date: dt.date | None) -> Items:
    from gateways.nmea import NmeaReader

    reader = NmeaReader(date=date)
    for line, where in lines:
        yield from reader.push(line, where)


def _nmea_udp(datagrams: Iterable[tuple[bytes, str]], date: dt.date | None) -> Items:
    from gateways.nmea import NmeaReader

    reader = NmeaReader(date=date)
    for data, where in datagrams:
        for line in data.decode("ascii", errors="replace").splitlines():
            yield from reader.push(line, where)


def _ncom_udp(datagrams: Iterable[tuple[bytes, str]]) -> Items:
    from gateways.ncom import NcomReader

    reader = NcomReader()
    for data, where in datagrams:
        yield from reader.push(data, where)


def _paced(items: Items, stop: threading.Event) -> Items:
    """A replay at the pace its GNSS time says."""
    from gateways.fix import GnssFix

    start: tuple[float, float] | None = None
    for item in items:
        if isinstance(item, GnssFix):
            if start is None:
                start = (time.monotonic(), item.t)
            wait = start[0] + (item.t - start[1]) - time.monotonic()
            if wait > 0.0 and stop.wait(wait):
                return
        yield item


def run_gateway(
    items: Items,
    *,
    site: Site,
    participant: str,
    out: Path | None,
    rate_hz: float,
    replay: bool,
    stop: threading.Event | None = None,
    err: TextIO | None = None,
) -> Gateway:
    """Feed ``items`` through a gateway; returns it (its counts) when the source ends."""
    from gateways.runtime import Gateway

    stop = stop or threading.Event()
    err = err or sys.stderr  # looked up now: a test's runner replaces it
    settings = get_settings()
    if out is not None:
        with out.open("w") as sink:
            gateway = Gateway(
                field_id=settings.field_id,
                participant=participant,
                site=site,
                out=sink,
                rate_hz=rate_hz,
            )
            _feed(gateway, items, err)
        return gateway
    from mqtt_bridge.client import MqttLink
    from mqtt_bridge.participant import offline_will

    username, password = settings.mqtt_account(participant)
    link = MqttLink(
        settings.effective_mqtt_url,
        client_id=f"gw-{settings.field_id}-{participant}",
        will=offline_will(
            settings.field_id, participant, f"{participant}: the gateway lost its connection"
        ),
        username=username,
        password=password,
    ).connect()
    try:
        gateway = Gateway(
            field_id=settings.field_id,
            participant=participant,
            site=site,
            link=link,
            rate_hz=rate_hz,
            clock=time.time,
        )
        heartbeat = threading.Thread(
            target=_heartbeat, args=(gateway, stop), name="gateway-status", daemon=True
        )
        heartbeat.start()
        _feed(gateway, _paced(items, stop) if replay else items, err)
        gateway.publish_status(online=False)
        time.sleep(0.2)  # the offline status leaves before the socket closes
        return gateway
    finally:
        stop.set()
        link.close()


def _heartbeat(gateway: Gateway, stop: threading.Event) -> None:
    """The status at least every second, also while the device is silent."""
    while not stop.wait(0.5):
        gateway.publish_status()


def _feed(gateway: Gateway, items: Items, err: TextIO) -> None:
    from gateways.fix import Rejected

    for item in items:
        if isinstance(item, Rejected):
            err.write(f"skipped {item.where}: {item.reason}\n")
        gateway.feed(item)
    skipped = ", ".join(f"{n} {kind}" for kind, n in gateway.rejected.most_common()) or "none"
    err.write(f"{gateway.pid}: {gateway.published} states, skipped: {skipped}\n")


def _replay(path: Path, parse: Callable[[IO[Any]], Items], *, binary: bool = False) -> Items:
    from gateways.fix import DeviceFormatError

    try:
        with path.open("rb") if binary else path.open(errors="replace") as log:
            yield from parse(log)
    except OSError as exc:
        raise typer.BadParameter(f"{path}: {exc.strerror}", param_hint="--replay") from None
    except DeviceFormatError as exc:
        raise typer.BadParameter(str(exc), param_hint="--replay") from None


def _stop_on_signal() -> threading.Event:
    import signal

    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    return stop


def _nmea_device(
    parse_log: Callable[[IO[Any], str, dt.date | None], Items],
    *,
    site: Path,
    participant: str,
    replay: Path | None,
    serial: str | None,
    baud: int,
    udp: int | None,
    out: Path | None,
    rate: float,
    date: str | None,
) -> None:
    """A device whose log is read by ``parse_log`` and whose live output is NMEA."""
    _one_source(replay, serial, udp)
    when, the_site, stop = _date(date), load_site(site), _stop_on_signal()
    if replay is not None:
        name = replay.name
        items = _replay(replay, lambda log: parse_log(log, name, when))
    elif serial is not None:
        items = _nmea_live(_serial_lines(serial, baud, stop), when)
    else:
        assert udp is not None
        items = _nmea_udp(_udp_datagrams(udp, stop), when)
    run_gateway(
        items,
        site=the_site,
        participant=participant,
        out=out,
        rate_hz=rate,
        replay=replay is not None,
        stop=stop,
    )


def _vbo_log(log: IO[Any], name: str, date: dt.date | None) -> Items:
    from gateways.vbo import read_vbo

    return read_vbo(log, name=name, date=date)


def _nmea_log(log: IO[Any], name: str, date: dt.date | None) -> Items:
    from gateways.nmea import read_nmea

    return read_nmea(log, name=name, date=date)


@app.command("vbox")
def vbox(
    site: SiteOpt,
    participant: ParticipantOpt,
    replay: ReplayOpt = None,
    serial: SerialOpt = None,
    baud: BaudOpt = 115200,
    udp: UdpOpt = None,
    out: OutOpt = None,
    rate: RateOpt = 20.0,
    date: DateOpt = None,
) -> None:
    """A Racelogic VBOX: its .vbo log (--replay), or its live NMEA output (--serial, --udp)."""
    _nmea_device(
        _vbo_log,
        site=site,
        participant=participant,
        replay=replay,
        serial=serial,
        baud=baud,
        udp=udp,
        out=out,
        rate=rate,
        date=date,
    )


@app.command("nmea")
def nmea(
    site: SiteOpt,
    participant: ParticipantOpt,
    replay: ReplayOpt = None,
    serial: SerialOpt = None,
    baud: BaudOpt = 115200,
    udp: UdpOpt = None,
    out: OutOpt = None,
    rate: RateOpt = 20.0,
    date: DateOpt = None,
) -> None:
    """Any GNSS receiver's NMEA 0183 (GGA + RMC, VTG if present; checksums verified)."""
    _nmea_device(
        _nmea_log,
        site=site,
        participant=participant,
        replay=replay,
        serial=serial,
        baud=baud,
        udp=udp,
        out=out,
        rate=rate,
        date=date,
    )


@app.command("ncom")
def ncom(
    site: SiteOpt,
    participant: ParticipantOpt,
    replay: ReplayOpt = None,
    udp: Annotated[
        int | None, typer.Option("--udp", help=f"UDP port (the INS sends to {NCOM_UDP_PORT}).")
    ] = None,
    out: OutOpt = None,
    rate: RateOpt = 20.0,
) -> None:
    """An OxTS INS's NCOM stream (72-byte packets)."""
    _one_source(replay, None, udp)
    the_site, stop = load_site(site), _stop_on_signal()
    if replay is not None:
        from gateways.ncom import read_ncom

        items = _replay(replay, lambda log: read_ncom(log.read(), name=replay.name), binary=True)
    else:
        assert udp is not None
        items = _ncom_udp(_udp_datagrams(udp, stop))
    run_gateway(
        items,
        site=the_site,
        participant=participant,
        out=out,
        rate_hz=rate,
        replay=replay is not None,
        stop=stop,
    )
