"""A run's verdict and comment over the API (real Postgres): only once it has ended, only by an
operator, audited, and in the campaign page's rows; and a baseline run stores no ψ*."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from backend.auth.service import ensure_user
from backend.runs import service as runs
from config.settings import Settings
from db.session import session_scope
from tests.backend.conftest import login
from tests.helpers import running_run

pytestmark = [pytest.mark.database, pytest.mark.broker]


def test_an_operator_judges_an_ended_run_and_it_is_audited(
    client: TestClient, settings: Settings
) -> None:
    assert settings.database_url
    with session_scope(settings.database_url) as session:
        ensure_user(session, username="vera", password="viewer-pw", role="viewer")
        ensure_user(session, username="otto", password="operator-pw", role="operator")
    viewer, operator = login(client, "vera", "viewer-pw"), login(client, "otto", "operator-pw")
    run_id = running_run(settings.database_url, settings.field_id)
    path = f"/api/runs/{run_id}/verdict"
    early = client.put(path, headers=operator, json={"verdict": "pass", "comment": "ok"})
    assert early.status_code == 409 and "once a run has ended" in early.json()["detail"]
    with session_scope(settings.database_url) as session:
        runs.transition(session, run_id, "completed", actor="worker")
    assert client.put(path, headers=viewer, json={"verdict": "pass"}).status_code == 403
    bad = client.put(path, headers=operator, json={"verdict": "maybe"})
    assert bad.status_code == 422
    judged = client.put(
        path, headers=operator, json={"verdict": "fail", "comment": "  t1 started late  "}
    )
    assert judged.status_code == 200, judged.text
    run = client.get(f"/api/runs/{run_id}", headers=viewer).json()
    assert (run["verdict"], run["verdict_comment"], run["verdict_by"]) == (
        "fail", "t1 started late", "otto"
    )  # fmt: skip
    assert run["verdict_at"] is not None
    cleared = client.put(path, headers=operator, json={"verdict": None, "comment": ""}).json()
    assert cleared["verdict"] is None and cleared["verdict_comment"] is None
    assert client.app.state.outbox.flush(5)  # type: ignore[attr-defined]
    audit = [(e["path"], e["status"], e["actor"]) for e in
             client.get("/api/audit", headers=login(client)).json()]  # fmt: skip
    assert (path, 200, "otto") in audit and (path, 409, "otto") in audit


def test_a_baseline_run_does_not_store_the_troublemakers_psi_star(client: TestClient) -> None:
    headers = login(client)

    def schedule(method: str) -> dict[str, float]:
        response = client.post(
            "/api/runs",
            headers=headers,
            json={"scenario_key": "left-turn", "method": method, "params": {"target_pet_s": 2.0}},
        )
        assert response.status_code == 201, response.text
        return response.json()["params"]

    baseline, troublemaker = schedule("baseline"), schedule("troublemaker")
    assert "target_pet_s" not in baseline and baseline["target_speed_mps"] == 3.0
    assert troublemaker["target_pet_s"] == 2.0
    scenario = next(
        s for s in client.get("/api/scenarios", headers=headers).json() if s["key"] == "left-turn"
    )
    psi = next(p for p in scenario["parameters"] if p["name"] == "target_pet_s")
    assert psi["methods"] == ["troublemaker"]
