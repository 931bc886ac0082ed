"""Records that follow an e-stop, handed to the outbox (db/outbox.py) off the caller's thread.

``Outbox.submit`` waits for its fsync (a few ms): the e-stop's path, which runs on the event
loop, on paho's thread (an acknowledgement) and on the re-sender's, must not.  One thread, one
FIFO, so the records reach the outbox, and the database, in the order they happened: a late
"sent" never overwrites an earlier "confirmed".
"""

from __future__ import annotations

import logging
import queue
import threading

from db.outbox import Outbox, Record

log = logging.getLogger(__name__)


class RecordFeeder:
    def __init__(self, outbox: Outbox) -> None:
        self.outbox = outbox
        self._queue: queue.Queue[Record | None] = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="record-feeder", daemon=True)

    def start(self) -> RecordFeeder:
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        """Hand on what is queued (for up to ``timeout_s``), then stop."""
        self._queue.put(None)
        self._thread.join(timeout=timeout_s)

    def submit(self, record: Record) -> None:
        """Queue ``record`` for the outbox; returns at once."""
        self._queue.put(record)

    @property
    def pending(self) -> int:
        return self._queue.qsize()

    def _run(self) -> None:
        while (record := self._queue.get()) is not None:
            try:
                self.outbox.submit(record)
            except Exception:  # OutboxFull or a disk error: said loudly, the next one goes on
                log.exception("the %s record %s could not be kept", record.kind, record.key)
