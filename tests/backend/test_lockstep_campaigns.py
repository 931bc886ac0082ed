"""Lockstep campaigns on the job queue (backend/campaigns/lockstep.py): the rounds, exactly-once
recording, pause, resume and cancel on a real Postgres, and real ``troublemaker worker``
processes (one killed with SIGKILL mid-run) giving the in-process runner's file."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

import psycopg
import pytest

from backend.campaigns import lockstep
from backend.errors import Conflict
from backend.queue import RUN_DRAW
from benchmarks.campaign import per_run_results
from db.models import CampaignDraw
from db.session import session_scope
from engine.runner import CampaignSpec, DrawResult, run_campaign
from troublemaker import queued

pytestmark = pytest.mark.database

SPEC = CampaignSpec(method="troublemaker", sampling="proposal", runs=4, seed=5, round_size=2)


def _jobs(url: str) -> list[tuple[int, str]]:
    """(draw index, status) of every lockstep job, in the order deferred."""
    with psycopg.connect(url) as conn:
        rows = conn.execute(
            "select args, status from procrastinate_jobs where task_name = %s order by id",
            (RUN_DRAW,),
        ).fetchall()
    return [(int(args["index"]), str(status)) for args, status in rows]


def _statuses(url: str, campaign_id: int) -> list[str]:
    with session_scope(url) as session:
        return [d.status for d in lockstep._draws(session, campaign_id)]


def _done(index: int, observation: tuple[float, float] | None = None) -> DrawResult:
    """A draw's result without its runs: enough for the round and recording logic."""
    return DrawResult(index=index, attempts=[], observation=observation)


def test_rounds_open_one_after_another_and_a_result_counts_once(database_url: str) -> None:
    with session_scope(database_url) as session:
        campaign_id = lockstep.create(session, spec=SPEC, actor="test").id
    assert _jobs(database_url) == [(0, "todo"), (1, "todo")]  # round 0 only
    assert _statuses(database_url, campaign_id) == ["queued", "queued", "waiting", "waiting"]
    with session_scope(database_url) as session:
        assert lockstep.record(session, campaign_id=campaign_id, result=_done(0, (1.5, 1.9)))
    with session_scope(database_url) as session:
        assert not lockstep.record(session, campaign_id=campaign_id, result=_done(0, (9.0, 9.0)))
    assert [i for i, _ in _jobs(database_url)] == [0, 1]  # round 1 waits for draw 1
    with session_scope(database_url) as session:
        assert lockstep.record(session, campaign_id=campaign_id, result=_done(1, None))
        campaign = lockstep.get(session, campaign_id)
        assert campaign.round == 1
        # Round 1 is commanded with what round 0 taught: the first result only (once).
        assert campaign.calibration_state == {"commands_s": [1.5], "realised_s": [1.9]}
        commands = [d.psi_command_s for d in lockstep._draws(session, campaign_id, round=1)]
    assert [i for i, _ in _jobs(database_url)] == [0, 1, 2, 3]
    assert all(c is not None for c in commands)
    with session_scope(database_url) as session:
        for index in (2, 3):
            lockstep.record(session, campaign_id=campaign_id, result=_done(index))
        progress = lockstep.progress(session, lockstep.get(session, campaign_id))
    assert progress.status == "finished" and progress.done == 4 and progress.over


def test_pause_parks_draws_resume_queues_them_again_cancel_stops(database_url: str) -> None:
    with session_scope(database_url) as session:
        campaign_id = lockstep.create(session, spec=SPEC, actor="test").id
        lockstep.pause(session, campaign_id)
    with session_scope(database_url) as session:  # a job taken while paused runs nothing
        assert lockstep.claim(session, campaign_id=campaign_id, index=0, worker="w") is None
    with session_scope(database_url) as session:
        claim = lockstep.claim(session, campaign_id=campaign_id, index=1, worker="w")
    assert claim is None
    assert _statuses(database_url, campaign_id)[:2] == ["parked", "parked"]
    with session_scope(database_url) as session, pytest.raises(Conflict):
        lockstep.pause(session, campaign_id)
    with session_scope(database_url) as session:
        lockstep.resume(session, campaign_id)
    assert [i for i, _ in _jobs(database_url)] == [0, 1, 0, 1]  # deferred again
    with session_scope(database_url) as session:
        claim = lockstep.claim(session, campaign_id=campaign_id, index=0, worker="w")
    assert claim is not None and claim.index == 0
    with session_scope(database_url) as session:
        lockstep.cancel(session, campaign_id)
    # The run in flight finishes and counts; every draw not begun is cancelled.
    assert _statuses(database_url, campaign_id) == ["running", *["cancelled"] * 3]
    with session_scope(database_url) as session:
        assert lockstep.claim(session, campaign_id=campaign_id, index=1, worker="w") is None
        assert not lockstep.progress(session, lockstep.get(session, campaign_id)).over
    with session_scope(database_url) as session:
        assert lockstep.record(session, campaign_id=campaign_id, result=_done(0))
    with session_scope(database_url) as session:
        progress = lockstep.progress(session, lockstep.get(session, campaign_id))
        assert progress.over and progress.done == 1 and progress.status == "cancelled"
        with pytest.raises(Conflict):
            lockstep.resume(session, campaign_id)


@pytest.mark.slow
def test_one_and_two_workers_give_the_in_process_runs(database_url: str, tmp_path: Path) -> None:
    """The same spec in this process, on one worker and on two: the same runs, to the bit
    (but for the planner's wall-clock timings)."""
    alone = run_campaign(SPEC).to_json()
    commands = [r["psi_command_s"] for r in alone["runs"]]
    assert commands[2] != commands[2 - 2] or commands[3] != commands[1]  # round 1 calibrated
    files = {}
    for n in (1, 2):
        _, file = queued.run_queued(
            SPEC, database_url=database_url, workers=n, log_dir=tmp_path / f"w{n}"
        )
        files[n] = file.to_json()
    for n, file in files.items():
        assert per_run_results(file) == per_run_results(alone), f"{n} workers"
        assert file["summary"] == alone["summary"], f"{n} workers"
        assert file["campaign_id"] == alone["campaign_id"]


@pytest.mark.slow
def test_a_worker_killed_mid_run_leaves_its_draw_to_another(
    database_url: str, tmp_path: Path
) -> None:
    """SIGKILL one of two workers while it runs a draw: the other retries it once the killed
    one's heartbeat is stale, and every draw is recorded exactly once."""
    spec = CampaignSpec(method="baseline", sampling="proposal", runs=4, seed=7, round_size=4)
    campaign_id = queued.create(database_url, spec, actor="test")
    workers = queued.start_workers(2, database_url=database_url, log_dir=tmp_path)
    try:
        victim = None
        deadline = time.monotonic() + 240
        while victim is None and time.monotonic() < deadline:
            with session_scope(database_url) as session:
                running = [
                    d.worker
                    for d in lockstep._draws(session, campaign_id)
                    if d.status == "running" and d.worker
                ]
            pids = {int(w.rsplit(":", 1)[1]) for w in running}
            victim = next((w for w in workers if w.pid in pids), None)
            time.sleep(0.2)
        assert victim is not None, "no worker took a draw"
        os.kill(victim.pid, signal.SIGKILL)
        victim.wait()
        survivors = [w for w in workers if w is not victim]
        progress = queued.wait_for(database_url, campaign_id, workers=survivors, timeout_s=400)
    finally:
        queued.stop_workers(workers)
    assert progress.status == "finished" and progress.done == 4
    assert progress.retried >= 1, "the killed worker's draw was not run again"
    with session_scope(database_url) as session:
        draws = lockstep._draws(session, campaign_id)
        assert all(isinstance(d, CampaignDraw) and d.status == "done" for d in draws)
    file = queued.file_of(database_url, campaign_id).to_json()
    assert sorted(r["draw"] for r in file["runs"]) == [1, 2, 3, 4]  # each once
    assert all(status == "succeeded" for _, status in _jobs(database_url)), _jobs(database_url)


@pytest.mark.broker
def test_a_simulated_campaign_over_the_api(client: Any, settings: Any) -> None:
    """Created from the API (``where: simulation``), its progress and summary follow its draws
    as they are recorded; only an operator pauses, resumes and cancels it."""
    from backend.auth.service import ensure_user
    from engine.runner import run_draw
    from tests.backend.conftest import login

    headers = login(client)
    body = {
        "scenario_key": "left-turn",
        "method": "baseline",
        "sampling": "proposal",
        "where": "simulation",
        "runs": 3,
        "round_size": 2,
        "vut": "cautious",
    }
    refused = client.post("/api/campaigns", headers=headers, json={**body, "vut": "x.py:Evil"})
    assert refused.status_code == 422 and "vut" in refused.text
    on_field = {**body, "where": "field"}
    assert client.post("/api/campaigns", headers=headers, json=on_field).status_code == 422
    created = client.post("/api/campaigns", headers=headers, json=body)
    assert created.status_code == 201, created.text
    campaign = created.json()
    assert campaign["kind"] == "lockstep" and campaign["runs"] == []
    sim = campaign["simulation"]
    assert (sim["status"], sim["total"], sim["queued"], sim["round"], sim["rounds"]) == (
        "running",
        3,
        3,
        1,
        2,
    )
    assert [d["status"] for d in campaign["draws"]] == ["queued", "queued", "waiting"]
    cid = campaign["id"]
    url = settings.database_url
    with session_scope(url) as session:  # what a worker does with draw 1's job
        claim = lockstep.claim(session, campaign_id=cid, index=0, worker="test")
    assert claim is not None and claim.prepared.spec.vut == "cautious"
    result = run_draw(claim.prepared, claim.index, claim.psi_command_s)
    with session_scope(url) as session:
        assert lockstep.record(session, campaign_id=cid, result=result)
    seen = client.get(f"/api/campaigns/{cid}", headers=headers).json()
    assert seen["simulation"]["done"] == 1 and seen["summary"]["runs"] == 1
    assert seen["draws"][0]["status"] == "done" and seen["draws"][0]["signed_pet_s"] is not None
    file = client.get(f"/api/campaigns/{cid}/campaign.json", headers=headers)
    assert file.status_code == 200 and file.json()["clock"] == "lockstep"

    with session_scope(url) as session:
        ensure_user(session, username="vera", password="viewer-pw", role="viewer")
    viewer = login(client, "vera", "viewer-pw")
    assert client.post(f"/api/campaigns/{cid}/pause", headers=viewer).status_code == 403
    paused = client.post(f"/api/campaigns/{cid}/pause", headers=headers)
    assert paused.status_code == 200 and paused.json()["simulation"]["status"] == "paused"
    assert client.post(f"/api/campaigns/{cid}/pause", headers=headers).status_code == 409
    resumed = client.post(f"/api/campaigns/{cid}/resume", headers=headers)
    assert resumed.json()["simulation"]["status"] == "running"
    cancelled = client.post(f"/api/campaigns/{cid}/cancel", headers=headers)
    assert cancelled.status_code == 200
    over = cancelled.json()["campaign"]
    assert over["status"] == "finished" and over["simulation"]["cancelled"] == 2
    listed = client.get("/api/campaigns", headers=headers).json()
    assert listed[0]["id"] == cid and listed[0]["simulation"]["done"] == 1
