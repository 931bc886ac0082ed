"""What a gateway adds: latency from a device's datagram to the participant's state on the
broker, and CPU per 100 Hz stream.

    troublemaker bench gateway --json bench/gateway.json

A fake GNSS receiver sends NMEA (GGA + RMC + VTG, one epoch per datagram) at 100 Hz over UDP to
``troublemaker gateway nmea --udp PORT``, a process of its own as on a track; a subscriber on
the broker receives the 20 Hz states.  Each epoch's GNSS time is its send time, so a state's
latency is its arrival at the subscriber minus the send of the datagram it came from:

- ``latency_ms``: device → gateway → broker → subscriber, per state;
- ``broker_ms``: the same subscriber's latency for a plain QoS 1 publish from this process
  (the broker's share, measured in the same run);
- ``added_ms``: ``latency_ms`` minus ``broker_ms`` at p50 and p99: the gateway's share (goal
  ≤ 5 ms);
- ``cpu_percent``: the gateway process's CPU time over the run (/proc), per 100 Hz stream.

Broker: MQTT_URL, else an embedded Mosquitto of the bench's own.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import Message, StateMsg
from mqtt_bridge.topics import Topic, participant_topic
from solver.site import Site
from troublemaker.services import EmbeddedBroker, free_port

FIELD = "gatewaybench"
DEVICE_HZ = 100.0
ADDED_GOAL_MS = 5.0
SITE = {
    "name": "bench",
    "origin": {"lat_deg": 52.0389, "lon_deg": -0.5362, "alt_m": 130.0},
    "x_axis_bearing_deg": 90.0,
}


def _sentence(body: str) -> str:
    checksum = 0
    for ch in body:
        checksum ^= ord(ch)
    return f"${body}*{checksum:02X}"


def _epoch(t_ms: int, site: Site, x_m: float) -> bytes:
    lat, lon, _ = site.to_wgs84(x_m, 0.0)
    when = dt.datetime.fromtimestamp(t_ms // 1000, tz=dt.UTC)
    hms = f"{when:%H%M%S}.{t_ms % 1000:03d}"
    lat_f, lon_f = float(lat), float(lon)
    lat_s = f"{int(lat_f):02d}{(lat_f - int(lat_f)) * 60:010.7f},N"
    lon_s = f"{int(abs(lon_f)):03d}{(abs(lon_f) - int(abs(lon_f))) * 60:010.7f},W"
    return "\r\n".join(
        [
            _sentence(f"GNGGA,{hms},{lat_s},{lon_s},4,14,0.7,83.000,M,47.0,M,1.0,0000"),
            _sentence(f"GNRMC,{hms},A,{lat_s},{lon_s},19.438,90.00,{when:%d%m%y},,,D"),
            _sentence("GNVTG,90.00,T,,M,19.438,N,36.000,K,D"),
        ]
    ).encode()


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _percentiles(values: list[float]) -> dict[str, float]:
    a = np.array(values)
    return {
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
        "mean": float(statistics.fmean(a)),
    }


def run_gateway_bench(*, seconds: float = 20.0) -> dict[str, Any]:
    broker = None
    mqtt_url = os.environ.get("MQTT_URL")
    if not mqtt_url:
        broker = EmbeddedBroker(free_port()).start()
        mqtt_url = broker.url
    site = Site.from_dict(SITE)
    workdir = Path(tempfile.mkdtemp(prefix="tm-gateway-"))
    site_file = workdir / "site.json"
    site_file.write_text(json.dumps(SITE))
    port = free_port()
    arrivals: dict[float, float] = {}
    broker_ms: list[float] = []
    lock = threading.Lock()

    def on_state(topic: Topic, message: Message, t_recv: float) -> None:
        if isinstance(message, StateMsg):
            with lock:
                arrivals[round(message.t, 3)] = time.time()

    def on_probe(topic: Topic, message: Message, t_recv: float) -> None:
        if isinstance(message, StateMsg):
            broker_ms.append((time.time() - message.t) * 1000.0)

    subscriber = MqttLink(mqtt_url, client_id="gateway-bench-sub")
    subscriber.subscribe(participant_topic(FIELD, "vut", "state"), on_state, qos=1)
    subscriber.subscribe(participant_topic(FIELD, "probe", "state"), on_probe, qos=1)
    subscriber.connect()
    env = dict(os.environ, MQTT_URL=mqtt_url, TM_FIELD_ID=FIELD, TM_LOG_LEVEL="WARNING")
    gateway = subprocess.Popen(
        [sys.executable, "-m", "troublemaker.cli", "gateway", "nmea", "--site", str(site_file),
         "--participant", "vut", "--udp", str(port)],
        env=env, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    probe = MqttLink(mqtt_url, client_id="gateway-bench-probe").connect()
    sent: dict[float, float] = {}
    try:
        time.sleep(3.0)  # the gateway imports, connects and binds
        cpu_before = _cpu_s(gateway.pid)
        started = time.monotonic()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as device:
            n = 0
            while (elapsed := time.monotonic() - started) < seconds:
                now = time.time()
                t_ms = int(now * 1000)  # the GNSS time the epoch carries
                device.sendto(_epoch(t_ms, site, 10.0 * elapsed), ("127.0.0.1", port))
                sent[t_ms / 1000] = now
                if n % 5 == 2:  # the broker's share, between the gateway's states
                    probe.publish(
                        participant_topic(FIELD, "probe", "state"),
                        StateMsg(participant="probe", seq=n, t=time.time(), x_m=0.0, y_m=0.0,
                                 yaw_rad=0.0, speed_mps=0.0, accel_mps2=0.0),
                        qos=1,
                    )  # fmt: skip
                n += 1
                wait = started + n / DEVICE_HZ - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
        cpu_s = _cpu_s(gateway.pid) - cpu_before
        wall_s = time.monotonic() - started
        time.sleep(1.0)
    finally:
        gateway.terminate()
        _, stderr = gateway.communicate(timeout=20)
        probe.close()
        subscriber.close()
        if broker is not None:
            broker.stop()
    with lock:
        latencies = [(arrivals[t] - sent[t]) * 1000.0 for t in arrivals if t in sent]
    gateway_ms = _percentiles(latencies)
    baseline = _percentiles(broker_ms)
    added = {k: gateway_ms[k] - baseline["p50"] for k in ("p50", "p99")}
    return {
        "benchmark": "gateway",
        "device_hz": DEVICE_HZ,
        "seconds": round(wall_s, 1),
        "epochs_sent": len(sent),
        "states_received": len(latencies),
        "latency_ms": gateway_ms,
        "broker_ms": baseline,
        "added_ms": added,
        "added_goal_ms": ADDED_GOAL_MS,
        "cpu_percent": round(100.0 * cpu_s / wall_s, 1),
        "gateway_summary": stderr.strip().splitlines()[-1:] if stderr else [],
    }
