"""The worker's procrastinate tasks (named; ids only; each opens its own session)."""

from __future__ import annotations

import procrastinate

from backend.queue import RUN_QUEUE
from backend.worker import executor
from troublemaker.settings import get_settings

blueprint = procrastinate.Blueprint()


@blueprint.task(name="run.execute", queue=RUN_QUEUE)
def execute_run(run_id: int) -> None:
    executor.execute(run_id, get_settings())
