"""Database writes that must not hold up the e-stop: applied after it, in order, retried while
the database is away.

One thread, one FIFO: the e-stop's latch, its run abort and each update of its record land in
the order they happened, so a late "sent" can never overwrite an earlier "confirmed".  In
memory: a process killed before the database came back loses what was waiting; the restart
then comes back on hold (backend/field/safety.py), and every participant has already braked.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass

from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session

from db.session import session_scope

log = logging.getLogger(__name__)

RETRY_MIN_S = 0.2
RETRY_MAX_S = 2.0


@dataclass(frozen=True)
class Write:
    apply: Callable[[Session], None]
    what: str
    """For the log: "the e-stop latch by o1"."""


class OrderedWriter:
    def __init__(self, database_url: str) -> None:
        self.database_url = database_url
        self._queue: queue.Queue[Write | None] = queue.Queue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ordered-writer", daemon=True)
        self.waiting_since: float | None = None
        """When the write at the head started waiting for the database (unix s), or None."""

    def start(self) -> OrderedWriter:
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        """Finish what is queued (for up to ``timeout_s``), then stop."""
        self._queue.put(None)
        self._thread.join(timeout=timeout_s)
        self._stop.set()

    def submit(self, apply: Callable[[Session], None], *, what: str) -> None:
        self._queue.put(Write(apply, what))

    @property
    def pending(self) -> int:
        return self._queue.qsize()

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            self._apply(item)

    def _apply(self, item: Write) -> None:
        delay = RETRY_MIN_S
        warned = False
        while not self._stop.is_set():
            try:
                with session_scope(self.database_url) as session:
                    item.apply(session)
            except OperationalError as exc:
                if not warned:
                    log.error("%s waits for the database: %s", item.what, str(exc).splitlines()[0])
                    warned = True
                self._stop.wait(delay)
                delay = min(RETRY_MAX_S, delay * 2)
                continue
            except Exception:  # a bug in one write must not block those behind it
                log.exception("%s could not be written", item.what)
            else:
                if warned:
                    log.warning("%s reached the database", item.what)
            return
