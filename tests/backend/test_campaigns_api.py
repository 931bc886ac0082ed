"""Campaigns over the API: scheduling (draws, runs queued with ψ* and weights), validation,
cancelling, and Table II and the report over completed runs' persisted telemetry."""

from __future__ import annotations

import json
import math
import time
from typing import Any

import pytest
from fastapi.testclient import TestClient

from backend.auth.service import ensure_user
from backend.live.frames import LiveFrame
from backend.live.hub import encode_frame
from config.settings import Settings
from db.models import CommandRecord, Run, TelemetrySample
from db.session import session_scope
from engine.report import fixed
from engine.runner import CampaignSpec, draw_samples, run_campaign
from solver import catalog
from tests.backend.conftest import login
from tests.helpers import wait_for

pytestmark = [pytest.mark.database, pytest.mark.broker]


def _create(client: TestClient, headers: dict[str, str], **body: Any):  # type: ignore[no-untyped-def]
    return client.post(
        "/api/campaigns",
        headers=headers,
        json={"scenario_key": "left-turn", "method": "baseline", **body},
    )


def test_a_proposal_campaign_queues_one_run_per_draw(client: TestClient) -> None:
    headers = login(client)
    response = _create(client, headers, sampling="proposal", runs=3, seed=11, proposal_std_s=2.0)
    assert response.status_code == 201, response.text
    campaign = response.json()
    assert campaign["spec"] == {
        "scenario_key": "left-turn",
        "method": "baseline",
        "sampling": "proposal",
        "runs": 3,
        "seed": 11,
        "pet_s": None,
        "proposal_mean_s": 1.6,  # the default centre, filled in
        "proposal_std_s": 2.0,
        "calibrate": False,  # the baseline aims at no ψ*: nothing to calibrate
        "start_spread_m": 0.0,
    }
    assert campaign["data_provenance"] == "simulated"
    assert campaign["status"] == "active" and campaign["progress"]["queued"] == 3
    assert campaign["summary"] is None

    # The same draws as the lockstep runner makes for the same request.
    _, samples = draw_samples(
        scenario_key="left-turn",
        sampling="proposal",
        runs=3,
        seed=11,
        pet_s=None,
        proposal_mean_s=1.6,
        proposal_std_s=2.0,
    )
    ids = [r["id"] for r in campaign["runs"]]
    queue = {r["id"]: r for r in client.get("/api/queue", headers=headers).json()}
    for run_id, sample in zip(ids, samples, strict=True):
        run = queue[run_id]
        assert run["state"] == "queued" and run["campaign_id"] == campaign["id"]
        assert run["psi_target_s"] == pytest.approx(sample.psi_target_s)
        assert run["weight"] == pytest.approx(sample.weight) and run["weight"] > 0
        # The draw's start distance; the baseline does not aim at a PET, so ψ* is neither passed
        # on nor stored (the draw's parameters carry the scenario's default).
        assert "target_pet_s" not in run["params"]
        assert run["params"] == pytest.approx(
            {k: v for k, v in sample.params.items() if k != "target_pet_s"}
        )
        assert run["params"]["target_start_distance_m"] != 14.0  # not the catalogue's default
    positions = [queue[i]["queue_position"] for i in ids]
    assert positions == sorted(positions) and len(set(positions)) == 3

    detail = client.get(f"/api/runs/{ids[1]}", headers=headers).json()
    assert detail["events"][0]["reason"] == f"scheduled by campaign {campaign['id']} (run 2 of 3)"
    listed = client.get(f"/api/runs?campaign_id={campaign['id']}", headers=headers).json()
    assert sorted(r["id"] for r in listed) == ids


def test_a_fixed_campaign_asks_every_run_for_the_same_pet(client: TestClient) -> None:
    headers = login(client)
    campaign = _create(client, headers, sampling="fixed", pet_s=-1.5, runs=2).json()
    assert [(r["psi_target_s"], r["weight"]) for r in campaign["runs"]] == [(-1.5, None)] * 2
    assert campaign["spec"]["proposal_mean_s"] is None
    _create(client, headers, sampling="naturalistic", runs=1)
    listed = client.get("/api/campaigns?sampling=fixed", headers=headers).json()
    assert [c["id"] for c in listed] == [campaign["id"]]
    assert listed[0]["progress"] == {
        "total": 2,
        "queued": 2,
        "armed": 0,
        "running": 0,
        "completed": 0,
        "aborted": 0,
        "cancelled": 0,
    }
    assert len(client.get("/api/campaigns", headers=headers).json()) == 2


def test_a_method_that_aims_at_a_pet_gets_psi_star_as_its_target(client: TestClient) -> None:
    scenario = catalog.get("left-turn")
    aiming = [m for m in scenario.methods if m != "baseline"]
    assert aiming and "target_pet_s" in {p.name for p in scenario.parameters}
    headers = login(client)
    body = {"sampling": "fixed", "pet_s": -9.0, "runs": 1, "method": aiming[0]}
    (run,) = _create(client, headers, **body).json()["runs"]
    params = client.get(f"/api/runs/{run['id']}", headers=headers).json()["params"]
    low = next(p.min for p in scenario.parameters if p.name == "target_pet_s")
    # ψ* stays as drawn on the run; the planner's parameter is clipped to its range.
    assert run["psi_target_s"] == -9.0 and params["target_pet_s"] == max(low, -9.0)
    assert run["clipped"] is True  # no start distance in range gives -9 s


def test_a_spread_campaign_moves_the_starts_as_the_lockstep_runner_does(
    client: TestClient,
) -> None:
    headers = login(client)
    body = {"sampling": "proposal", "runs": 4, "seed": 3, "method": "troublemaker"}
    campaign = _create(client, headers, **body, start_spread_m=12.5).json()
    assert campaign["spec"]["start_spread_m"] == 12.5
    _, spread = draw_samples(
        scenario_key="left-turn",
        sampling="proposal",
        runs=4,
        seed=3,
        pet_s=None,
        proposal_mean_s=1.6,
        proposal_std_s=0.4,
        start_spread_m=12.5,
    )
    _, exact = draw_samples(
        scenario_key="left-turn",
        sampling="proposal",
        runs=4,
        seed=3,
        pet_s=None,
        proposal_mean_s=1.6,
        proposal_std_s=0.4,
    )
    queue = {r["id"]: r for r in client.get("/api/queue", headers=headers).json()}
    for row, s, e in zip(campaign["runs"], spread, exact, strict=True):
        assert row["start_offset_m"] == pytest.approx(s.start_offset_m) and s.start_offset_m != 0
        assert abs(s.start_offset_m) <= 12.5
        # Same ψ* and weight as without the spread; only the start moved.
        assert (row["psi_target_s"], row["weight"]) == pytest.approx((e.psi_target_s, e.weight))
        start = queue[row["id"]]["params"]["target_start_distance_m"]
        assert start == pytest.approx(s.params["target_start_distance_m"])
        assert start != pytest.approx(e.params["target_start_distance_m"])


def test_a_calibrating_campaign_commands_what_its_completed_runs_teach(
    client: TestClient, settings: Settings
) -> None:
    """The worker asks ``psi_command`` what to tell the planner: ψ* moved by what the runs of
    the campaign that completed (valid) realised; nothing in a campaign that does not calibrate."""
    from backend.campaigns.service import psi_command

    assert settings.database_url
    headers = login(client)
    body = {"sampling": "fixed", "pet_s": -2.0, "runs": 3, "method": "troublemaker"}
    calibrating = _create(client, headers, **body).json()
    plain = _create(client, headers, **body, calibrate=False).json()
    assert calibrating["spec"]["calibrate"] is True and plain["spec"]["calibrate"] is False
    (c1, c2, c3), (p1, p2, _) = ([r["id"] for r in c["runs"]] for c in (calibrating, plain))
    late = {"valid": True, "psi_command_s": -2.0, "signed_pet_s": -2.4, "target_pet_s": -2.0}
    with session_scope(settings.database_url) as session:
        for run_id in (c1, p1):
            run = session.get(Run, run_id)
            assert run is not None
            run.state, run.queue_position, run.result = "completed", None, dict(late)
            run.started_at, run.ended_at = time.time() - 30, time.time() - 10
        invalid = session.get(Run, c3)
        assert invalid is not None  # completed but not valid: it teaches nothing
        invalid.state, invalid.result = "completed", {**late, "valid": False, "signed_pet_s": -2.7}
        invalid.started_at, invalid.ended_at = time.time() - 8, time.time() - 5
    with session_scope(settings.database_url) as session:

        def command_for(run_id: int) -> float | None:
            run = session.get(Run, run_id)
            assert run is not None
            return psi_command(session, run)

        command = command_for(c2)
        assert command_for(c1) == -2.0  # from its own result and an invalid one: nothing learnt
        assert command_for(p2) is None
    # -2.4 for -2.0: about half of the 0.4 s learnt from one run (the prior), towards zero.
    assert command == pytest.approx(-1.8, abs=0.02)
    rows = {
        r["id"]: r
        for r in client.get(f"/api/campaigns/{calibrating['id']}", headers=headers).json()["runs"]
    }
    assert rows[c1]["psi_command_s"] == -2.0 and rows[c2]["psi_command_s"] is None


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ({"sampling": "fixed", "runs": 2}, "pet_s: sampling 'fixed' needs"),
        ({"sampling": "proposal", "runs": 2, "pet_s": 1.0}, "pet_s: only used with sampling"),
        ({"sampling": "naturalistic", "runs": 2, "proposal_std_s": 1.0}, "proposal_mean_s"),
        ({"sampling": "proposal", "runs": 2, "method": "magic"}, "choose one of: baseline"),
        ({"sampling": "proposal", "runs": 2, "scenario_key": "nowhere"}, "no scenario"),
        ({"sampling": "proposal", "runs": 0}, "greater than or equal to 1"),
        ({"sampling": "proposal", "runs": 201}, "less than or equal to 200"),
        ({"sampling": "proposal", "runs": 2, "proposal_std_s": 0}, "greater than or equal to 0.05"),
        ({"sampling": "sometimes", "runs": 2}, "'fixed', 'naturalistic' or 'proposal'"),
        ({"sampling": "proposal", "runs": 2, "start_spread_m": -1}, "greater than or equal to 0"),
        ({"sampling": "proposal", "runs": 2, "start_spread_m": 31}, "less than or equal to 30"),
    ],
)
def test_impossible_campaigns_are_refused_with_the_reason(
    client: TestClient, body: dict[str, Any], message: str
) -> None:
    headers = login(client)
    response = _create(client, headers, **body)
    assert response.status_code == 422
    assert message in str(response.json()["detail"])
    assert client.get("/api/queue", headers=headers).json() == []
    assert client.get("/api/campaigns", headers=headers).json() == []


def test_only_an_operator_schedules_or_cancels(client: TestClient, settings: Settings) -> None:
    assert settings.database_url
    with session_scope(settings.database_url) as session:
        ensure_user(session, username="vera", password="viewer-pw", role="viewer")
    viewer = login(client, "vera", "viewer-pw")
    assert _create(client, viewer, sampling="naturalistic", runs=1).status_code == 403
    campaign = _create(client, login(client), sampling="naturalistic", runs=1).json()
    assert client.get(f"/api/campaigns/{campaign['id']}", headers=viewer).status_code == 200
    assert client.post(f"/api/campaigns/{campaign['id']}/cancel", headers=viewer).status_code == 403


def test_cancel_takes_the_campaign_out_of_the_queue(client: TestClient) -> None:
    headers = login(client)
    other = client.post(
        "/api/runs", headers=headers, json={"scenario_key": "left-turn", "method": "baseline"}
    ).json()
    campaign = _create(client, headers, sampling="naturalistic", runs=3, seed=2).json()
    ids = [r["id"] for r in campaign["runs"]]
    response = client.post(f"/api/campaigns/{campaign['id']}/cancel", headers=headers)
    assert response.status_code == 200
    body = response.json()
    assert body["cancelled_run_ids"] == ids and body["still_running_run_ids"] == []
    assert body["campaign"]["status"] == "finished"
    assert body["campaign"]["progress"]["cancelled"] == 3
    assert [r["id"] for r in client.get("/api/queue", headers=headers).json()] == [other["id"]]
    event = client.get(f"/api/runs/{ids[0]}", headers=headers).json()["events"][-1]
    assert event["reason"] == f"campaign {campaign['id']} cancelled by admin"
    again = client.post(f"/api/campaigns/{campaign['id']}/cancel", headers=headers).json()
    assert again["cancelled_run_ids"] == []
    assert client.post("/api/campaigns/999999/cancel", headers=headers).status_code == 404
    assert client.get("/api/campaigns/999999", headers=headers).status_code == 404


def _complete_with_telemetry(
    database_url: str, field_id: str, run_id: int, entry: dict[str, Any] | None, t0: float
) -> None:
    """Mark the run completed between t0 and its end, with ``entry``'s record as telemetry
    (a lockstep run's campaign-file entry; None: completed but nothing was recorded)."""
    with session_scope(database_url) as session:
        run = session.get(Run, run_id)
        assert run is not None
        duration = entry["t_s"][-1] if entry else 20.0
        run.state, run.queue_position = "completed", None
        run.started_at, run.ended_at = t0 - 0.5, t0 + duration + 0.5
        if entry is None:
            run.result = {"signed_pet_s": 1.0, "min_pet_s": 1.0}
            return
        # As the real-time worker writes it: no word on whether the VUT entered the area.
        run.result = {k: v for k, v in entry["result"].items() if k != "vut_entered_conflict"}
        # The planner's live predicted PET, as the bridge records planner messages.
        for i, (t, pet_s) in enumerate(zip(*entry["predicted_pet"].values(), strict=True)):
            session.add(
                CommandRecord(
                    field_id=field_id,
                    participant="t1",
                    channel="planner",
                    kind="planner",
                    run_id=run_id,
                    seq=i,
                    t_sent=t0 + t,
                    t_recv=t0 + t + 0.01,
                    payload={"type": "planner", "run_id": run_id, "predicted_pet_s": pet_s},
                )
            )
        tracks = {"vut": entry["vut"], **entry["targets"]}
        for pid, track in tracks.items():
            for i, t in enumerate(entry["t_s"]):
                x, y, yaw = track["pose"][i]
                session.add(
                    TelemetrySample(
                        field_id=field_id,
                        participant=pid,
                        seq=i,
                        t_sent=t0 + t,
                        t_recv=t0 + t + 0.01,
                        x_m=x,
                        y_m=y,
                        yaw_rad=yaw,
                        speed_mps=track["speed_mps"][i],
                        accel_mps2=0.0,
                        fix="rtk_fixed",
                    )
                )


@pytest.mark.slow
def test_summary_and_report_from_persisted_telemetry(
    client: TestClient, settings: Settings
) -> None:
    """Runs completed on the field are measured like the same draws run in lockstep."""
    assert settings.database_url
    headers = login(client)
    campaign = _create(client, headers, sampling="proposal", runs=4, seed=3).json()
    cid = campaign["id"]
    assert client.get(f"/api/campaigns/{cid}/report.html", headers=headers).status_code == 409
    assert client.get(f"/api/campaigns/{cid}/campaign.json", headers=headers).status_code == 409

    lockstep = run_campaign(
        CampaignSpec(method="baseline", sampling="proposal", runs=2, seed=3)
    ).to_json()
    r1, r2, r3, r4 = (r["id"] for r in campaign["runs"])
    t0 = time.time() - 600
    db, field = settings.database_url, settings.field_id
    for i, (run_id, entry) in enumerate(zip((r1, r2), lockstep["runs"], strict=True)):
        _complete_with_telemetry(db, field, run_id, entry, t0 + 60 * i)
    _complete_with_telemetry(db, field, r3, None, t0 + 200)
    verdict = {"verdict": "pass", "comment": "clean interaction"}
    assert client.put(f"/api/runs/{r1}/verdict", headers=headers, json=verdict).status_code == 200

    detail = client.get(f"/api/campaigns/{cid}", headers=headers).json()
    assert detail["progress"]["completed"] == 3 and detail["progress"]["queued"] == 1
    summary, expected = detail["summary"], lockstep["summary"]
    assert summary["runs"] == 2 and summary["valid_runs"] == expected["valid_runs"] == 2
    assert summary["unmeasured_run_ids"] == [r3]
    for key in ("mean_min_pet_error_s", "severe_conflict_rate", "collisions"):
        assert summary[key] == pytest.approx(expected[key]), key
    # The persisted record is the lockstep one rounded to mm and mm/s: the same figures.
    assert summary["vut_max_jerk_mps3"] == pytest.approx(expected["vut_max_jerk_mps3"], rel=0.02)
    assert summary["velocity_hausdorff"] == pytest.approx(expected["velocity_hausdorff"], abs=0.01)
    assert summary["p_severe_under_p"]["value"] == pytest.approx(
        expected["p_severe_under_p"]["value"]
    )
    rows = {r["id"]: r for r in detail["runs"]}
    for run_id, entry in zip((r1, r2), lockstep["runs"], strict=True):
        row = rows[run_id]
        assert row["measured"] and row["valid"] and row["invalid_reasons"] == []
        assert row["signed_pet_s"] == entry["signed_pet_s"]
        assert row["pet_error_s"] == pytest.approx(
            abs(entry["signed_pet_s"] - entry["psi_target_s"])
        )
        assert math.isfinite(row["vut_max_jerk_mps3"]) and row["collision"] is False
    assert (rows[r1]["verdict"], rows[r1]["verdict_comment"]) == ("pass", "clean interaction")
    assert rows[r2]["verdict"] is None
    assert not rows[r3]["measured"] and rows[r3]["signed_pet_s"] == 1.0
    assert rows[r4]["state"] == "queued" and rows[r4]["signed_pet_s"] is None

    report = client.get(f"/api/campaigns/{cid}/report.html", headers=headers)
    assert report.status_code == 200
    assert report.headers["content-type"].startswith("text/html")
    assert f'filename="campaign-{cid}.html"' in report.headers["content-disposition"]
    html = report.text
    assert f"<h1>Campaign #{cid}</h1>" in html and html.count("<img") >= 3
    assert "simulated (traffic microsimulation)" in html  # the data's provenance, as a banner
    assert "PET over time" in html and "Speed curves per run" in html
    # The measured runs are the report's rows; the one without telemetry is not.
    assert f"<tr><td>#{r1}</td>" in html and f"<tr><td>#{r2}</td>" in html
    assert f"<tr><td>#{r3}</td>" not in html
    # The page's figures to the last digit (the same metrics, one rounding rule), and the
    # operator's verdict.
    assert f"<td>{fixed(summary['vut_max_jerk_mps3'], 2)} ± " in html
    assert f"{fixed(summary['vut_max_jerk_max_mps3'], 2)} m/s³" in html
    assert "pass: clean interaction (admin)" in html and "1 pass, 0 fail, 1 not judged" in html

    # The campaign file, as the lockstep CLI writes it: the measured runs with their metrics.
    file = client.get(f"/api/campaigns/{cid}/campaign.json", headers=headers).json()
    assert file["summary"] == summary and file["clock"] == "real time"
    assert [r["run_id"] for r in file["runs"]] == [f"#{r1}", f"#{r2}"]
    assert file["runs"][0]["verdict"]["verdict"] == "pass" and file["runs"][1]["verdict"] is None
    for run, entry in zip(file["runs"], lockstep["runs"], strict=True):
        assert run["metrics"]["signed_pet_s"] == entry["metrics"]["signed_pet_s"]
        assert run["metrics"]["validity"] == entry["metrics"]["validity"]
        assert len(run["targets"]["t1"]["speed_mps"]) == len(run["t_s"])


def test_the_live_clients_hear_of_a_campaign_once_its_runs_are_committed(
    client: TestClient, settings: Settings, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The route does not commit: the request's session does, and the queue frame follows."""
    assert settings.database_url
    url = settings.database_url
    seen: list[tuple[dict[str, Any], int]] = []

    def broadcast(frame: LiveFrame) -> None:
        wire = json.loads(encode_frame(frame))  # what a browser would get
        with session_scope(url) as session:  # another connection: sees only what is committed
            seen.append((wire, session.query(Run).filter(Run.campaign_id.isnot(None)).count()))

    monkeypatch.setattr(client.app.state.ctx.hub, "broadcast", broadcast)  # type: ignore[attr-defined]
    headers = login(client)
    campaign = _create(client, headers, sampling="naturalistic", runs=2).json()
    wait_for("the queue frame", lambda: any(f == {"type": "queue"} for f, _ in seen), 5)
    # Every frame, the queue's and each run's, came after both runs were committed.
    assert seen and all(committed == 2 for _, committed in seen)
    assert sum(frame["type"] == "run" for frame, _ in seen) == 2
    heard = len(seen)
    client.post(f"/api/campaigns/{campaign['id']}/cancel", headers=headers)
    wait_for("the cancel's frame", lambda: any(f == {"type": "queue"} for f, _ in seen[heard:]), 5)
    cancelled = [f["run"]["state"] for f, _ in seen[heard:] if f["type"] == "run"]
    assert cancelled and set(cancelled) == {"cancelled"}
