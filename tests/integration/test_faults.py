"""Faults survived on the whole stack: each one a test (issue: safety, reliability, security)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import psutil
import pytest

from tests.stack import Stack, running_stack

pytestmark = [pytest.mark.database, pytest.mark.broker, pytest.mark.slow]


def _child(stack: Stack, command: str) -> psutil.Process:
    for child in psutil.Process(stack.process.pid).children(recursive=True):
        if command in child.cmdline():
            return child
    raise AssertionError(f"no {command} process under `troublemaker up`")


def _start_run(stack: Stack) -> int:
    run = stack.post("/api/runs", {"scenario_key": "left-turn", "method": "baseline", "params": {}})
    stack.wait_for(
        "the run to arm", lambda: stack.get(f"/api/runs/{run['id']}")["state"] == "armed"
    )
    stack.post(f"/api/runs/{run['id']}/start")
    return int(run["id"])


def test_worker_killed_mid_run(
    database_url: str, mqtt_url: str, field_id: str, tmp_path: Path
) -> None:
    with running_stack(
        database_url=database_url, mqtt_url=mqtt_url, field_id=field_id, workdir=tmp_path
    ) as stack:
        run_id = _start_run(stack)
        stack.wait_for(
            "the worker to drive",
            lambda: (
                stack.get("/api/field")["state"] == "running"
                and any(p["mode"] == "running" for p in stack.get("/api/field")["participants"])
            ),
        )
        time.sleep(2.0)
        worker = _child(stack, "worker")
        os.kill(worker.pid, signal.SIGKILL)
        killed_at = time.time()

        watchdog_seen = False

        def aborted() -> dict | None:
            nonlocal watchdog_seen
            target = next(p for p in stack.get("/api/field")["participants"] if p["id"] == "t1")
            watchdog_seen |= target["watchdog"] == "tripped"
            run = stack.get(f"/api/runs/{run_id}")
            return run if run["state"] == "aborted" else None

        run = stack.wait_for("the run to be aborted", aborted, timeout_s=15)
        assert "no solver worker output" in run["abort_reason"]
        assert run["ended_at"] - killed_at < 6.0
        # Before the cloud noticed, the target had stopped by its own watchdog.
        assert watchdog_seen

        # `up` restarts the worker, the queue is not stuck: the next run completes.
        second = _start_run(stack)
        done = stack.wait_for(
            "the next run to end",
            lambda: (
                (r := stack.get(f"/api/runs/{second}"))["state"] in ("completed", "aborted") and r
            ),
            timeout_s=90,
        )
        assert done["state"] == "completed", done["abort_reason"]
        assert "restarting it" in stack.log.read_text()
