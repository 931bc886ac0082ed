import pytest
from fastapi.testclient import TestClient

from backend.auth.service import ensure_user
from config.settings import Settings
from db.session import session_scope
from tests.backend.conftest import login

pytestmark = [pytest.mark.database, pytest.mark.broker]


def _schedule(client: TestClient, headers: dict[str, str], **params: float):  # type: ignore[no-untyped-def]
    return client.post(
        "/api/runs",
        headers=headers,
        json={"scenario_key": "left-turn", "method": "baseline", "params": params},
    )


def test_login_and_token(client: TestClient) -> None:
    assert (
        client.post("/api/auth/login", json={"username": "admin", "password": "nope"}).status_code
        == 401
    )
    headers = login(client)
    assert client.get("/api/auth/me", headers=headers).json() == {
        "username": "admin",
        "role": "admin",
    }


def test_no_anonymous_access(client: TestClient) -> None:
    assert client.get("/api/scenarios").status_code == 401
    assert _schedule(client, {}).status_code == 401
    assert client.post("/api/field/estop").status_code == 401
    bad = {"Authorization": "Bearer not-a-token"}
    assert client.get("/api/scenarios", headers=bad).status_code == 401


def test_roles_guard_writes(client: TestClient, settings: Settings) -> None:
    assert settings.database_url
    with session_scope(settings.database_url) as session:
        ensure_user(session, username="vera", password="viewer-pw", role="viewer")
        ensure_user(session, username="otto", password="operator-pw", role="operator")
    viewer = login(client, "vera", "viewer-pw")
    operator = login(client, "otto", "operator-pw")
    assert client.get("/api/scenarios", headers=viewer).status_code == 200
    denied = _schedule(client, viewer)
    assert denied.status_code == 403 and "operator" in denied.json()["detail"]
    run = _schedule(client, operator)
    assert run.status_code == 201
    # Starting needs an instructor, even before the state check.
    assert client.post(f"/api/runs/{run.json()['id']}/start", headers=operator).status_code == 403


def test_scenarios_and_map(client: TestClient) -> None:
    headers = login(client)
    scenarios = client.get("/api/scenarios", headers=headers).json()
    assert [s["key"] for s in scenarios] == ["left-turn"]
    assert "baseline" in scenarios[0]["methods"]
    m = client.get("/api/scenarios/left-turn/map", headers=headers).json()
    assert set(m["routes"]) == {"vut", "t1"}
    assert m["vehicles"]["vut"]["length_m"] == 4.76
    assert client.get("/api/scenarios/nope/map", headers=headers).status_code == 404


def test_schedule_validates_and_queues(client: TestClient) -> None:
    headers = login(client)
    bad = _schedule(client, headers, target_speed_mps=100.0)
    assert bad.status_code == 422
    assert "target_speed_mps" in bad.json()["detail"]
    unknown = client.post(
        "/api/runs",
        headers=headers,
        json={"scenario_key": "left-turn", "method": "magic", "params": {}},
    )
    assert unknown.status_code == 422 and "baseline" in unknown.json()["detail"]

    first = _schedule(client, headers).json()
    second = _schedule(client, headers, vut_cruise_speed_mps=6.0).json()
    assert first["state"] == "queued" and second["queue_position"] > first["queue_position"]
    queue = client.get("/api/queue", headers=headers).json()
    assert [r["id"] for r in queue] == [first["id"], second["id"]]

    # Not armed (no field is connected): start is refused with the reason.
    refused = client.post(f"/api/runs/{first['id']}/start", headers=headers)
    assert refused.status_code == 409 and "armed" in refused.json()["detail"]

    cancelled = client.post(f"/api/runs/{first['id']}/cancel", headers=headers).json()
    assert cancelled["state"] == "cancelled" and cancelled["ended_at"] is not None
    detail = client.get(f"/api/runs/{first['id']}", headers=headers).json()
    assert [e["to_state"] for e in detail["events"]] == ["queued", "cancelled"]
    assert detail["events"][1]["actor"] == "admin"
    again = client.post(f"/api/runs/{first['id']}/cancel", headers=headers)
    assert again.status_code == 409


def test_field_reports_why_it_cannot_arm(client: TestClient) -> None:
    import time

    headers = login(client)
    _schedule(client, headers)
    deadline = time.monotonic() + 5
    field = client.get("/api/field", headers=headers).json()
    while "cannot arm" not in (field["reason"] or "") and time.monotonic() < deadline:
        time.sleep(0.1)
        field = client.get("/api/field", headers=headers).json()
    assert field["state"] == "idle"
    assert "no state received" in field["reason"]


def test_estop_latches_until_an_instructor_resets(client: TestClient) -> None:
    headers = login(client)
    estop = client.post("/api/field/estop", headers=headers).json()
    assert estop["actor"] == "admin" and estop["active"] is True
    assert client.get("/api/field", headers=headers).json()["estop_latched"] is True
    assert client.post("/api/field/reset", headers=headers).json()["estop_latched"] is False


def test_unknown_api_route_is_404_not_the_app(client: TestClient) -> None:
    assert client.get("/api/nothing-here").status_code == 404


def test_audit_log_records_every_command(client: TestClient) -> None:
    headers = login(client)
    refused = client.post("/api/auth/login", json={"username": "admin", "password": "wrong"})
    assert refused.status_code == 401
    _schedule(client, headers)
    client.post("/api/field/estop")  # refused: no token; still audited
    assert client.app.state.outbox.flush(5)  # type: ignore[attr-defined]  # rows follow replies
    entries = client.get("/api/audit", headers=headers).json()
    paths = [(e["method"], e["path"], e["status"], e["actor"]) for e in entries]
    assert ("POST", "/api/runs", 201, "admin") in paths
    assert ("POST", "/api/field/estop", 401, None) in paths
    # A login names the account it logged into; a refused one names none (it could be anything).
    assert ("POST", "/api/auth/login", 200, "admin") in paths
    assert ("POST", "/api/auth/login", 401, "(failed login)") in paths


def test_runs_filter_and_queue_reorder(client: TestClient) -> None:
    headers = login(client)
    ids = [_schedule(client, headers).json()["id"] for _ in range(3)]
    client.post(f"/api/runs/{ids[0]}/cancel", headers=headers)
    cancelled = client.get("/api/runs?state=cancelled", headers=headers).json()
    assert [r["id"] for r in cancelled] == [ids[0]]
    assert client.get("/api/runs?state=bogus", headers=headers).status_code == 422

    reordered = client.post("/api/queue/order", headers=headers, json={"run_ids": [ids[2], ids[1]]})
    assert reordered.status_code == 200
    assert [r["id"] for r in client.get("/api/queue", headers=headers).json()] == [ids[2], ids[1]]
    stale = client.post("/api/queue/order", headers=headers, json={"run_ids": [ids[1]]})
    assert stale.status_code == 409 and "queue has changed" in stale.json()["detail"]


def test_telemetry_downloads(client: TestClient) -> None:
    headers = login(client)
    run_id = _schedule(client, headers).json()["id"]
    csv = client.get(f"/api/runs/{run_id}/telemetry.csv", headers=headers)
    assert csv.status_code == 200 and csv.text.startswith('"participant","seq","t_sent"')
    parquet = client.get(f"/api/runs/{run_id}/telemetry.parquet", headers=headers)
    assert parquet.status_code == 200 and parquet.content[:4] == b"PAR1"
    assert client.get(f"/api/runs/{run_id}/telemetry.xlsx", headers=headers).status_code == 422


def test_openapi_schema_in_the_frontend_is_current() -> None:
    from pathlib import Path

    from backend.openapi import schema_json

    committed = Path(__file__).parents[2] / "frontend" / "openapi.json"
    assert committed.read_text() == schema_json(), "run `troublemaker openapi` and commit it"


def test_the_schema_publishes_the_live_frames_and_the_run_states() -> None:
    from backend.openapi import schema

    components = schema()["components"]["schemas"]
    frames = {"StateFrame", "PlannerFrame", "RunFrame", "QueueFrame", "FieldFrame", "BatchFrame"}
    assert frames <= set(components)
    mapping = components["LiveMessage"]["discriminator"]["mapping"]
    assert {ref.rsplit("/", 1)[1] for ref in mapping.values()} == frames
    assert components["RunFrame"]["properties"]["run"] == {"$ref": "#/components/schemas/RunOut"}
    assert components["RunOut"]["properties"]["state"] == {"$ref": "#/components/schemas/RunState"}
    assert components["RunState"]["enum"] == [
        "queued",
        "armed",
        "running",
        "completed",
        "aborted",
        "cancelled",
    ]


def test_recording_needs_an_ended_run_and_dashboards_say_what_runs(client: TestClient) -> None:
    headers = login(client)
    run_id = _schedule(client, headers).json()["id"]
    refused = client.get(f"/api/runs/{run_id}/recording.rrd", headers=headers)
    assert refused.status_code == 409 and "once it has ended" in refused.json()["detail"]
    assert client.get("/api/dashboards", headers=headers).json() == {
        "viser_url": None,
        "rerun_url": None,
    }
