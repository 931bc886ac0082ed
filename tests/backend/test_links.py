from __future__ import annotations

import time

from fastapi.testclient import TestClient

from backend.runs.links import summarise
from config.settings import Settings
from db.models import LinkStat, Run
from db.session import session_scope
from tests.backend.conftest import login


def _snapshot(
    t: float, participant: str = "vut", field_id: str = "field1", **counts: float
) -> LinkStat:
    figures: dict[str, float | None] = {
        "rate_hz": 20.0,
        "latency_ms_p50": 5.0,
        "latency_ms_p99": 9.0,
        "states": 0,
        "lost": 0,
        "duplicates": 0,
        "restarts": 0,
        "commands": 0,
        "unacked": 0,
        "rtt_ms_p50": None,
        "rtt_ms_max": None,
    }
    figures.update(counts)
    return LinkStat(field_id=field_id, participant=participant, t=t, **figures)


def test_counts_are_what_the_run_added_even_across_a_bridge_restart() -> None:
    snapshots = [
        _snapshot(1.0, states=100, lost=3, latency_ms_p99=9.0),
        _snapshot(2.0, states=120, lost=4, latency_ms_p99=40.0, rtt_ms_p50=30.0, rtt_ms_max=35.0),
        # The bridge restarted: its counters began again.
        _snapshot(3.0, states=15, lost=1, latency_ms_p50=7.0, rate_hz=15.0, unacked=1),
    ]
    link = summarise("vut", snapshots)
    assert link.snapshots == 3 and link.rate_hz == 15.0 and link.unacked == 1
    assert link.states == 20 + 15 and link.lost == 1 + 1
    assert link.latency_ms_p50 == 5.0 and link.latency_ms_p99 == 40.0
    assert link.rtt_ms_p50 == 30.0 and link.rtt_ms_max == 35.0


def test_a_runs_links_are_read_from_its_time_on_its_field(
    client: TestClient, settings: Settings
) -> None:
    headers = login(client)
    run_id = client.post(
        "/api/runs", headers=headers, json={"scenario_key": "left-turn", "method": "baseline"}
    ).json()["id"]
    assert client.get(f"/api/runs/{run_id}/links", headers=headers).json() == {
        "run_id": run_id,
        "links": [],
    }
    assert settings.database_url is not None
    now = time.time()
    with session_scope(settings.database_url) as session:
        run = session.get(Run, run_id)
        assert run is not None
        run.started_at, run.ended_at = now - 10, now
        field = settings.field_id
        # Before the run, in it (twice, and another participant), on another field.
        session.add(_snapshot(now - 20, "vut", field, states=1))
        session.add(_snapshot(now - 5, "vut", field, states=10))
        session.add(_snapshot(now - 1, "vut", field, states=30))
        session.add(_snapshot(now - 5, "t1", field, states=4))
        session.add(_snapshot(now - 5, "other", "elsewhere", states=4))
    links = client.get(f"/api/runs/{run_id}/links", headers=headers).json()["links"]
    assert [(link["participant"], link["snapshots"], link["states"]) for link in links] == [
        ("t1", 1, 0),
        ("vut", 2, 20),
    ]
    assert client.get("/api/runs/999999/links", headers=headers).status_code == 404
    assert client.get(f"/api/runs/{run_id}/links").status_code == 401
