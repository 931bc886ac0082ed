"""The bridge's recorder: every state and command message of a field into Postgres, batched.

States go to ``telemetry`` and everything else to ``commands``, one COPY per
batch and table.  While the database is away the batches wait in memory and are written when it
returns, oldest first; nothing that reached the recorder is dropped unless memory would run out
(``max_buffered`` rows, then the oldest are dropped *and counted*).
"""

from __future__ import annotations

import contextlib
import json
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass

import psycopg

from db.session import libpq_url
from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import Message, StateMsg
from mqtt_bridge.topics import Topic, everything

log = logging.getLogger(__name__)

TELEMETRY_COLUMNS = (
    "field_id, participant, seq, t_sent, t_recv, x_m, y_m, yaw_rad, speed_mps, accel_mps2, fix"
)
COMMAND_COLUMNS = (
    "field_id, participant, channel, kind, cmd_id, run_id, seq, t_sent, t_recv, payload"
)


@dataclass
class RecorderStats:
    received: int = 0
    persisted: int = 0
    dropped: int = 0
    flush_failures: int = 0
    last_error: str | None = None


class Recorder:
    def __init__(
        self,
        database_url: str,
        field_id: str,
        *,
        flush_interval_s: float = 0.1,
        max_batch: int = 5000,
        max_buffered: int = 2_000_000,
    ) -> None:
        self._url = libpq_url(database_url)
        self.field_id = field_id
        self.flush_interval_s = flush_interval_s
        self.max_batch = max_batch
        self.max_buffered = max_buffered
        self._states: deque[tuple] = deque()
        self._commands: deque[tuple] = deque()
        self._lock = threading.Lock()
        self._conn: psycopg.Connection | None = None
        self.stats = RecorderStats()

    def attach(self, link: MqttLink) -> None:
        link.subscribe(everything(self.field_id), self.on_message, qos=1)

    def on_message(self, topic: Topic, message: Message, received: float) -> None:
        if isinstance(message, StateMsg):
            row: tuple = (
                topic.field,
                message.participant,
                message.seq,
                message.t,
                received,
                message.x_m,
                message.y_m,
                message.yaw_rad,
                message.speed_mps,
                message.accel_mps2,
                message.fix,
            )
            target = self._states
        else:
            row = (
                topic.field,
                message.participant,
                topic.channel,
                message.type,
                getattr(message, "cmd_id", None),
                getattr(message, "run_id", None),
                message.seq,
                message.t,
                received,
                json.dumps(message.model_dump(mode="json", exclude_none=True)),
            )
            target = self._commands
        with self._lock:
            self.stats.received += 1
            target.append(row)
            excess = len(self._states) + len(self._commands) - self.max_buffered
            for _ in range(max(0, excess)):
                (self._states or self._commands).popleft()
                self.stats.dropped += 1

    @property
    def backlog(self) -> int:
        with self._lock:
            return len(self._states) + len(self._commands)

    def flush(self) -> int:
        """Write what is buffered; returns rows written.  Keeps the rows if the database fails."""
        written = 0
        for queue, table, columns in (
            (self._states, "telemetry", TELEMETRY_COLUMNS),
            (self._commands, "commands", COMMAND_COLUMNS),
        ):
            while True:
                with self._lock:
                    batch = [queue[i] for i in range(min(self.max_batch, len(queue)))]
                if not batch:
                    break
                try:
                    self._copy(table, columns, batch)
                except psycopg.Error as exc:
                    self.close()
                    self.stats.flush_failures += 1
                    self.stats.last_error = str(exc).strip().splitlines()[0] if str(exc) else "?"
                    log.warning("database write failed, %d rows kept: %s", self.backlog, exc)
                    return written
                with self._lock:
                    for _ in batch:
                        queue.popleft()
                    self.stats.persisted += len(batch)
                written += len(batch)
        return written

    def _copy(self, table: str, columns: str, rows: list[tuple]) -> None:
        if self._conn is None or self._conn.closed:
            self._conn = psycopg.connect(self._url, connect_timeout=3)
        with self._conn.cursor() as cur, cur.copy(f"COPY {table} ({columns}) FROM STDIN") as copy:
            for row in rows:
                copy.write_row(row)
        self._conn.commit()

    def close(self) -> None:
        if self._conn is not None:
            with contextlib.suppress(psycopg.Error):
                self._conn.close()
        self._conn = None

    def run(self, stop: threading.Event) -> None:
        """Flush every ``flush_interval_s`` until ``stop`` is set, then flush what is left."""
        while not stop.wait(self.flush_interval_s):
            self.flush()
        deadline = time.monotonic() + 10.0
        while self.backlog and time.monotonic() < deadline:
            if not self.flush():
                time.sleep(0.2)
        self.close()
