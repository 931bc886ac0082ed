"""E-stop latency and delivery, under the faults of issue 13: from the API call to an ``estop``
command received on every participant's topic, and how many of those sent arrived.

Starts the real API (``troublemaker api``) on the database and broker given by DATABASE_URL and
MQTT_URL (an embedded Postgres and Mosquitto otherwise), fakes N participants that publish state
and status and acknowledge every command (as a chassis does), and times ``POST
/api/field/estop`` until each participant's ``cmd`` topic has carried it, in four cases:

- ``plain``;
- ``hostile``: after the hostile payloads that once killed the API's MQTT thread (a 40 KB
  bracket bomb retained on a participant's state topic, lax-typed values) are on the wire;
- ``api_restart``: the API killed with SIGKILL and started again, then e-stopped at once;
- ``logins``: while 16 clients (in a process of their own) log in as fast as they can
  (argon2 on the API).

``sent`` counts (e-stop, participant) pairs the API put on the wire, ``delivered`` those that
reached the participant; ``confirmed`` those whose acknowledgement the API recorded.  Between
e-stops an instructor resets and confirms the go, as on a track.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np

from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import AckMsg, ControlMsg, Message, StateMsg, StatusMsg
from mqtt_bridge.topics import Topic, participant_topic
from troublemaker.services import EmbeddedBroker, embedded_database_url, free_port

FIELD = "estopbench"
LOGIN_CLIENTS = 16
HOSTILE_PAYLOADS = (
    b"[" * 20000 + b"]" * 20000,
    b'{"v":1,"type":"state","participant":"t1","seq":true,"t":1,"x_m":"10","y_m":0,'
    b'"yaw_rad":0,"speed_mps":0,"accel_mps2":0}',
    b'{"v":true,"type":"status","participant":"t1","seq":1,"t":1,"online":"yes"}',
)


@dataclass
class FakeField:
    """Participants on one connection: state at 20 Hz, a retained status, an ack per command."""

    link: MqttLink
    pids: list[str]
    received: dict[str, float] = field(default_factory=dict)
    arrived: threading.Condition = field(default_factory=threading.Condition)
    stop: threading.Event = field(default_factory=threading.Event)

    def on_cmd(self, topic: Topic, message: Message, t_recv: float) -> None:
        if not isinstance(message, ControlMsg):
            return
        arrived_at = time.perf_counter()  # before the ack: the latency is the e-stop's alone
        pid = message.participant
        self.link.publish(
            participant_topic(FIELD, pid, "ack"),
            AckMsg(
                participant=pid,
                seq=self.link.next_seq(),
                t=time.time(),
                cmd_id=message.cmd_id,
                ok=True,
            ),
            qos=1,
        )
        if message.action == "estop":
            with self.arrived:
                self.received.setdefault(pid, arrived_at)
                self.arrived.notify_all()

    def run(self) -> None:
        for pid in self.pids:
            self.link.publish(
                participant_topic(FIELD, pid, "status"),
                StatusMsg(
                    participant=pid, seq=0, t=time.time(), online=True, mode="ready", ready=True
                ),
                qos=1,
                retain=True,
            )
        seq = 0
        while not self.stop.wait(0.05):
            seq += 1
            for pid in self.pids:
                self.link.publish(
                    participant_topic(FIELD, pid, "state"),
                    StateMsg(
                        participant=pid,
                        seq=seq,
                        t=time.time(),
                        x_m=0.0,
                        y_m=0.0,
                        yaw_rad=0.0,
                        speed_mps=0.0,
                        accel_mps2=0.0,
                    ),
                )


@dataclass
class Case:
    latencies_ms: list[float] = field(default_factory=list)
    confirm_ms: list[float] = field(default_factory=list)
    sent: int = 0
    delivered: int = 0
    confirmed: int = 0

    def summary(self) -> dict[str, Any]:
        return {
            "iterations": len(self.latencies_ms),
            "estop_ms": _percentiles(self.latencies_ms),
            "confirm_ms": _percentiles(self.confirm_ms),
            "sent": self.sent,
            "delivered": self.delivered,
            "confirmed": self.confirmed,
        }


def _percentiles(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    a = np.array(values)
    return {
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
        "mean": float(statistics.fmean(a)),
    }


class Api:
    """``troublemaker api`` as a child process, and an instructor's HTTP client for it."""

    def __init__(self, env: dict[str, str], port: int) -> None:
        self.env, self.url = env, f"http://127.0.0.1:{port}"
        self.process: subprocess.Popen[bytes] | None = None
        self.http = httpx.Client(base_url=self.url, timeout=10)

    def start(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "troublemaker.cli", "api"], env=self.env
        )
        deadline = time.monotonic() + 90
        while True:
            try:
                if self.http.get("/api/health").status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline or self.process.poll() is not None:
                raise RuntimeError("the API did not start")
            time.sleep(0.2)
        token = self.http.post(
            "/api/auth/login", json={"username": "admin", "password": "admin"}
        ).json()["access_token"]
        self.http.headers["Authorization"] = f"Bearer {token}"

    def kill(self) -> None:
        assert self.process is not None
        self.process.send_signal(signal.SIGKILL)
        self.process.wait()

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            self.process.wait(timeout=20)

    def release(self) -> None:
        """What an instructor does after an e-stop: reset the latch, confirm the go."""
        self.http.post("/api/field/reset").raise_for_status()
        self.http.post("/api/field/confirm").raise_for_status()

    def confirmed_estop(self, timeout_s: float = 5.0) -> dict[str, Any] | None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            estop = self.http.get("/api/field").json()["estop"]
            if estop and estop["confirmed"]:
                return estop
            time.sleep(0.01)
        return None


def _estop_once(api: Api, fake: FakeField, case: Case) -> None:
    with fake.arrived:
        fake.received.clear()
    t0 = time.perf_counter()
    reply = api.http.post("/api/field/estop")
    reply.raise_for_status()
    sent_to = {p["id"] for p in reply.json()["participants"]}
    case.sent += len(sent_to)
    with fake.arrived:
        fake.arrived.wait_for(lambda: sent_to <= set(fake.received), timeout=5)
        reached = sent_to & set(fake.received)
        case.delivered += len(reached)
        if reached == sent_to and sent_to:
            case.latencies_ms.append((max(fake.received[p] for p in sent_to) - t0) * 1000.0)
    estop = api.confirmed_estop()
    if estop is not None:
        case.confirmed += sum(1 for p in estop["participants"] if p["acked_at"] is not None)
        case.confirm_ms.append((estop["confirmed_at"] - estop["at"]) * 1000.0)
    api.release()


def _hammer_logins(url: str, stop: threading.Event) -> None:
    with httpx.Client(base_url=url, timeout=30) as http:
        while not stop.is_set():
            http.post("/api/auth/login", json={"username": "admin", "password": "admin"})


def _login_flood(url: str, clients: int, stop: Any) -> None:
    """``clients`` threads logging in until ``stop`` is set, in a process of their own: the
    clients of a flood are other machines, and in the bench's process their replies would
    compete for the GIL with the fake participants that time the e-stop's arrival."""
    done = threading.Event()
    hammers = [
        threading.Thread(target=_hammer_logins, args=(url, done), daemon=True)
        for _ in range(clients)
    ]
    for t in hammers:
        t.start()
    stop.wait()
    done.set()
    for t in hammers:
        t.join(timeout=30)


def run_estop_bench(*, iterations: int = 200, participants: int = 4) -> dict[str, Any]:
    workdir = Path(tempfile.mkdtemp(prefix="tm-estop-"))
    broker = None
    mqtt_url = os.environ.get("MQTT_URL")
    if not mqtt_url:
        broker = EmbeddedBroker(free_port()).start()
        mqtt_url = broker.url
    database_url = os.environ.get("DATABASE_URL") or embedded_database_url(workdir)
    port = free_port()
    env = dict(
        os.environ,
        DATABASE_URL=database_url,
        MQTT_URL=mqtt_url,
        TM_FIELD_ID=FIELD,
        TM_API_PORT=str(port),
        TM_DATA_DIR=str(workdir),
        TM_LOG_LEVEL="WARNING",
    )
    api = Api(env, port)
    pids = ["vut"] + [f"t{i}" for i in range(1, participants)]
    link = MqttLink(mqtt_url, client_id="estop-bench")
    fake = FakeField(link, pids)
    for pid in pids:
        link.subscribe(participant_topic(FIELD, pid, "cmd"), fake.on_cmd, qos=1)
    link.connect()
    feeder = threading.Thread(target=fake.run, daemon=True)
    feeder.start()
    cases = {name: Case() for name in ("plain", "hostile", "api_restart", "logins")}
    try:
        api.start()
        time.sleep(1.0)  # let the live hub hear every participant
        for _ in range(iterations):
            _estop_once(api, fake, cases["plain"])

        for payload in HOSTILE_PAYLOADS:
            for channel in ("state", "status"):
                link.publish_raw(
                    participant_topic(FIELD, "t1", channel), payload, qos=1, retain=True
                )
        time.sleep(0.5)
        for _ in range(iterations):
            _estop_once(api, fake, cases["hostile"])

        restarts = max(1, iterations // 20)
        for _ in range(restarts):
            api.kill()
            api.start()
            # A killed API comes back on hold (backend/field/safety.py): the go first.
            api.http.post("/api/field/confirm")
            time.sleep(0.5)
            for _ in range(max(1, iterations // restarts)):
                _estop_once(api, fake, cases["api_restart"])

        spawn = multiprocessing.get_context("spawn")
        stop_logins = spawn.Event()
        flood = spawn.Process(target=_login_flood, args=(api.url, LOGIN_CLIENTS, stop_logins))
        flood.start()
        time.sleep(2.0)  # the spawned interpreter imports, then its clients start
        try:
            for _ in range(iterations):
                _estop_once(api, fake, cases["logins"])
        finally:
            stop_logins.set()
            flood.join(timeout=60)
    finally:
        fake.stop.set()
        link.close()
        api.stop()
        if broker is not None:
            broker.stop()
    every = Case()
    for case in cases.values():
        every.latencies_ms += case.latencies_ms
        every.confirm_ms += case.confirm_ms
        every.sent += case.sent
        every.delivered += case.delivered
        every.confirmed += case.confirmed
    overall = every.summary()
    return {
        "benchmark": "estop",
        "participants": len(pids),
        "broker": "embedded Mosquitto" if broker is not None else mqtt_url,
        "estop_ms": overall["estop_ms"],
        "confirm_ms": overall["confirm_ms"],
        "sent": every.sent,
        "delivered": every.delivered,
        "confirmed": every.confirmed,
        "cases": {name: case.summary() for name, case in cases.items()},
        "goal_p99_ms": 20.0,
        "goal_delivered": "100 % in every case",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", type=Path, required=True)
    parser.add_argument("--iterations", type=int, default=200)
    parser.add_argument("--participants", type=int, default=4)
    args = parser.parse_args()
    result = run_estop_bench(iterations=args.iterations, participants=args.participants)
    args.json.write_text(json.dumps(result, indent=2))
    print(json.dumps(result["estop_ms"]))


if __name__ == "__main__":
    main()
