"""Scale benchmark of the bridge: N simulated participants at 20 Hz through a real broker and the
bridge into Postgres, with the API's live stream and a WebSocket client of it beside it.

    python -m benchmarks.bridge --participants 1000 --seconds 60 --json bench/bridge.json

Processes, as in production: publishers (``--publishers`` processes, each participant a stream
of ``state`` messages at QoS 1, as participants publish them; ``PARTICIPANTS_PER_CONNECTION`` of
them share one connection to keep the load generator cheap), the bridge
(``recorder.recorder.run_bridge``), the API (``backend.app.create_app`` under uvicorn: live
hub, field supervisor, job queue) and one client of its ``/api/live`` WebSocket, logged in as a
browser would be.  Measured:

- ``lost``: states sent minus rows in ``telemetry`` for the run's field (counted in SQL);
- ``db_lag_ms``: commit time minus the sender's ``t``, per row, in the bridge;
- ``stream_lag_ms``: arrival of a state frame at the WebSocket client minus the sender's ``t``
  (``stream_lost``: states the client never got, superseded by a newer one of the same
  participant while it was behind);
- ``max_sustained_msgs_per_s``: the highest rate found at which the bridge loses nothing and
  keeps p99 database lag ≤ 1 s (a short search of ``--step-seconds`` runs around N);
- ``bare_subscriber_msgs_per_s``: the same search with a plain paho client that only counts
  (zero loss, everything in within 2 s of the end), the ceiling the bridge is compared with.

Broker: ``mqtt_url`` if given, else Debian's ``/usr/sbin/mosquitto`` on a free loopback port
configured as the one `troublemaker up` starts (``mqtt_bridge.access.BrokerLimits``; anonymous
clients).  Database: a new database on ``database_url``'s server (else the embedded Postgres),
migrated, dropped afterwards.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import multiprocessing as mp
import os
import platform
import queue
import select
import socket
import struct
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

RATE_HZ = 20.0
PARTICIPANTS_PER_CONNECTION = 50
DB_LAG_GOAL_MS = 1000.0
STREAM_LAG_GOAL_MS = 100.0
MOSQUITTO = "/usr/sbin/mosquitto"
_CTX = mp.get_context("spawn")


# -- infrastructure ----------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of a process (Linux /proc)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _machine_cpu() -> tuple[float, float]:
    """(busy, total) CPU seconds of the whole machine since boot, all cores (/proc/stat)."""
    fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:8]]
    user, nice, system, idle, iowait, irq, softirq = fields
    tick = os.sysconf("SC_CLK_TCK")
    busy = user + nice + system + irq + softirq
    return busy / tick, (busy + idle + iowait) / tick


@dataclass
class Broker:
    url: str
    kind: str
    pid: int | None = None
    note: str | None = None


@contextlib.contextmanager
def broker(mqtt_url: str | None, max_queued_messages: int | None = None) -> Iterator[Broker]:
    """The broker to use: ``mqtt_url``, else a Mosquitto configured as `up`'s (its limits;
    ``max_queued_messages`` overrides the per-client queue, which also bounds QoS 0 messages to a
    connected subscriber that fell behind)."""
    if mqtt_url:
        yield Broker(mqtt_url, "given (MQTT_URL)")
        return
    from dataclasses import replace

    from mqtt_bridge.access import DEFAULT_LIMITS
    from troublemaker.services import EmbeddedBroker

    limits = DEFAULT_LIMITS
    if max_queued_messages is not None:
        limits = replace(limits, max_queued_messages=max_queued_messages)
    embedded = EmbeddedBroker(_free_port(), limits=limits, log=subprocess.DEVNULL).start()
    try:
        assert embedded.process is not None
        yield Broker(
            embedded.url,
            f"mosquitto (started, as `up` configures it: {limits})",
            embedded.process.pid,
        )
    finally:
        embedded.stop()


TELEMETRY_INDEXES = {
    "migrations": None,
    # A what-if for the schema (not what the migrations create): a BRIN index on the send time
    # instead of the btree on (field_id, participant, t_sent), for the run-telemetry query.
    "brin": (
        "drop index ix_telemetry_field_participant_t",
        "create index ix_telemetry_t_sent_brin on telemetry using brin (t_sent)",
    ),
}


@contextlib.contextmanager
def scratch_database(server: str) -> Iterator[str]:
    """A new, empty database ``tm_bench_…`` on the server of libpq URL ``server``; yields its
    URL and drops it (with force) afterwards."""
    import psycopg

    name = f"tm_bench_{uuid.uuid4().hex[:8]}"
    base, _, query = server.partition("?")
    url = f"{base.rsplit('/', 1)[0]}/{name}" + (f"?{query}" if query else "")
    with psycopg.connect(server, autocommit=True) as conn:
        conn.execute(f'create database "{name}"')
    try:
        yield url
    finally:
        with psycopg.connect(server, autocommit=True) as conn:
            conn.execute(f'drop database if exists "{name}" with (force)')


@contextlib.contextmanager
def database(database_url: str | None, telemetry_index: str = "migrations") -> Iterator[str]:
    """A new, migrated database on the given server (or the embedded one), dropped afterwards.
    ``telemetry_index``: a key of ``TELEMETRY_INDEXES``."""
    import psycopg

    from db import migrate
    from db.session import libpq_url

    if database_url:
        server = libpq_url(database_url)
    else:
        from troublemaker.services import embedded_database_url

        data_dir = Path(tempfile.mkdtemp(prefix="tm-bench-pg-"))
        server = embedded_database_url(data_dir, database="postgres")
    with scratch_database(server) as url:
        migrate.upgrade(url)
        with psycopg.connect(url, autocommit=True) as conn:
            for statement in TELEMETRY_INDEXES[telemetry_index] or ():
                conn.execute(statement)
        yield url


# -- the load: participants publishing states ---------------------------------------------------
def _connect(host: str, port: int, client_id: str) -> socket.socket:
    from mqtt_bridge.fastsub import connect_packet

    sock = socket.create_connection((host, port), timeout=10)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    sock.sendall(connect_packet(client_id, 0, None, None))  # keepalive 0: no pings needed
    connack = sock.recv(4)
    if len(connack) < 4 or connack[3] != 0:
        raise RuntimeError(f"broker refused publisher {client_id}: {connack!r}")
    return sock


def _publisher(
    url: str,
    field_id: str,
    first: int,
    count: int,
    seconds: float,
    start_at: float,
    result: Any,
) -> None:
    """``count`` participants ``p<first>`` ... at 20 Hz each, phases spread over the period."""
    from mqtt_bridge.client import BrokerAddress
    from mqtt_bridge.fastsub import remaining_length

    address = BrokerAddress.from_url(url)
    ids = [f"p{first + k}" for k in range(count)]
    topics = [
        (lambda raw: struct.pack("!H", len(raw)) + raw)(f"tm/v1/{field_id}/{pid}/state".encode())
        for pid in ids
    ]
    conns = [
        _connect(address.host, address.port, f"bench-pub-{field_id}-{first}-{k}")
        for k in range(math.ceil(count / PARTICIPANTS_PER_CONNECTION))
    ]
    period = 1.0 / RATE_HZ
    phases = 10
    slot = period / phases
    ticks = round(seconds * RATE_HZ)
    sent = 0
    acked_bytes = 0  # PUBACKs from the broker (4 bytes each), read without blocking as they come
    packet_ids = [1] * len(conns)

    def read_acks() -> int:
        got = 0
        readable, _, _ = select.select(conns, [], [], 0)
        for conn in readable:  # readable: this recv does not wait
            got += len(conn.recv(1 << 20))
        return got

    behind_max = 0.0
    cpu0 = time.process_time()
    while time.time() < start_at:
        time.sleep(0.001)
    for tick in range(ticks):
        for phase in range(phases):
            due = start_at + tick * period + phase * slot
            delay = due - time.time()
            if delay > 0:
                time.sleep(delay)
            else:
                behind_max = max(behind_max, -delay)
            now = time.time()
            batches: dict[int, list[bytes]] = {}
            for k in range(phase, count, phases):
                x = 100.0 * math.cos(0.01 * tick + k)
                payload = (
                    f'{{"v":1,"type":"state","participant":"{ids[k]}","seq":{tick},'
                    f'"t":{now:.6f},"x_m":{x:.3f},"y_m":{k * 0.5:.3f},"yaw_rad":0.5,'
                    f'"speed_mps":8.0,"accel_mps2":0.1,"fix":"rtk_fixed"}}'
                ).encode()
                index = k // PARTICIPANTS_PER_CONNECTION
                packet_id = struct.pack("!H", packet_ids[index])
                packet_ids[index] = packet_ids[index] % 65535 + 1
                body_len = len(topics[k]) + 2 + len(payload)
                batches.setdefault(index, []).append(
                    b"\x32" + remaining_length(body_len) + topics[k] + packet_id + payload
                )
                sent += 1
            for index, packets in batches.items():
                conns[index].sendall(b"".join(packets))
            acked_bytes += read_acks()
    deadline = time.time() + 10
    while acked_bytes < 4 * sent and time.time() < deadline:
        time.sleep(0.01)
        acked_bytes += read_acks()
    for conn in conns:
        with contextlib.suppress(OSError):
            conn.sendall(b"\xe0\x00")
            conn.close()
    result.put(
        {
            "sent": sent,
            "acked": acked_bytes // 4,
            "behind_max_ms": behind_max * 1e3,
            "cpu_s": time.process_time() - cpu0,
        }
    )


# -- the systems under test ---------------------------------------------------------------------
def _bridge_process(
    database_url: str, mqtt_url: str, field_id: str, stop: Any, ready: Any, result: Any
) -> None:
    from recorder.recorder import Recorder, run_bridge

    cpu0 = time.process_time()
    recorder = Recorder(database_url, field_id)
    run_bridge(recorder, mqtt_url=mqtt_url, stop=stop, on_started=ready.set)
    result.put({**recorder.snapshot(), "cpu_s": time.process_time() - cpu0})


def _api_process(
    database_url: str, mqtt_url: str, field_id: str, port: int, stop: Any, ready: Any, result: Any
) -> None:
    """The real API (``backend.app.create_app`` under uvicorn, as ``troublemaker api`` runs it):
    its live hub on the fast feed, the field supervisor, the job queue, ``/api/live``."""
    import threading

    import uvicorn

    from backend.app import create_app
    from config.settings import Settings

    settings = Settings(
        database_url=database_url,
        mqtt_url=mqtt_url,
        field_id=field_id,
        api_port=port,
        viser_port=0,
    )
    server = uvicorn.Server(
        uvicorn.Config(
            create_app(settings),
            host="127.0.0.1",
            port=port,
            log_level="warning",
            timeout_graceful_shutdown=5,
        )
    )

    def watch() -> None:
        while not server.started and not stop.is_set():
            time.sleep(0.05)
        ready.set()
        stop.wait()
        server.should_exit = True

    cpu0 = time.process_time()
    threading.Thread(target=watch, daemon=True).start()
    server.run()
    result.put({"api": True, "cpu_s": time.process_time() - cpu0})


class LiveClient:
    """A lean client of ``/api/live`` standing in for the browser's native WebSocket: the
    handshake as Chromium sends it (offering permessage-deflate, which uvicorn accepts, so the
    server compresses every frame as it does for a browser), then frames cut from 256 KiB reads
    and inflated in C.  The ``websockets`` library costs some 25 µs of Python per frame on the
    2-core reference machine, which would measure the client, not the server."""

    def __init__(self, host: str, port: int, path: str) -> None:
        import base64
        import zlib

        self.sock = socket.create_connection((host, port), timeout=10)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                "Sec-WebSocket-Version: 13\r\n"
                "Sec-WebSocket-Extensions: permessage-deflate; client_max_window_bits\r\n\r\n"
            ).encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                raise RuntimeError("the API closed the WebSocket handshake")
            head += chunk
        head, _, self.buf = head.partition(b"\r\n\r\n")
        if not head.startswith(b"HTTP/1.1 101"):
            raise RuntimeError(f"WebSocket refused: {head.splitlines()[0]!r}")
        extensions = [
            line.split(b":", 1)[1].decode().lower()
            for line in head.split(b"\r\n")
            if line.lower().startswith(b"sec-websocket-extensions:")
        ]
        self.deflate = any("permessage-deflate" in e for e in extensions)
        self.reset_context = any("server_no_context_takeover" in e for e in extensions)
        self.inflater = zlib.decompressobj(-15)
        self.sock.settimeout(0.25)

    def _pong(self, payload: bytes) -> None:
        mask = os.urandom(4)
        masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        self.sock.sendall(bytes([0x8A, 0x80 | len(payload)]) + mask + masked)

    def messages(self) -> list[str]:
        """The text messages of one read (may be empty after a timeout); raises EOFError once
        the server closed."""
        import zlib

        try:
            chunk = self.sock.recv(256 * 1024)
        except TimeoutError:
            return []
        if not chunk:
            raise EOFError
        data = self.buf + chunk
        out: list[str] = []
        pos, end = 0, len(data)
        while pos + 2 <= end:
            b0, b1 = data[pos], data[pos + 1]
            length, i = b1 & 0x7F, pos + 2
            if length == 126:
                if i + 2 > end:
                    break
                length, i = struct.unpack_from("!H", data, i)[0], i + 2
            elif length == 127:
                if i + 8 > end:
                    break
                length, i = struct.unpack_from("!Q", data, i)[0], i + 8
            if i + length > end:
                break
            payload = data[i : i + length]
            pos = i + length
            opcode = b0 & 0x0F
            if opcode == 0x8:
                raise EOFError
            if opcode == 0x9:
                self._pong(payload)
                continue
            if opcode != 0x1:
                continue  # uvicorn sends whole text messages: no continuation frames
            if b0 & 0x40:  # RSV1: compressed
                payload = self.inflater.decompress(payload + b"\x00\x00\xff\xff")
                if self.reset_context:
                    self.inflater = zlib.decompressobj(-15)
            out.append(payload.decode())
        self.buf = data[pos:]
        return out

    def close(self) -> None:
        with contextlib.suppress(OSError):
            mask = os.urandom(4)
            self.sock.sendall(bytes([0x88, 0x82]) + mask + bytes([0x03 ^ mask[0], 0xE8 ^ mask[1]]))
            self.sock.close()


def _ws_process(port: int, batched: bool, stop: Any, ready: Any, result: Any) -> None:
    """A consumer of ``/api/live`` as the browser is one: logs in over HTTP, opens the
    WebSocket (``LiveClient``), parses every frame as JSON; ``stream_lag_ms`` = arrival of a
    state frame here − its sender's ``t`` (one clock: the same machine)."""
    import urllib.request

    from recorder.linkstats import LagHistogram

    decode = json.JSONDecoder().decode
    deadline = time.monotonic() + 60
    while True:
        try:
            request = urllib.request.Request(
                f"http://127.0.0.1:{port}/api/auth/login",
                data=json.dumps({"username": "admin", "password": "admin"}).encode(),
                headers={"content-type": "application/json"},
            )
            with urllib.request.urlopen(request, timeout=5) as response:
                token = json.loads(response.read())["access_token"]
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)
    lag = LagHistogram()
    counts = {"frames": 0, "state_frames": 0, "gaps": 0}
    last_seq: dict[str, int] = {}
    cpu0 = time.process_time()
    path = f"/api/live?token={token}" + ("&frames=batch" if batched else "")
    client = LiveClient("127.0.0.1", port, path)
    lags: list[float] = []
    try:
        while not stop.is_set():
            texts = client.messages()
            now = time.time()
            frames = [decode(text) for text in texts]
            if batched:
                frames = [f for batch in frames for f in batch["frames"]]
            for frame in frames:
                counts["frames"] += 1
                kind = frame["type"]
                if kind == "field":
                    ready.set()
                if kind != "state":
                    continue
                counts["state_frames"] += 1
                lags.append(now - frame["t"])
                pid, seq = frame["participant"], frame["seq"]
                previous = last_seq.get(pid)
                if previous is not None and seq > previous + 1:
                    counts["gaps"] += seq - previous - 1
                last_seq[pid] = seq
            if len(lags) >= 5000:
                lag.add(lags)
                lags = []
    except EOFError:
        pass  # the API stopped first
    finally:
        client.close()
    lag.add(lags)
    result.put(
        {
            **counts,
            "stream_lag_ms": lag.summary(),
            "participants_seen": len(last_seq),
            "deflate": client.deflate,
            "batched": batched,
            "cpu_s": time.process_time() - cpu0,
        }
    )


def _bare_process(mqtt_url: str, field_id: str, stop: Any, ready: Any, result: Any) -> None:
    """The ceiling: a plain paho client that only counts."""
    import paho.mqtt.client as mqtt

    from mqtt_bridge.client import BrokerAddress
    from mqtt_bridge.topics import all_participants

    address = BrokerAddress.from_url(mqtt_url)
    count = 0
    last = 0.0

    def on_message(client: Any, userdata: Any, message: Any) -> None:
        nonlocal count, last
        count += 1
        last = time.time()

    def on_connect(client: Any, userdata: Any, flags: Any, reason: Any, props: Any) -> None:
        client.subscribe(all_participants(field_id, "state"), qos=0)

    def on_subscribe(*args: Any) -> None:
        ready.set()

    client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=f"bench-bare-{field_id}")
    client.on_message, client.on_connect, client.on_subscribe = on_message, on_connect, on_subscribe
    cpu0 = time.process_time()
    client.connect(address.host, address.port, keepalive=30)
    client.loop_start()
    stop.wait()
    client.disconnect()
    client.loop_stop()
    result.put({"received": count, "last_at": last, "cpu_s": time.process_time() - cpu0})


def _count_rows(database_url: str, field_id: str) -> int:
    import psycopg

    with psycopg.connect(database_url) as conn:
        row = conn.execute("select count(*) from telemetry where field_id = %s", (field_id,))
        return int(row.fetchone()[0])  # type: ignore[index]


def _start_publishers(
    url: str, field_id: str, participants: int, seconds: float, processes: int, result: Any
) -> tuple[list[Any], float]:
    start_at = time.time() + 2.0 + 0.002 * participants
    share = math.ceil(participants / processes)
    procs = []
    for first in range(0, participants, share):
        proc = _CTX.Process(
            target=_publisher,
            args=(
                url,
                field_id,
                first,
                min(share, participants - first),
                seconds,
                start_at,
                result,
            ),
        )
        proc.start()
        procs.append(proc)
    return procs, start_at


def _collect(results: Any, count: int, systems: list[Any]) -> list[dict[str, Any]]:
    """Up to ``count`` results, giving up early once no process that could send one is alive."""
    parts: list[dict[str, Any]] = []
    deadline = time.monotonic() + 90
    while len(parts) < count and time.monotonic() < deadline:
        try:
            parts.append(results.get(timeout=1.0))
        except queue.Empty:
            if not any(proc.is_alive() for proc in systems):
                # A process flushes its result before it exits: one last look.
                with contextlib.suppress(queue.Empty):
                    parts.append(results.get(timeout=0.5))
                break
    return parts


def run_once(
    *,
    pipeline: str,
    participants: int,
    seconds: float,
    mqtt: Broker,
    database_url: str,
    publishers: int = 2,
    live_frames: str = "batch",
) -> dict[str, Any]:
    """One load level through one pipeline (``bridge``: the bridge, the API and a WebSocket
    consumer of its live stream; ``bare``: the bare subscriber).  ``live_frames``: ``single``
    (one WebSocket message per frame) or ``batch`` (as the frontend asks)."""
    field_id = f"b{uuid.uuid4().hex[:8]}"
    stop = _CTX.Event()
    results = _CTX.Queue()
    systems = []
    cpu_broker0 = _cpu_s(mqtt.pid) if mqtt.pid else None
    readies = []
    if pipeline == "bridge":
        api_port = _free_port()
        targets: list[tuple[Callable[..., None], tuple[Any, ...]]] = [
            (_bridge_process, (database_url, mqtt.url, field_id, stop)),
            (_api_process, (database_url, mqtt.url, field_id, api_port, stop)),
            (_ws_process, (api_port, live_frames == "batch", stop)),
        ]
    else:
        targets = [(_bare_process, (mqtt.url, field_id, stop))]
    for target, args in targets:
        ready = _CTX.Event()
        readies.append(ready)
        systems.append(_CTX.Process(target=target, args=(*args, ready, results)))
    for proc in systems:
        proc.start()
    for ready in readies:
        if not ready.wait(90):
            for proc in systems:
                proc.terminate()
            raise RuntimeError(f"a {pipeline} subscriber did not come up")
    api_cpu0 = _cpu_s(systems[1].pid) if pipeline == "bridge" and systems[1].pid else None
    pub_results = _CTX.Queue()
    machine0 = _machine_cpu()
    pubs, start_at = _start_publishers(
        mqtt.url, field_id, participants, seconds, publishers, pub_results
    )
    pub_stats = [pub_results.get(timeout=seconds + 120) for _ in pubs]
    for proc in pubs:
        proc.join(timeout=10)
    ended_at = time.time()
    machine1 = _machine_cpu()
    api_cpu1 = _cpu_s(systems[1].pid) if api_cpu0 is not None and systems[1].pid else None
    sent = sum(p["sent"] for p in pub_stats)
    out: dict[str, Any] = {
        "pipeline": pipeline,
        "participants": participants,
        "seconds": seconds,
        "offered_msgs_per_s": participants * RATE_HZ,
        "messages_sent": sent,
        # States the broker acknowledged (QoS 1): taken responsibility for.
        "messages_acked_by_broker": sum(p["acked"] for p in pub_stats),
        "publisher_behind_max_ms": max(p["behind_max_ms"] for p in pub_stats),
        "publisher_cpu_s": sum(p["cpu_s"] for p in pub_stats),
        "publish_duration_s": ended_at - start_at,
        # How busy the whole machine was while publishing (1.0 = every core), everything
        # included: this benchmark, Postgres, and whatever else runs on a shared machine.
        "machine_cpu_busy": (machine1[0] - machine0[0]) / max(1e-9, machine1[1] - machine0[1]),
    }
    if pipeline == "bridge":
        # Drain: wait until every row is in, or the count stops moving for 3 s (max 30 s).
        persisted, still_since = -1, time.monotonic()
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            count = _count_rows(database_url, field_id)
            if count >= sent:
                break
            if count != persisted:
                persisted, still_since = count, time.monotonic()
            elif time.monotonic() - still_since > 3:
                break
            time.sleep(0.25)
        stop.set()
        parts = _collect(results, len(systems), systems)
        bridge = next((p for p in parts if "persisted" in p), None)
        stream = next((p for p in parts if "frames" in p), None)
        api = next((p for p in parts if "api" in p), None)
        if bridge is None or stream is None or api is None:
            for proc in systems:
                proc.join(timeout=10)
            dead = [p.name for p in systems if p.exitcode not in (0, None)]
            return {**out, "ok": False, "lost": None, "error": f"process(es) failed: {dead}"}
        persisted = _count_rows(database_url, field_id)
        out.update(
            {
                "messages_persisted": persisted,
                "lost": sent - persisted,
                "bridge_seq_lost": bridge["lost"],
                "bridge_dropped": bridge["dropped"],
                "bridge_rejected": bridge["rejected"],
                "db_lag_ms": bridge["db_lag_ms"],
                # The live stream as the browser gets it: state frames over /api/live.  A
                # consumer that falls 50 ms behind gets each participant's newest state only
                # (backend/live/hub.py): those superseded states are ``stream_lost``.
                "stream_frames": stream["state_frames"],
                "stream_lost": sent - stream["state_frames"],
                "stream_seq_gaps": stream["gaps"],
                "stream_participants_seen": stream["participants_seen"],
                "stream_lag_ms": stream["stream_lag_ms"],
                "bridge_cpu_s": bridge["cpu_s"],
                "bridge_cpu_us_per_msg": 1e6 * bridge["cpu_s"] / max(1, sent),
                # While publishing (start-up excluded); and the WebSocket client's own cost.
                "api_cpu_s": None if api_cpu1 is None else api_cpu1 - (api_cpu0 or 0.0),
                "api_cpu_us_per_msg": None
                if api_cpu1 is None
                else 1e6 * (api_cpu1 - (api_cpu0 or 0.0)) / max(1, sent),
                "ws_client_cpu_s": stream["cpu_s"],
                "ws_permessage_deflate": stream["deflate"],
                "live_frames": "batch" if stream["batched"] else "single",
            }
        )
        out["ok"] = bool(
            out["lost"] == 0
            and out["db_lag_ms"]["p99"] is not None
            and out["db_lag_ms"]["p99"] <= DB_LAG_GOAL_MS
        )
    else:
        time.sleep(2.0)  # keeping up means everything is in within 2 s of the end
        stop.set()
        parts = _collect(results, 1, systems)
        if not parts:
            return {**out, "ok": False, "lost": None, "error": "the bare subscriber failed"}
        (bare,) = parts
        out.update(
            {
                "messages_received": bare["received"],
                "lost": sent - bare["received"],
                "bare_cpu_s": bare["cpu_s"],
                "bare_cpu_us_per_msg": 1e6 * bare["cpu_s"] / max(1, bare["received"]),
            }
        )
        out["ok"] = out["lost"] == 0
    for proc in systems:
        proc.join(timeout=30)
    if cpu_broker0 is not None and mqtt.pid:
        out["broker_cpu_s"] = (_cpu_s(mqtt.pid) or 0.0) - cpu_broker0
    return out


def search_max(
    *,
    pipeline: str,
    start: int,
    seconds: float,
    mqtt: Broker,
    database_url: str,
    known: dict[str, Any] | None = None,
    max_steps: int = 5,
    live_frames: str = "batch",
) -> tuple[float, list[dict[str, Any]]]:
    """Highest participants × 20 Hz that passes, by ×1.5 steps up or down, then one bisection."""
    steps: list[dict[str, Any]] = []

    def attempt(n: int) -> bool:
        result = run_once(
            pipeline=pipeline,
            participants=n,
            seconds=seconds,
            mqtt=mqtt,
            database_url=database_url,
            live_frames=live_frames,
        )
        steps.append(result)
        print(json.dumps({k: result[k] for k in ("pipeline", "participants", "lost", "ok")}))
        return bool(result["ok"])

    passed = start if (known["ok"] if known else attempt(start)) else None
    failed = None if passed else start
    n = start
    for _ in range(max_steps - 1):
        if passed is not None and failed is not None:
            break
        n = int(n * 1.5) if failed is None else max(10, int(n / 1.5))
        if attempt(n):
            passed = n
        else:
            failed = n
    if passed is not None and failed is not None and failed - passed > 0.1 * passed:
        middle = (passed + failed) // 2
        if attempt(middle):
            passed = middle
    return (passed or 0) * RATE_HZ, steps


def _versions() -> dict[str, Any]:
    def run(cmd: list[str]) -> str | None:
        try:
            out = subprocess.run(cmd, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return (
            (out.stdout or out.stderr).strip().splitlines()[0]
            if (out.stdout or out.stderr)
            else None
        )

    cpu = next(
        (
            line.split(":", 1)[1].strip()
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("model name")
        ),
        platform.processor(),
    )
    return {
        "cpus": os.cpu_count(),
        "cpu_model": cpu,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "mosquitto": run([MOSQUITTO, "-h"]) if Path(MOSQUITTO).exists() else None,
    }


def _p99(summary: dict[str, Any] | None) -> float:
    return math.inf if not summary or summary.get("p99") is None else float(summary["p99"])


def run_bridge_bench(
    *,
    participants: int,
    seconds: float,
    mqtt_url: str | None,
    database_url: str | None,
    search: bool = True,
    step_seconds: float = 10.0,
    telemetry_index: str = "migrations",
    max_queued_messages: int | None = None,
    live_frames: str = "batch",
) -> dict[str, Any]:
    """The benchmark (see the module docstring); returns the JSON-ready result."""
    started = time.time()
    # The machine may be shared: the load average says how much else was running.
    load_before = os.getloadavg()
    with (
        broker(mqtt_url, max_queued_messages) as mqtt,
        database(database_url, telemetry_index) as db_url,
    ):
        main = run_once(
            pipeline="bridge",
            participants=participants,
            seconds=seconds,
            mqtt=mqtt,
            database_url=db_url,
            live_frames=live_frames,
        )
        print(json.dumps({k: main[k] for k in ("participants", "lost", "ok")}))
        result: dict[str, Any] = {
            "participants": participants,
            "seconds": seconds,
            "rate_hz": RATE_HZ,
            "messages_sent": main["messages_sent"],
            "messages_persisted": main.get("messages_persisted"),
            "lost": main["lost"],
            "db_lag_ms": main.get("db_lag_ms"),
            "stream_lag_ms": main.get("stream_lag_ms"),
            "stream_lost": main.get("stream_lost"),
            "goals": {
                "zero_loss": main["lost"] == 0,
                "db_lag_p99_le_1000_ms": _p99(main.get("db_lag_ms")) <= DB_LAG_GOAL_MS,
                "stream_lag_p99_le_100_ms": _p99(main.get("stream_lag_ms")) <= STREAM_LAG_GOAL_MS,
            },
            "main_run": main,
            "broker": mqtt.kind,
            "broker_note": mqtt.note,
            "database": "given (DATABASE_URL)" if database_url else "embedded Postgres",
            "telemetry_index": telemetry_index,
            "machine": _versions(),
        }
        if search:
            step = min(step_seconds, seconds)
            max_rate, bridge_steps = search_max(
                pipeline="bridge",
                start=participants,
                seconds=step,
                mqtt=mqtt,
                database_url=db_url,
                known=main if step == seconds else None,
                live_frames=live_frames,
            )
            bare_rate, bare_steps = search_max(
                pipeline="bare", start=participants, seconds=step, mqtt=mqtt, database_url=db_url
            )
            result.update(
                {
                    "max_sustained_msgs_per_s": max_rate,
                    "bare_subscriber_msgs_per_s": bare_rate,
                    "bridge_to_bare_ratio": max_rate / bare_rate if bare_rate else None,
                    "search_step_seconds": step,
                    "search_steps": bridge_steps + bare_steps,
                }
            )
        else:
            result.update({"max_sustained_msgs_per_s": None, "bare_subscriber_msgs_per_s": None})
    result["wall_s"] = time.time() - started
    result["machine"]["loadavg_1_5_15_before"] = load_before
    result["machine"]["loadavg_1_5_15_after"] = os.getloadavg()
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--participants", type=int, default=1000)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--json", type=Path, required=True, help="write the result here")
    parser.add_argument(
        "--step-seconds", type=float, default=10.0, help="length of each search step"
    )
    parser.add_argument("--no-search", action="store_true", help="only the main run")
    parser.add_argument(
        "--telemetry-index",
        choices=sorted(TELEMETRY_INDEXES),
        default="migrations",
        help="index on telemetry: as the migrations make it, or a what-if",
    )
    parser.add_argument(
        "--max-queued-messages",
        type=int,
        default=None,
        help="per-client queue of the Mosquitto started here (default: `up`'s, "
        "mqtt_bridge/access.py)",
    )
    parser.add_argument(
        "--live-frames",
        choices=("single", "batch"),
        default="batch",
        help="the WebSocket client's /api/live mode: batches (?frames=batch, the browser's) or"
        " a message per frame",
    )
    args = parser.parse_args(argv)
    result = run_bridge_bench(
        participants=args.participants,
        seconds=args.seconds,
        mqtt_url=os.environ.get("MQTT_URL"),
        database_url=os.environ.get("DATABASE_URL"),
        search=not args.no_search,
        telemetry_index=args.telemetry_index,
        max_queued_messages=args.max_queued_messages,
        step_seconds=args.step_seconds,
        live_frames=args.live_frames,
    )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    summary = {k: result[k] for k in ("messages_sent", "lost", "db_lag_ms", "stream_lag_ms")}
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
