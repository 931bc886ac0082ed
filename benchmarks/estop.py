"""E-stop latency: from the API call to an ``estop`` command received on every target's topic.

Starts the real API (``troublemaker api``) on the database and broker given by DATABASE_URL and
MQTT_URL (embedded ones otherwise), fakes N participants that publish state and status, and
times ``POST /api/field/estop`` until each participant's ``cmd`` topic has carried the estop.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np

from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import ControlMsg, Message, StateMsg, StatusMsg
from mqtt_bridge.topics import Topic, participant_topic
from troublemaker.services import EmbeddedBroker, embedded_database_url, free_port

FIELD = "estopbench"


def _participants_loop(link: MqttLink, pids: list[str], stop: threading.Event) -> None:
    seq = 0
    for pid in pids:
        link.publish(
            participant_topic(FIELD, pid, "status"),
            StatusMsg(participant=pid, seq=0, t=time.time(), online=True, mode="ready", ready=True),
            qos=1,
            retain=True,
        )
    while not stop.wait(0.05):
        seq += 1
        for pid in pids:
            link.publish(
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
    api = subprocess.Popen([sys.executable, "-m", "troublemaker.cli", "api"], env=env)
    pids = ["vut"] + [f"t{i}" for i in range(1, participants)]
    received: dict[str, float] = {}
    arrived = threading.Condition()

    def on_cmd(topic: Topic, message: Message, t_recv: float) -> None:
        if isinstance(message, ControlMsg) and message.action == "estop":
            with arrived:
                received[message.participant] = time.perf_counter()
                arrived.notify_all()

    link = MqttLink(mqtt_url, client_id="estop-bench")
    for pid in pids:
        link.subscribe(participant_topic(FIELD, pid, "cmd"), on_cmd, qos=1)
    link.connect()
    stop = threading.Event()
    feeder = threading.Thread(target=_participants_loop, args=(link, pids, stop), daemon=True)
    feeder.start()
    url = f"http://127.0.0.1:{port}"
    latencies_ms: list[float] = []
    try:
        with httpx.Client(base_url=url, timeout=10) as http:
            deadline = time.monotonic() + 90
            while True:
                try:
                    if http.get("/api/health").status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                if time.monotonic() > deadline or api.poll() is not None:
                    raise RuntimeError("the API did not start")
                time.sleep(0.3)
            token = http.post(
                "/api/auth/login", json={"username": "admin", "password": "admin"}
            ).json()["access_token"]
            http.headers["Authorization"] = f"Bearer {token}"
            time.sleep(1.0)  # let the live hub see every participant
            for _ in range(iterations):
                with arrived:
                    received.clear()
                t0 = time.perf_counter()
                http.post("/api/field/estop").raise_for_status()
                with arrived:
                    arrived.wait_for(lambda: len(received) == len(pids), timeout=5)
                    if len(received) < len(pids):
                        raise RuntimeError(f"estop reached only {sorted(received)}")
                    latencies_ms.append((max(received.values()) - t0) * 1000.0)
                http.post("/api/field/reset").raise_for_status()
    finally:
        stop.set()
        link.close()
        api.terminate()
        api.wait(timeout=20)
        if broker is not None:
            broker.stop()
    lat = np.array(latencies_ms)
    return {
        "benchmark": "estop",
        "iterations": iterations,
        "participants": len(pids),
        "broker": "embedded amqtt" if broker is not None else mqtt_url,
        "estop_ms": {
            "p50": float(np.percentile(lat, 50)),
            "p99": float(np.percentile(lat, 99)),
            "max": float(lat.max()),
            "mean": float(statistics.fmean(lat)),
        },
        "goal_p99_ms": 20.0,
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
