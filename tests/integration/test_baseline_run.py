"""One baseline run end to end over the real broker and database, through every process."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import psycopg
import pytest

from db.session import libpq_url
from tests.stack import running_stack

pytestmark = [pytest.mark.database, pytest.mark.broker, pytest.mark.slow]


def _telemetry(database_url: str, field_id: str, t0: float, t1: float) -> dict[str, np.ndarray]:
    with psycopg.connect(libpq_url(database_url)) as conn:
        rows = conn.execute(
            "select participant, t_sent from telemetry where field_id = %s and t_sent between %s"
            " and %s order by participant, t_sent",
            (field_id, t0, t1),
        ).fetchall()
    out: dict[str, list[float]] = {}
    for participant, t in rows:
        out.setdefault(participant, []).append(t)
    return {k: np.array(v) for k, v in out.items()}


def test_baseline_run_completes_and_is_recorded(
    database_url: str, mqtt_url: str, field_id: str, tmp_path: Path
) -> None:
    with running_stack(
        database_url=database_url, mqtt_url=mqtt_url, field_id=field_id, workdir=tmp_path
    ) as stack:
        run = stack.post(
            "/api/runs", {"scenario_key": "left-turn", "method": "baseline", "params": {}}
        )
        assert run["state"] == "queued"
        stack.wait_for(
            "the run to arm", lambda: stack.get(f"/api/runs/{run['id']}")["state"] == "armed"
        )
        field = stack.get("/api/field")
        assert field["state"] == "armed"
        assert {p["id"] for p in field["participants"]} >= {"vut", "t1"}
        # Link health as the operator sees it (the rate is measured over the last 2 s).
        stack.wait_for(
            "20 Hz links",
            lambda: all(
                p["rate_hz"] > 15
                for p in stack.get("/api/field")["participants"]
                if p["id"] in ("vut", "t1")
            ),
            timeout_s=10,
        )

        started = stack.post(f"/api/runs/{run['id']}/start")
        assert started["state"] == "running"
        done = stack.wait_run_end(run["id"])
        assert done["state"] == "completed", (done["abort_reason"], stack.tail())
        result = done["result"]
        assert result["min_pet_s"] is not None, (result, stack.tail())
        assert result["trigger_t_s"] is not None  # the baseline trigger fired
        assert [e["to_state"] for e in done["events"]] == [
            "queued",
            "armed",
            "running",
            "completed",
        ]
        assert {m["name"] for m in done["metrics"]} >= {"min_pet_s"}

        # The field is reset to the start poses afterwards.
        stack.wait_for(
            "the reset",
            lambda: (
                stack.get("/api/field")["state"] == "idle"
                and all(p["ready"] for p in stack.get("/api/field")["participants"])
            ),
        )

        telemetry = stack.get(f"/api/runs/{run['id']}/telemetry")
        assert set(telemetry["participants"]) >= {"vut", "t1"}

    # Persisted telemetry over the run: >= 19 samples/s per participant, no gap > 100 ms.
    samples = _telemetry(database_url, field_id, done["started_at"], done["ended_at"])
    duration = done["ended_at"] - done["started_at"]
    assert duration > 3.0
    for participant in ("vut", "t1"):
        t = samples[participant]
        assert len(t) / duration >= 19.0, (participant, len(t), duration)
        assert np.max(np.diff(t)) <= 0.100, (participant, float(np.max(np.diff(t))))


def test_out_of_the_box_stack_uses_an_authenticated_broker(
    database_url: str, field_id: str, tmp_path: Path
) -> None:
    """What `make run` starts: the embedded broker with accounts and the ACL; a run completes."""
    import re

    from mqtt_bridge.client import LinkError, MqttLink

    with running_stack(
        database_url=database_url, mqtt_url=None, field_id=field_id, workdir=tmp_path
    ) as stack:
        url = re.search(r"embedded MQTT broker on (mqtt://\S+)", stack.log.read_text())
        assert url, stack.tail()
        with pytest.raises(LinkError):
            MqttLink(url.group(1), client_id="anonymous-intruder").connect(timeout_s=2)
        credentials = list((tmp_path / "data" / "mqtt").glob("credentials-*.json"))
        assert credentials and oct(credentials[0].stat().st_mode & 0o777) == "0o600"
        done = stack.wait_run_end(stack.start_when_armed())
        assert done["state"] == "completed", (done["abort_reason"], stack.tail())
