"""The bridge's recorder: every state and command message of a field into Postgres, batched,
and the field's link statistics.

States go to ``telemetry`` and everything else to ``commands``, one binary COPY per batch and
table (a batch is what arrived in ``flush_interval_s``, at most ``max_batch`` rows) into a
temporary table, then ``INSERT … ON CONFLICT DO NOTHING``: a message the broker delivers twice
(a redelivery after a crash or a reconnect, a retained status sent again on subscribing) is
stored once (unique indexes of migration 0010) and counted in ``already_stored``.

Nothing that reached the broker is lost to a bridge crash: the bridge's subscriber is a
persistent session (``tm-bridge-<field>``, ``clean_session=False``) at QoS 1, and a message is
acknowledged to the broker only once every row received up to it is committed.  Until then the
broker keeps it, and redelivers it to the restarted bridge.  While the database is away the
rows wait in memory (at most the broker's in-flight window, ``mqtt_bridge.access.BrokerLimits``)
and the broker queues the rest; they are written when it returns, oldest first.  Memory is
bounded here too (``max_buffered`` rows, then the oldest are dropped *and counted*).

Messages come in through ``subscriber(url)``: a ``FastSubscriber`` that hands raw payloads to
``on_raw``, which decodes states on the fast validated path (``mqtt_bridge.fastcodec``) straight
into rows and everything else through the codec (``on_message``).  This is the path that keeps
up with a thousand participants.

Per participant it measures rate, one-way latency, loss by ``seq`` gaps and the round-trip time
of controls (``link_stats()``), and the bridge's own broker-to-database lag (``snapshot()``);
every ``stats_interval_s`` the per-link figures go to the ``link_stats`` table when it exists.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import psycopg
from psycopg import sql
from sqlalchemy import BigInteger, Double, Integer, String
from sqlalchemy.dialects.postgresql import JSONB
from sqlalchemy.types import TypeEngine

from db.models import Base, CommandRecord, LinkStat, TelemetrySample
from db.session import libpq_url
from mqtt_bridge.fastcodec import StateWire, decode_fast
from mqtt_bridge.fastsub import FastSubscriber
from mqtt_bridge.pacing import FixedRate
from mqtt_bridge.protocol import AckMsg, ControlMsg, Message, ProtocolError, StateMsg
from mqtt_bridge.topics import Topic, everything
from recorder.linkstats import LagHistogram, LinkStats

log = logging.getLogger(__name__)

# The binary COPY's type of each SQLAlchemy column type the recorded tables use.
_COPY_TYPES: dict[type[TypeEngine[Any]], str] = {
    BigInteger: "int8",
    Integer: "int4",
    Double: "float8",
    String: "varchar",
    JSONB: "jsonb",
}


def _copy_columns(model: type[Base]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The columns a row of ``model``'s table is written with (all but the generated key), in
    the table's order, and their COPY types."""
    columns = [c for c in model.__table__.columns if not c.primary_key]
    return tuple(c.name for c in columns), tuple(_COPY_TYPES[type(c.type)] for c in columns)


# The rows below are built in these orders.
TELEMETRY_COLUMNS, TELEMETRY_TYPES = _copy_columns(TelemetrySample)
COMMAND_COLUMNS, COMMAND_TYPES = _copy_columns(CommandRecord)
LINK_STATS_COLUMNS, LINK_STATS_TYPES = _copy_columns(LinkStat)
# Where a batch lands first: COPY cannot skip rows that are already stored, INSERT … SELECT can.
# Temporary tables (one per table and connection) emptied by every commit.
_STAGING = {"telemetry": "tm_staging_telemetry", "commands": "tm_staging_commands"}
_T_SENT = TELEMETRY_COLUMNS.index("t_sent")
_C_T_SENT = COMMAND_COLUMNS.index("t_sent")
_REJECTION_LOG_EVERY_S = 5.0


@dataclass
class RecorderStats:
    received: int = 0
    persisted: int = 0
    """Rows known to be in the database: written now, or found there already."""
    already_stored: int = 0
    """Of ``persisted``, rows the database had already (delivered twice by the broker)."""
    dropped: int = 0
    rejected: int = 0
    flush_failures: int = 0
    last_error: str | None = None


class Recorder:
    def __init__(
        self,
        database_url: str,
        field_id: str,
        *,
        flush_interval_s: float = 0.1,
        max_batch: int = 20_000,
        max_buffered: int = 2_000_000,
        stats_interval_s: float = 1.0,
    ) -> None:
        self._url = libpq_url(database_url)
        self.field_id = field_id
        self.flush_interval_s = flush_interval_s
        self.max_batch = max_batch
        self.max_buffered = max_buffered
        self.stats_interval_s = stats_interval_s
        self._states: deque[tuple] = deque()
        self._commands: deque[tuple] = deque()
        self._lock = threading.Lock()
        self._conn: psycopg.Connection | None = None
        self.stats = RecorderStats()
        self.links = LinkStats()
        self.db_lag = LagHistogram()
        self._subscriber: FastSubscriber | None = None
        self._store_link_stats = True
        self._stats_due = time.monotonic() + stats_interval_s
        # Flushes start every flush_interval_s, not flush_interval_s after the last one
        # ended (which would add the COPY's own duration to every row's lag).
        self.flush_rate = FixedRate(
            flush_interval_s, what=f"the bridge of {field_id}: a flush", logger=log
        )
        self._last_rejection_log = 0.0

    # -- input -----------------------------------------------------------------------------
    def subscriber(
        self,
        url: str,
        *,
        client_id: str | None = None,
        username: str | None = None,
        password: str | None = None,
    ) -> FastSubscriber:
        """A (not yet started) fast subscriber to the whole field that feeds ``on_raw``: the
        persistent session ``client_id`` (default ``tm-bridge-<field>``; one bridge per field,
        a second one with the same id takes the session over), acknowledged by ``flush``."""
        self._subscriber = FastSubscriber(
            url,
            client_id=client_id or f"tm-bridge-{self.field_id}",
            filters={everything(self.field_id): 1},
            on_publish=self.on_raw,
            username=username,
            password=password,
            persistent=True,
            defer_acks=True,
        )
        return self._subscriber

    def on_raw(self, topic: str, payload: bytes, received: float) -> None:
        """A raw MQTT message: states on the fast path, everything else through the codec.

        An invalid payload is counted in ``stats.rejected`` and logged (at most every 5 s)."""
        try:
            parsed, message = decode_fast(topic, payload)
        except ProtocolError as exc:
            self.stats.rejected += 1
            if received - self._last_rejection_log > _REJECTION_LOG_EVERY_S:
                self._last_rejection_log = received
                log.warning(
                    "rejected message on %s (%d so far): %s", topic, self.stats.rejected, exc
                )
            return
        if isinstance(message, StateWire):
            self._record_state(parsed.field, message, received)
        else:
            self.on_message(parsed, message, received)

    def on_message(self, topic: Topic, message: Message, received: float) -> None:
        """A decoded message (from ``MqttLink`` or ``on_raw``)."""
        if isinstance(message, StateMsg):
            self._record_state(topic.field, message, received)
            return
        if isinstance(message, ControlMsg):
            self.links.on_control(message.participant, message.cmd_id, message.t, received)
        elif isinstance(message, AckMsg):
            self.links.on_ack(message.participant, message.cmd_id, message.ok, received)
        row: tuple = (
            topic.field,
            message.participant,
            topic.channel,
            message.type,
            getattr(message, "cmd_id", None),
            getattr(message, "run_id", None),
            message.seq,
            message.t,
            received,
            message.model_dump(mode="json", exclude_none=True),
        )
        self._append(self._commands, row)

    def _record_state(self, field_id: str, state: StateMsg | StateWire, received: float) -> None:
        """One state (either decoder's: the two have the same fields) into stats and a row."""
        self.links.on_state(state.participant, state.seq, state.t, received)
        self._append(
            self._states,
            (
                field_id,
                state.participant,
                state.seq,
                state.t,
                received,
                state.x_m,
                state.y_m,
                state.yaw_rad,
                state.speed_mps,
                state.accel_mps2,
                state.fix,
            ),
        )

    def _append(self, target: deque[tuple], row: tuple) -> None:
        with self._lock:
            self.stats.received += 1
            target.append(row)
            if len(self._states) + len(self._commands) > self.max_buffered:
                (self._states or self._commands).popleft()
                self.stats.dropped += 1

    # -- output ----------------------------------------------------------------------------
    @property
    def backlog(self) -> int:
        with self._lock:
            return len(self._states) + len(self._commands)

    def flush(self) -> int:
        """Write what is buffered; returns rows written (or found stored already).  Keeps the
        rows if the database fails.  Once all is written, acknowledges to the broker every
        message the subscriber had handed on when the flush began."""
        subscriber = self._subscriber
        # Read before the queues: every message handled by now has its row queued already.
        handled = subscriber.handled if subscriber is not None else 0
        written = 0
        for queue, table, columns, types, t_index in (
            (self._states, "telemetry", TELEMETRY_COLUMNS, TELEMETRY_TYPES, _T_SENT),
            (self._commands, "commands", COMMAND_COLUMNS, COMMAND_TYPES, _C_T_SENT),
        ):
            while True:
                with self._lock:
                    batch = list(itertools.islice(queue, self.max_batch))
                if not batch:
                    break
                try:
                    inserted = self._store(table, columns, types, batch)
                except psycopg.Error as exc:
                    self._failed(exc)
                    return written
                done = time.time()
                with self._lock:
                    for _ in batch:
                        queue.popleft()
                    self.stats.persisted += len(batch)
                    self.stats.already_stored += len(batch) - inserted
                self.db_lag.add([done - row[t_index] for row in batch])
                written += len(batch)
                if len(batch) < self.max_batch:
                    break
        if subscriber is not None and handled:
            subscriber.acknowledge(handled)
        if self._store_link_stats and time.monotonic() >= self._stats_due:
            self._stats_due = time.monotonic() + self.stats_interval_s
            self._write_link_stats()
        return written

    def _failed(self, exc: psycopg.Error) -> None:
        self.close()
        self.stats.flush_failures += 1
        self.stats.last_error = str(exc).strip().splitlines()[0] if str(exc) else "?"
        log.warning("database write failed, %d rows kept: %s", self.backlog, exc)

    def _connection(self) -> psycopg.Connection:
        if self._conn is None or self._conn.closed:
            self._conn = psycopg.connect(self._url, connect_timeout=3)
        return self._conn

    def _copy(
        self, table: str, columns: tuple[str, ...], types: tuple[str, ...], rows: list[tuple]
    ) -> None:
        """COPY ``rows`` into ``table`` and commit."""
        conn = self._connection()
        try:
            with conn.cursor() as cur:
                self._copy_rows(cur, table, columns, types, rows)
            conn.commit()
        except psycopg.Error:
            with contextlib.suppress(psycopg.Error):
                conn.rollback()
            raise

    def _store(
        self, table: str, columns: tuple[str, ...], types: tuple[str, ...], rows: list[tuple]
    ) -> int:
        """``rows`` into ``table`` unless stored already, committed; how many were new."""
        conn = self._connection()
        staging = sql.Identifier(_STAGING[table])
        names = sql.SQL(", ").join(map(sql.Identifier, columns))
        try:
            with conn.cursor() as cur:
                cur.execute(
                    sql.SQL(
                        "CREATE TEMPORARY TABLE IF NOT EXISTS {} ON COMMIT DELETE ROWS AS"
                        " SELECT {} FROM {} WITH NO DATA"
                    ).format(staging, names, sql.Identifier(table))
                )
                self._copy_rows(cur, _STAGING[table], columns, types, rows)
                cur.execute(
                    sql.SQL("INSERT INTO {} ({}) SELECT {} FROM {} ON CONFLICT DO NOTHING").format(
                        sql.Identifier(table), names, names, staging
                    )
                )
                inserted = cur.rowcount
            conn.commit()
        except psycopg.Error:
            with contextlib.suppress(psycopg.Error):
                conn.rollback()
            raise
        return inserted

    @staticmethod
    def _copy_rows(
        cur: psycopg.Cursor,
        table: str,
        columns: tuple[str, ...],
        types: tuple[str, ...],
        rows: list[tuple],
    ) -> None:
        statement = sql.SQL("COPY {} ({}) FROM STDIN (FORMAT BINARY)").format(
            sql.Identifier(table), sql.SQL(", ").join(map(sql.Identifier, columns))
        )
        with cur.copy(statement) as copy:
            copy.set_types(list(types))
            for row in rows:
                copy.write_row(row)

    def _write_link_stats(self) -> None:
        now = time.time()
        rows = [
            (
                self.field_id,
                s["participant"],
                now,
                s["rate_hz"],
                s["latency_ms_p50"],
                s["latency_ms_p99"],
                s["states"],
                s["lost"],
                s["duplicates"],
                s["restarts"],
                s["commands"],
                s["unacked"],
                s["rtt_ms_p50"],
                s["rtt_ms_max"],
            )
            for s in self.links.snapshot(now)
            if s["age_s"] is not None and s["age_s"] <= max(2.0, 2 * self.stats_interval_s)
        ]
        if not rows:
            return
        try:
            self._copy("link_stats", LINK_STATS_COLUMNS, LINK_STATS_TYPES, rows)
        except psycopg.errors.UndefinedTable:
            # The table comes with a later migration; the bridge must run without it.
            self._store_link_stats = False
            log.warning("no link_stats table in the database: link statistics are not stored")
        except psycopg.Error as exc:
            self._failed(exc)

    # -- statistics ------------------------------------------------------------------------
    def link_stats(self) -> list[dict[str, Any]]:
        """Per participant: rate_hz, latency_ms_p50/p99/last, states, lost, duplicates,
        restarts, commands, acks, nacks, unacked, rtt_ms_last/p50/max, age_s, last_seq."""
        return self.links.snapshot()

    def snapshot(self) -> dict[str, Any]:
        """The bridge as a whole: counters, backlog, broker-to-database lag (ms), link totals."""
        return {
            "field_id": self.field_id,
            "received": self.stats.received,
            "persisted": self.stats.persisted,
            "already_stored": self.stats.already_stored,
            "dropped": self.stats.dropped,
            "rejected": self.stats.rejected,
            "backlog": self.backlog,
            "flush_failures": self.stats.flush_failures,
            "last_error": self.stats.last_error,
            "db_lag_ms": self.db_lag.summary(),
            **self.links.totals(),
        }

    # -- lifecycle -------------------------------------------------------------------------
    def close(self) -> None:
        if self._conn is not None:
            with contextlib.suppress(psycopg.Error):
                self._conn.close()
        self._conn = None

    def drain(self, timeout_s: float = 10.0) -> None:
        """Write what is left (retrying for up to ``timeout_s``), then close the connection."""
        deadline = time.monotonic() + timeout_s
        while self.backlog and time.monotonic() < deadline:
            if not self.flush():
                time.sleep(0.2)
        self.close()


def run_bridge(
    recorder: Recorder,
    *,
    mqtt_url: str,
    stop: threading.Event,
    username: str | None = None,
    password: str | None = None,
    on_started: Callable[[], object] | None = None,
    log_every_s: float = 10.0,
) -> None:
    """The bridge's main loop (``troublemaker bridge``): a ``FastSubscriber`` to the whole
    field feeding ``recorder``, flushed every ``recorder.flush_interval_s`` until ``stop`` is
    set; then it stops listening and writes what is left.  ``on_started`` is called once
    subscribed.  Raises ``LinkError`` if the broker cannot be reached at start.

    Publishing (the health heartbeat) stays on an ``MqttLink``: this loop only receives."""
    subscriber = recorder.subscriber(mqtt_url, username=username, password=password).start()
    log.info("recording field %s from %s", recorder.field_id, subscriber.address.host)
    if on_started is not None:
        on_started()
    next_log = time.monotonic() + log_every_s
    try:
        while not recorder.flush_rate.wait(stop):
            recorder.flush()
            if time.monotonic() >= next_log:
                next_log += log_every_s
                s = recorder.snapshot()
                log.info(
                    "received %d, persisted %d, backlog %d, lost %d, rejected %d,"
                    " db lag p99 %s ms since start",
                    s["received"],
                    s["persisted"],
                    s["backlog"],
                    s["lost"],
                    s["rejected"],
                    s["db_lag_ms"]["p99"],
                )
    finally:
        subscriber.stop()
        recorder.drain()
