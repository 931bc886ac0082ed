"""The job queue (procrastinate on the same Postgres): the API defers, solver workers claim."""

from __future__ import annotations

import procrastinate

from db.session import libpq_url

RUN_QUEUE = "runs"
EXECUTE_RUN = "tm:run.execute"
LOCKSTEP_QUEUE = "lockstep"
"""Simulated draws of lockstep campaigns (backend/campaigns/lockstep.py)."""
RUN_DRAW = "tm:campaign.run"
LOCKSTEP_PRIORITY = -10
"""Below a real-time run's 0: a worker that listens to both takes a field run first."""
HEARTBEAT_S = 2.0
"""How often a worker says it is alive (procrastinate's worker heartbeat)."""
STALLED_S = 10.0
"""A worker silent this long is dead: its lockstep jobs are retried by another."""


def make_queue(database_url: str) -> procrastinate.App:
    return procrastinate.App(
        connector=procrastinate.PsycopgConnector(conninfo=libpq_url(database_url))
    )
