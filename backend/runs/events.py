"""Run events: every change of a run, by whichever process made it, reaches the live hub once.

Runs change in the API (its routes, its field supervisor, the e-stop's records) and in the
worker (a run's outcome, through its outbox); only the API holds the live hub, so a change must
travel from the writer's transaction to the API.  Postgres LISTEN/NOTIFY carries it:

- the write side is :func:`announce`, called by ``backend/runs/service.py`` wherever a run is
  created, moved (``transition``, the one place a state is written) or reordered, so no path
  can forget it.  Its NOTIFY belongs to the writer's transaction: it is delivered when that
  commits and never if it rolls back, so whoever hears of a change can read it;
- the read side is :class:`RunEventListener`, a thread in the API with a connection of its own,
  which turns notifications into frames for the hub (built in :func:`frames`, the one place
  they are made).  A run is read when its notification arrives, so two changes committed in
  quick succession may be told as one, in the later state (a live view wants the latest; the
  history is the run's events).  It reconnects with back-off when the database goes away;
  what was committed meanwhile was announced to nobody, so after a reconnect it sends a
  refresh: the field's active runs, those ended or created since the connection was lost,
  and the queue.

The alternatives were worse: a broadcast after each commit in the API misses the worker's
changes and those of the supervisor, which commits in its own sessions (the frontend polled the
queue every second for them), and an MQTT message from the writer could be heard before its
commit or be lost between the commit and the send.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Iterable
from typing import TYPE_CHECKING

import psycopg
from sqlalchemy import func, or_, select
from sqlalchemy.orm import Session

from backend.live.frames import QueueFrame, RunFrame
from backend.runs.schemas import RunOut
from backend.runs.states import ACTIVE
from db.models import Run
from db.session import libpq_url, session_scope

if TYPE_CHECKING:
    from backend.live.hub import LiveHub

log = logging.getLogger(__name__)

CHANNEL = "run_changed"
# Waits for a notification this long before looking whether the listener is stopping.
POLL_S = 0.5
# After the first notification, what else arrives within this is sent in the same batch (a
# campaign's runs are queued in one transaction: one queue frame for all of them).
BATCH_S = 0.01
RETRY_MIN_S, RETRY_MAX_S = 0.2, 5.0
# A change committed after the listener lost its connection may have been decided (its run
# event's time) a little before: an outbox record of the worker waits out the same outage.
REFRESH_SLACK_S = 60.0
# Runs whose last frame is remembered, so that a run read twice unchanged is told once.
SENT_MAX = 1000


def announce(session: Session, *, field_id: str, run_id: int | None, queue: bool = True) -> None:
    """Tell the API, when ``session`` commits, that run ``run_id`` changed (None: only the
    order of the queue); ``queue``: whether the field's queue changed with it."""
    payload = json.dumps({"field": field_id, "run": run_id, "queue": queue})
    session.execute(select(func.pg_notify(CHANNEL, payload)))


def frames(runs: Iterable[Run], *, queue: bool) -> list[RunFrame | QueueFrame]:
    """The live frames of changed runs: one ``run`` frame each, then one ``queue`` frame if the
    queue changed (a browser refetches the queue on it)."""
    out: list[RunFrame | QueueFrame] = [
        RunFrame(type="run", run=RunOut.model_validate(run, from_attributes=True)) for run in runs
    ]
    if queue:
        out.append(QueueFrame(type="queue"))
    return out


class RunEventListener:
    """The API's ear for run changes (see the module): ``start`` it, ``stop`` it at shutdown."""

    def __init__(self, *, database_url: str, field_id: str, hub: LiveHub) -> None:
        self.database_url = database_url
        self.field_id = field_id
        self.hub = hub
        self.listening = threading.Event()
        """Set while LISTEN is in place: what commits from then on reaches the hub."""
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._run, name="run-events", daemon=True)
        self._sent: OrderedDict[int, RunOut] = OrderedDict()
        """The last run sent of each run (the newest ``SENT_MAX``)."""

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stopping.set()
        self._thread.join(timeout_s)

    def _run(self) -> None:
        lost_at: float | None = None
        delay = RETRY_MIN_S
        while not self._stopping.is_set():
            try:
                # TCP keepalives: a database that vanished without closing the connection is
                # noticed within about 10 s, not when the kernel gives up.
                with psycopg.connect(
                    libpq_url(self.database_url),
                    autocommit=True,
                    connect_timeout=5,
                    keepalives=1,
                    keepalives_idle=5,
                    keepalives_interval=2,
                    keepalives_count=2,
                ) as conn:
                    conn.execute(f"LISTEN {CHANNEL}")
                    self.listening.set()
                    if lost_at is not None:
                        log.warning("run events: listening again; refreshing what was missed")
                        self._refresh(since=lost_at - REFRESH_SLACK_S)
                        lost_at = None
                    delay = RETRY_MIN_S
                    while not self._stopping.is_set():
                        batch = list(conn.notifies(timeout=POLL_S, stop_after=1))
                        if batch:
                            batch += conn.notifies(timeout=BATCH_S)
                            self._emit([n.payload for n in batch])
            except Exception as exc:  # the listener must outlive whatever the database does
                self.listening.clear()
                if lost_at is None:
                    lost_at = time.time()
                    log.error("run events: not listening: %s", str(exc).strip().splitlines()[0])
                self._stopping.wait(delay)
                delay = min(delay * 2, RETRY_MAX_S)
        self.listening.clear()

    def _emit(self, payloads: list[str]) -> None:
        run_ids: set[int] = set()
        queue = False
        for payload in payloads:
            change = json.loads(payload)
            if change["field"] != self.field_id:
                continue
            if change["run"] is not None:
                run_ids.add(change["run"])
            queue = queue or change["queue"]
        if not run_ids and not queue:
            return
        with session_scope(self.database_url) as session:
            runs = session.scalars(select(Run).where(Run.id.in_(run_ids)).order_by(Run.id))
            self._broadcast(frames(runs, queue=queue))

    def _refresh(self, *, since: float) -> None:
        with session_scope(self.database_url) as session:
            runs = session.scalars(
                select(Run)
                .where(
                    Run.field_id == self.field_id,
                    or_(Run.state.in_(ACTIVE), Run.ended_at >= since, Run.created_at >= since),
                )
                .order_by(Run.id)
            )
            self._broadcast(frames(runs, queue=True))

    def _broadcast(self, out: list[RunFrame | QueueFrame]) -> None:
        # A run is read when its notification arrives, so two changes committed in quick
        # succession may both be read in their final state: the second reading is not news.
        for frame in out:
            if frame["type"] == "run":
                run = frame["run"]
                run_id = run.id
                if self._sent.get(run_id) == run:
                    continue
                self._sent[run_id] = run
                self._sent.move_to_end(run_id)
                if len(self._sent) > SENT_MAX:
                    self._sent.popitem(last=False)
            self.hub.broadcast(frame)
