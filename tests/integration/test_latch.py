"""The e-stop's latch and the go/no-go after it, on the whole stack (issue 13, items 3 and 11):
an e-stop is confirmed by every participant; the API killed with SIGKILL and restarted by `up`
comes back latched, orders no reset and arms nothing; after an instructor's reset the field
holds until an instructor confirms the re-arm."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import httpx
import psycopg
import pytest

from tests.integration.test_faults import _child
from tests.stack import Stack, running_stack

pytestmark = [pytest.mark.database, pytest.mark.broker, pytest.mark.slow]


def _modes(stack: Stack) -> dict[str, str | None]:
    return {p["id"]: p["mode"] for p in stack.get("/api/field")["participants"]}


def _api_up(stack: Stack) -> bool:
    try:
        return httpx.get(stack.url + "/api/health", timeout=1).status_code == 200
    except httpx.HTTPError:
        return False


def test_the_latch_survives_a_killed_api_and_re_arming_needs_a_go(
    database_url: str, mqtt_url: str, field_id: str, tmp_path: Path
) -> None:
    with running_stack(
        database_url=database_url, mqtt_url=mqtt_url, field_id=field_id, workdir=tmp_path
    ) as stack:
        run_id = stack.start_when_armed()
        stack.wait_for("the run to start", lambda: stack.get("/api/field")["state"] == "running")
        waiting = stack.schedule()  # would arm at once if the latch were forgotten
        estop = stack.post("/api/field/estop")
        assert set(p["id"] for p in estop["participants"]) >= {"vut", "t1"}
        confirmed = stack.wait_for(
            "every participant's acknowledgement",
            lambda: (e := stack.get("/api/field")["estop"])["confirmed"] and e,
            timeout_s=5,
        )
        assert confirmed["alarm"] is None
        assert confirmed["confirmed_at"] - confirmed["at"] < 0.2
        assert stack.wait_run_end(run_id)["state"] == "aborted"
        stack.wait_for(
            "every participant e-stopped",
            lambda: set(_modes(stack).values()) == {"estopped"},
        )
        # The worker was told too: it stopped planning (not merely its targets ignoring it).
        time.sleep(1.5)
        with psycopg.connect(database_url) as conn:
            late = conn.execute(
                "select count(*) from commands where field_id = %s and kind = 'trajectory'"
                " and t_recv > %s",
                (field_id, confirmed["at"] + 0.5),
            ).fetchone()
        assert late is not None and late[0] == 0, f"{late[0]} trajectories after the e-stop"

        api = _child(stack, "api")
        os.kill(api.pid, signal.SIGKILL)
        stack.wait_for("the API to go", lambda: not api.is_running() or api.status() == "zombie")
        stack.wait_for("`up` to restart the API", lambda: _api_up(stack), timeout_s=60)
        field = stack.get("/api/field")
        assert field["estop_latched"] is True
        # For several supervisor ticks: no reset is ordered, nothing arms.
        deadline = time.monotonic() + 4.0
        while time.monotonic() < deadline:
            field = stack.get("/api/field")
            assert field["state"] == "estopped", field
            assert set(_modes(stack).values()) == {"estopped"}, _modes(stack)
            assert stack.get(f"/api/runs/{waiting}")["state"] == "queued"
            time.sleep(0.3)

        # The instructor resets: everyone is brought back, but nothing arms without the go.
        field = stack.post("/api/field/reset")
        assert field["estop_latched"] is False and field["hold_reason"]
        stack.wait_for(
            "everyone back at the start poses, on hold",
            lambda: (
                stack.get("/api/field")["state"] == "hold"
                and set(_modes(stack).values()) <= {"ready", "idle"}
            ),
            timeout_s=60,
        )
        time.sleep(2.0)
        assert stack.get(f"/api/runs/{waiting}")["state"] == "queued"
        stack.post("/api/field/confirm")
        stack.wait_armed(waiting, timeout_s=20)

        audit = [(e["method"], e["path"], e["actor"]) for e in stack.get("/api/audit")]
        assert ("POST", "/api/field/reset", "admin") in audit
        assert ("POST", "/api/field/confirm", "admin") in audit
