"""Small helpers that tests of several packages share."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

from backend.runs import service as runs
from backend.scenarios.service import sync_catalog
from db.session import session_scope

T = TypeVar("T")


def wait_for(what: str, check: Callable[[], T | None], timeout_s: float = 10.0) -> T:
    """``check()`` once it is truthy, polled every 20 ms; AssertionError naming ``what`` after
    ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if value := check():
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def running_run(database_url: str, field_id: str = "f1") -> int:
    """A baseline left-turn run of ``field_id``, taken through armed to running; its id."""
    with session_scope(database_url) as session:
        sync_catalog(session)
        run = runs.create_run(
            session,
            field_id=field_id,
            scenario_key="left-turn",
            method="baseline",
            params={},
            actor="o1",
        )
        runs.transition(session, run.id, "armed", actor="supervisor")
        runs.transition(session, run.id, "running", actor="i1")
        return run.id
