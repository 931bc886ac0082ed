"""GET /api/runs/{id}/events: the replay's markers, from what is recorded about the run."""

from __future__ import annotations

import time

from fastapi.testclient import TestClient

from config.settings import Settings
from db.models import CommandRecord, EstopRecord, Run, RunEvent
from db.session import session_scope
from tests.backend.conftest import login


def _planner(field: str, run_id: int, t: float, seq: int, strategy: str | None) -> CommandRecord:
    payload = {"type": "planner", "participant": "t1", "t": t, "run_id": run_id, "plan_xy": []}
    if strategy is not None:
        payload["strategy"] = strategy
    return CommandRecord(
        field_id=field,
        participant="t1",
        channel="planner",
        kind="planner",
        run_id=run_id,
        seq=seq,
        t_sent=t,
        t_recv=t,
        payload=payload,
    )


def test_the_timeline_has_the_transitions_switches_check_and_estops_in_order(
    client: TestClient, settings: Settings
) -> None:
    headers = login(client)
    run_id = client.post(
        "/api/runs", headers=headers, json={"scenario_key": "left-turn", "method": "troublemaker"}
    ).json()["id"]
    assert settings.database_url is not None
    now = time.time()
    field = settings.field_id
    with session_scope(settings.database_url) as session:
        run = session.get(Run, run_id)
        assert run is not None
        run.state, run.started_at, run.ended_at = "aborted", now - 10, now
        run.result = {"rationality_check_t_s": now - 4, "trigger_t_s": None}
        (created,) = run.events
        created.at = now - 13  # scheduled before what follows
        for at, a, b, actor, reason in [
            (now - 12, "queued", "armed", "supervisor", "every participant ready"),
            (now - 11, "armed", "queued", "supervisor", "vut went offline"),
            (now - 10.5, "queued", "armed", "supervisor", None),
            (now - 10, "armed", "running", "admin", None),
            (now, "running", "aborted", "estop", "emergency stop by admin"),
        ]:
            session.add(
                RunEvent(run_id=run_id, at=at, from_state=a, to_state=b, actor=actor, reason=reason)
            )
        # The first strategy, the same again, a frame without one, a switch.
        for seq, (dt, strategy) in enumerate(
            [(-9, "yield"), (-8.9, "yield"), (-8, None), (-6, "rush")]
        ):
            session.add(_planner(field, run_id, now + dt, seq, strategy))
        # Another run's planner output and an e-stop before this run are not this run's.
        session.add(_planner(field, run_id + 1000, now - 7, 99, "yield"))
        for key, at in [("before", now - 30), ("during", now - 0.2)]:
            session.add(
                EstopRecord(
                    key=key + str(run_id),
                    field_id=field,
                    actor="admin",
                    role="admin",
                    at=at,
                    participants=["vut", "t1"],
                    acked_at={},
                    sends=1,
                )
            )
    response = client.get(f"/api/runs/{run_id}/events", headers=headers)
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["run_id"] == run_id
    got = [(e["kind"], e["label"], round(e["at"] - now, 1)) for e in body["events"]]
    assert got == [
        ("scheduled", "scheduled", -13.0),
        ("armed", "armed", -12.0),
        ("armed", "armed", -10.5),
        ("start", "start", -10.0),
        ("strategy", "t1: yield", -9.0),
        ("strategy", "t1: rush", -6.0),
        ("rationality_check", "rationality check δ", -4.0),
        ("estop", "e-stop", -0.2),
        ("end", "aborted", 0.0),
    ], got
    end = body["events"][-1]
    assert end["detail"] == "by estop: emergency stop by admin"
    assert client.get("/api/runs/999999/events", headers=headers).status_code == 404
    assert client.get(f"/api/runs/{run_id}/events").status_code == 401
