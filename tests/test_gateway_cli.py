"""``troublemaker gateway``: logs replayed to a file and onto a real broker at the log's pace,
UDP input from a device, and bad input answered without a traceback."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import socket
import threading
import time
import tty
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import Message, StateMsg, StatusMsg, decode
from mqtt_bridge.topics import participant_topic
from tests.gateways.ncom_packets import ncom_log
from tests.gateways.trajectories import SITE, left_turn, nmea_lines, vbo_text
from tests.mqtt_bridge.helpers import wait_until
from troublemaker import gateway as cli_gateway
from troublemaker.cli import app

runner = CliRunner(env={"COLUMNS": "200"})  # error boxes on one line


@pytest.fixture
def site_file(tmp_path: Path) -> Path:
    path = tmp_path / "site.json"
    path.write_text(json.dumps(SITE.to_dict()))
    return path


def _states(path: Path) -> list[StateMsg]:
    messages = [decode(line.encode()) for line in path.read_text().splitlines()]
    assert all(isinstance(m, StateMsg) for m in messages)
    return messages  # type: ignore[return-value]


@pytest.mark.parametrize("kind", ["vbox", "nmea", "ncom"])
def test_a_replay_to_a_file_is_the_known_trajectory(
    kind: str, site_file: Path, tmp_path: Path
) -> None:
    truth = left_turn(duration_s=4.0)
    log = tmp_path / f"log.{kind}"
    if kind == "vbox":
        log.write_text(vbo_text(truth))
    elif kind == "nmea":
        log.write_text("\n".join(nmea_lines(truth)) + "\n")
    else:
        log.write_bytes(b"".join(ncom_log(truth)))
    out = tmp_path / "states.jsonl"
    args = ["gateway", kind, "--site", str(site_file), "--participant", "vut"]
    result = runner.invoke(app, [*args, "--replay", str(log), "--out", str(out)])
    assert result.exit_code == 0, result.output
    states = _states(out)
    assert len(states) >= 70  # 4 s at 20 Hz, less what the INS needs to know the time
    index = np.searchsorted(truth.t, [s.t for s in states])
    assert np.abs(truth.t[index] - [s.t for s in states]).max() < 1e-3
    error = np.hypot(
        truth.x[index] - [s.x_m for s in states], truth.y[index] - [s.y_m for s in states]
    )
    assert np.percentile(error, 99) <= 0.05
    assert "vut: " in result.output and " states, skipped: " in result.output


def test_bad_input_is_an_answer_not_a_traceback(site_file: Path, tmp_path: Path) -> None:
    args = ["gateway", "vbox", "--participant", "vut"]
    both = runner.invoke(app, [*args, "--site", str(site_file), "--replay", "x", "--udp", "9"])
    assert both.exit_code == 2 and "exactly one of --replay, --serial, --udp" in both.output
    bad_site = tmp_path / "bad.json"
    bad_site.write_text('{"origin": {"lat_deg": 95, "lon_deg": 0}, "x_axis_bearing_deg": 0}')
    site = runner.invoke(app, [*args, "--site", str(bad_site), "--replay", str(bad_site)])
    assert site.exit_code == 2 and "not a latitude" in site.output
    not_vbo = tmp_path / "notes.txt"
    not_vbo.write_text("hello\n")
    out = tmp_path / "o.jsonl"
    result = runner.invoke(
        app, [*args, "--site", str(site_file), "--replay", str(not_vbo), "--out", str(out)]
    )
    assert result.exit_code == 2 and "not a VBO file" in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    broken = tmp_path / "broken.vbo"
    text = vbo_text(left_turn(duration_s=1.0), extra_lines={5: "013 000001.00 +31"})
    broken.write_text(text)
    result = runner.invoke(
        app, [*args, "--site", str(site_file), "--replay", str(broken), "--out", str(out)]
    )
    assert result.exit_code == 0
    assert "skipped broken.vbo:27: truncated" in result.output
    assert "skipped: 1 truncated" in result.output


def test_nmea_over_udp_as_a_receiver_sends_it(site_file: Path, tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    stop = threading.Event()
    out = tmp_path / "udp.jsonl"
    items = cli_gateway._nmea_udp(cli_gateway._udp_datagrams(port, stop), None)
    err = io.StringIO()
    worker = threading.Thread(
        target=cli_gateway.run_gateway,
        kwargs=dict(items=items, site=SITE, participant="t1", out=out, rate_hz=20.0,
                    replay=False, stop=stop, err=err),
    )  # fmt: skip
    worker.start()
    lines = nmea_lines(left_turn(duration_s=1.0))
    time.sleep(0.3)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        for i in range(0, len(lines), 3):  # one epoch (GGA, RMC, VTG) per datagram
            sender.sendto("\r\n".join(lines[i : i + 3]).encode(), ("127.0.0.1", port))
            time.sleep(0.002)
        sender.sendto(b"$GNGGA,garbage*00\r\n", ("127.0.0.1", port))
        time.sleep(0.5)
    stop.set()
    worker.join(timeout=5)
    states = _states(out)
    assert len(states) == 20
    assert "skipped udp:" in err.getvalue() and "checksum" in err.getvalue()


@pytest.mark.broker
def test_a_replay_publishes_on_the_field_at_the_logs_pace(
    site_file: Path, tmp_path: Path, mqtt_url: str, field_id: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("MQTT_URL", mqtt_url)
    monkeypatch.setenv("TM_FIELD_ID", field_id)
    cli_gateway.get_settings.cache_clear()
    truth = left_turn(duration_s=2.0)
    log = tmp_path / "vut.vbo"
    log.write_text(vbo_text(truth))
    seen: list[tuple[float, Message]] = []
    observer = MqttLink(mqtt_url, client_id="test-gw-observer")
    for channel in ("state", "status"):
        observer.subscribe(
            participant_topic(field_id, "vut", channel),
            lambda topic, m, t: seen.append((time.monotonic(), m)),
            qos=1,
        )
    observer.connect()
    try:
        started = time.monotonic()
        result = runner.invoke(
            app, ["gateway", "vbox", "--site", str(site_file), "--participant", "vut",
                  "--replay", str(log)],
        )  # fmt: skip
        took = time.monotonic() - started
        assert result.exit_code == 0, result.output
        wait_until(lambda: sum(isinstance(m, StateMsg) for _, m in seen) >= 40, timeout_s=5)
    finally:
        observer.close()
        cli_gateway.get_settings.cache_clear()
    states = [(at, m) for at, m in seen if isinstance(m, StateMsg)]
    assert len(states) == 40 and [m.seq for _, m in states] == list(range(40))
    assert took >= 1.9  # paced by GNSS time, not as fast as the file reads
    # Arrival times follow the log's: 2 s of log took about 2 s on the wire.
    spread = states[-1][0] - states[0][0]
    assert 1.7 < spread < 3.0, spread
    statuses = [m for _, m in seen if isinstance(m, StatusMsg)]
    assert statuses[-1].online is False and any(s.mode == "idle" for s in statuses)


def test_nmea_from_a_serial_port(site_file: Path, tmp_path: Path) -> None:
    """A receiver on a serial line: a pseudo-terminal stands in for /dev/ttyUSB0 (pyserial
    opens it as it opens a USB serial adapter)."""
    master, slave = os.openpty()
    tty.setraw(slave)  # a serial line: no echo, no line editing
    stop = threading.Event()
    out = tmp_path / "serial.jsonl"
    items = cli_gateway._nmea_live(cli_gateway._serial_lines(os.ttyname(slave), 115200, stop), None)
    err = io.StringIO()
    worker = threading.Thread(
        target=cli_gateway.run_gateway,
        kwargs=dict(items=items, site=SITE, participant="t1", out=out, rate_hz=20.0,
                    replay=False, stop=stop, err=err),
    )  # fmt: skip
    worker.start()
    try:
        # As a receiver does, it keeps sending (a port being opened drops what came before):
        # one second of epochs per pass, each pass later than the last, and a broken sentence.
        truth = left_turn(duration_s=1.0)
        for k in range(20):
            later = dataclasses.replace(truth, t=truth.t + 2.0 * k)
            for line in nmea_lines(later):
                os.write(master, (line + "\r\n").encode())
            os.write(master, b"$GNRMC,bad*00\r\n")
            time.sleep(0.2)
            if err.getvalue().count("does not match") >= 2:  # a whole pass read between two
                break
        wait_until(lambda: err.getvalue().count("does not match") >= 2, timeout_s=5)
    finally:
        stop.set()
        worker.join(timeout=5)
        os.close(master)
        os.close(slave)
    assert len(_states(out)) >= 20, err.getvalue()[-2000:]  # a whole second: 100 Hz in, 20 out
