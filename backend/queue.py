"""The job queue (procrastinate on the same Postgres): the API defers, solver workers claim."""

from __future__ import annotations

import procrastinate

from db.session import libpq_url

RUN_QUEUE = "runs"
EXECUTE_RUN = "tm:run.execute"


def make_queue(database_url: str) -> procrastinate.App:
    return procrastinate.App(
        connector=procrastinate.PsycopgConnector(conninfo=libpq_url(database_url))
    )
