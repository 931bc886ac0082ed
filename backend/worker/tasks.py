"""The worker's procrastinate tasks (named; ids only; each opens its own session)."""

from __future__ import annotations

import logging
import os
import socket
import threading

import procrastinate

from backend.campaigns import lockstep
from backend.outbox import open_outbox
from backend.queue import LOCKSTEP_QUEUE, RUN_DRAW, RUN_QUEUE, STALLED_S
from backend.worker import executor
from config.settings import get_settings
from db.outbox import Outbox
from db.session import session_scope
from engine.runner import run_draw

log = logging.getLogger(__name__)
blueprint = procrastinate.Blueprint()
_outbox: Outbox | None = None
_outbox_lock = threading.Lock()
WORKER = f"{socket.gethostname()}:{os.getpid()}"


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


@blueprint.task(name="campaign.run", queue=LOCKSTEP_QUEUE)
def run_campaign_draw(campaign_id: int, index: int) -> None:
    """One draw of a lockstep campaign: claimed, simulated outside any transaction, recorded
    once (backend/campaigns/lockstep.py)."""
    url = get_settings().database_url
    assert url is not None
    with session_scope(url) as session:
        claim = lockstep.claim(session, campaign_id=campaign_id, index=index, worker=WORKER)
    if claim is None:
        return
    result = run_draw(claim.prepared, claim.index, claim.psi_command_s)
    with session_scope(url) as session:
        if not lockstep.record(session, campaign_id=campaign_id, result=result):
            log.warning("campaign %s draw %s was already recorded", campaign_id, index + 1)


@blueprint.periodic(cron="*/5 * * * * *")
@blueprint.task(
    name="campaign.retry_stalled",
    queue=LOCKSTEP_QUEUE,
    queueing_lock="campaign.retry_stalled",
    pass_context=True,
)
async def retry_stalled(context: procrastinate.JobContext, timestamp: int) -> None:
    """Put back on the queue the lockstep jobs of workers silent for ``STALLED_S`` (killed,
    or cut off): the draw they held is run by another worker, and recorded once.  A real-time
    run's job is never retried this way: it drove a field, and is ended by its own safety
    chain.  Also drops the lockstep queue's finished jobs older than an hour (this task alone
    leaves 720 an hour; a draw's record is its row in campaign_draws, not its job)."""
    manager = context.app.job_manager
    await manager.delete_old_jobs(nb_hours=1, queue=LOCKSTEP_QUEUE)
    for job in await manager.get_stalled_jobs(
        seconds_since_heartbeat=STALLED_S, task_name=RUN_DRAW
    ):
        log.warning("retrying %s %s: its worker went silent", job.task_name, job.task_kwargs)
        await manager.retry_job(job)
