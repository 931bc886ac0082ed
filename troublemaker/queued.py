"""A lockstep campaign on the job queue from the command line: store it, start N local
workers for it (or hand it to the workers already running), wait for its draws, and return
its campaign file, the one ``engine.runner.run_campaign`` writes for the same spec."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from backend.campaigns import lockstep
from backend.queue import LOCKSTEP_QUEUE
from db import migrate
from db.session import session_scope
from engine.campaign_file import CampaignFile
from engine.runner import CampaignSpec

POLL_S = 0.5
STOP_WAIT_S = 15.0


class QueuedCampaignError(RuntimeError):
    """The campaign cannot go on from here (e.g. every worker this command started died)."""


def start_workers(n: int, *, database_url: str, log_dir: Path) -> list[subprocess.Popen[bytes]]:
    """``n`` ``troublemaker worker`` processes on the lockstep queue only (a real-time run is
    for the command centre's own workers), each logging to ``log_dir/worker-<i>.log``."""
    log_dir.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "DATABASE_URL": database_url}
    procs = []
    for i in range(n):
        with (log_dir / f"worker-{i + 1}.log").open("ab") as log:
            procs.append(
                subprocess.Popen(
                    [sys.executable, "-m", "troublemaker.cli", "worker", "--queue", LOCKSTEP_QUEUE],
                    env=env,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                )
            )
    return procs


def stop_workers(procs: list[subprocess.Popen[bytes]]) -> None:
    """SIGTERM (procrastinate finishes the job in hand), then SIGKILL after ``STOP_WAIT_S``."""
    for proc in procs:
        if proc.poll() is None:
            proc.terminate()
    deadline = time.monotonic() + STOP_WAIT_S
    for proc in procs:
        try:
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def wait_for(
    database_url: str,
    campaign_id: int,
    *,
    progress: Callable[[lockstep.Progress], None] | None = None,
    workers: list[subprocess.Popen[bytes]] | None = None,
    timeout_s: float | None = None,
) -> lockstep.Progress:
    """Poll the campaign until it is over (finished, or cancelled with nothing in flight).
    QueuedCampaignError when every one of ``workers`` has exited first, TimeoutError after
    ``timeout_s``."""
    started = time.monotonic()
    while True:
        with session_scope(database_url) as session:
            now = lockstep.progress(session, lockstep.get(session, campaign_id))
        if progress is not None:
            progress(now)
        if now.over:
            return now
        if workers and all(w.poll() is not None for w in workers):
            codes = [w.returncode for w in workers]
            raise QueuedCampaignError(
                f"campaign {campaign_id}: every worker exited (codes {codes}) with "
                f"{now.total - now.done} draws to go; see their logs"
            )
        if timeout_s is not None and time.monotonic() - started > timeout_s:
            raise TimeoutError(f"campaign {campaign_id}: not over after {timeout_s:.0f} s")
        time.sleep(POLL_S)


def create(database_url: str, spec: CampaignSpec, *, actor: str) -> int:
    """The campaign stored (schema brought up to date first) and its first round queued."""
    migrate.upgrade(database_url)
    with session_scope(database_url) as session:
        return lockstep.create(session, spec=spec, actor=actor).id


def file_of(database_url: str, campaign_id: int) -> CampaignFile:
    with session_scope(database_url) as session:
        return lockstep.file_of(session, campaign_id)


def run_queued(
    spec: CampaignSpec,
    *,
    database_url: str,
    workers: int,
    log_dir: Path,
    actor: str = "cli",
    progress: Callable[[lockstep.Progress], None] | None = None,
) -> tuple[int, CampaignFile]:
    """The campaign on the queue with ``workers`` local workers started for it (0: the
    workers already running take it); its id and file once it is over."""
    campaign_id = create(database_url, spec, actor=actor)
    procs = start_workers(workers, database_url=database_url, log_dir=log_dir)
    try:
        wait_for(database_url, campaign_id, progress=progress, workers=procs or None)
    finally:
        stop_workers(procs)
    return campaign_id, file_of(database_url, campaign_id)
