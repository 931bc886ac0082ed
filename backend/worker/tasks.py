"""The worker's procrastinate tasks (named; ids only; each opens its own session)."""

from __future__ import annotations

import threading

import procrastinate

from backend.outbox import open_outbox
from backend.queue import RUN_QUEUE
from backend.worker import executor
from config.settings import get_settings
from db.outbox import Outbox

blueprint = procrastinate.Blueprint()
_outbox: Outbox | None = None
_outbox_lock = threading.Lock()


def worker_outbox() -> Outbox:
    """The worker process's outbox (``<data_dir>/outbox/worker.spool``), opened and started on
    first use.  The worker command calls it at start-up, so that results a killed worker left
    in the spool are written before any new run; it applies until the process exits (a record
    cut off mid-transaction by the exit is applied again by the next worker)."""
    global _outbox
    with _outbox_lock:
        if _outbox is None:
            _outbox = open_outbox(get_settings(), "worker")
            _outbox.start(daemon=True)
        return _outbox


@blueprint.task(name="run.execute", queue=RUN_QUEUE)
def execute_run(run_id: int) -> None:
    executor.execute(run_id, get_settings(), outbox=worker_outbox())
