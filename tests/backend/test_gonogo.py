"""backend/field/gonogo.py: the go/no-go's checks on a simulated field (lockstep, in-memory bus
through the codec, a real LiveHub), its generations, and arming that waits for the instructor's
confirmation of the current go/no-go, with the runs in a real Postgres."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from backend.auth.service import ensure_user
from backend.field.gonogo import GoNoGoBook, StaleGoNoGo
from backend.field.readiness import Tolerances
from backend.field.supervisor import TICK_S, FieldSupervisor
from backend.live.hub import LiveHub
from backend.runs import service as runs
from backend.scenarios.service import sync_catalog
from config.settings import Settings
from db.models import Run
from db.session import session_scope
from mqtt_bridge.commands import Commander
from sim.lockstep import Lockstep
from sim.transport import Impairment, LinkOutage
from solver.scenario import Pose
from solver.site import Site
from tests.backend.conftest import login
from tests.helpers import running_run, wait_for

TOL = Tolerances(fresh_state_s=0.5, position_m=1.0, yaw_rad=0.2)
ORIGIN = {"lat_deg": 42.3005, "lon_deg": -83.6985, "alt_m": 260.0}
FIELD = "gng"


def _box(x: float, y: float, half_m: float) -> dict[str, object]:
    return {
        "frame": "map",
        "points": [[x - half_m, y - half_m], [x + half_m, y - half_m],
                   [x + half_m, y + half_m], [x - half_m, y + half_m]],
    }  # fmt: skip


def _site(**areas: dict[str, object]) -> Site:
    return Site.from_dict(
        {"name": "fenced", "origin": ORIGIN, "x_axis_bearing_deg": 90.0, "participant_areas": areas}
    )


def supervised(
    *,
    database_url: str = "postgresql://unused",
    site: Site | None = None,
    outage: LinkOutage | None = None,
    arm_needs_go: bool = True,
):  # type: ignore[no-untyped-def]
    field = Lockstep(
        field_id=FIELD,
        impairment=Impairment(mean_latency_s=0.02, jitter_s=0.005),
        outages={"vut": outage} if outage else None,
    )
    hub = LiveHub(FIELD)
    hub.attach(field.client("api"))  # type: ignore[arg-type]
    supervisor = FieldSupervisor(
        database_url=database_url,
        field_id=FIELD,
        hub=hub,
        commander=Commander(field.client("cmd"), FIELD, clock=lambda: field.t_s),
        tolerances=TOL,
        site=lambda: site,
        arm_needs_go=arm_needs_go,
    )
    last = [field.t_s]

    def tick(t: float) -> None:
        if t - last[0] >= TICK_S - 1e-9:  # the supervisor's 5 Hz clock sampling
            supervisor.observe_clocks()
            last[0] = t

    field.on_tick(tick)
    concrete = field.scenario.concrete({})
    poses: dict[str, Pose] = {pid: concrete.start_pose(pid) for pid in concrete.start_s}
    return field, supervisor, poses


def _checks(supervisor: FieldSupervisor, pid: str) -> dict[str, str | None]:
    participant = next(p for p in supervisor.gonogo.current.participants if p.id == pid)
    return {c.name: c.reason for c in participant.checks}


def test_every_check_is_green_on_a_settled_field_and_each_red_says_why() -> None:
    outage = LinkOutage()
    field, supervisor, poses = supervised(outage=outage)
    field.run_for(0.3)
    supervisor.assess_go(7, poses, now=field.t_s)
    early = supervisor.gonogo.current
    assert (
        not early.go and _checks(supervisor, "vut")["clock"] == "vut: clock offset still settling"
    )
    field.run_for(5.0)
    supervisor.assess_go(7, poses, now=field.t_s)
    go = supervisor.gonogo.current
    assert go.go and go.reason is None and len(go.participants) == 2
    assert all(reason is None for reason in _checks(supervisor, "t1").values())
    assert set(_checks(supervisor, "t1")) == {
        "online", "rtk_fixed", "fresh", "start_pose", "link", "clock", "geofence"
    }  # fmt: skip

    outage.cut(field.t_s, 2.0)
    field.run_for(0.7)
    supervisor.assess_go(7, poses, now=field.t_s)
    red = _checks(supervisor, "vut")
    assert (red["fresh"] or "").startswith("vut: no state for")
    assert (red["link"] or "").startswith("vut: states arrive at")
    assert not supervisor.gonogo.current.go
    assert supervisor.gonogo.current.reason == red["fresh"]
    assert all(reason is None for reason in _checks(supervisor, "t1").values())


def test_a_participant_outside_its_geofence_is_red_and_not_ready() -> None:
    concrete = Lockstep(field_id="x").scenario.concrete({})
    vut = concrete.start_pose("vut")
    # t1's fence is a 4 m box 30 m east of its start pose: it stands outside it.
    t1 = concrete.start_pose("t1")
    site = _site(vut=_box(vut.x_m, vut.y_m, 5.0), t1=_box(t1.x_m + 30.0, t1.y_m, 2.0))
    field, supervisor, poses = supervised(site=site)
    field.run_for(5.0)
    supervisor.assess_go(3, poses, now=field.t_s)
    checks = _checks(supervisor, "t1")
    assert checks["geofence"] == "t1: 28.0 m outside its geofence"
    assert _checks(supervisor, "vut")["geofence"] is None
    presence, placement = supervisor.problems(poses, now=field.t_s)
    assert presence == [] and placement == ["t1: 28.0 m outside its geofence"]


def test_a_confirmation_counts_only_for_the_current_generation() -> None:
    book = GoNoGoBook()
    field, supervisor, poses = supervised()
    field.run_for(5.0)
    supervisor.assess_go(1, poses, now=field.t_s)
    green = supervisor.gonogo.current.participants
    first = book.update(1, green)
    with pytest.raises(StaleGoNoGo, match="changed since you looked"):
        book.confirm(run_id=1, generation=first.generation + 1, actor="i1", at=1.0)
    with pytest.raises(StaleGoNoGo, match="not run 2"):
        book.confirm(run_id=2, generation=first.generation, actor="i1", at=1.0)
    confirmed = book.confirm(run_id=1, generation=first.generation, actor="i1", at=1.0)
    assert confirmed.confirmed_by == "i1" and book.confirmed_for(1)
    assert book.update(1, green).confirmed  # still the same go/no-go at the next tick
    # Something turns red: a new generation, and the confirmation no longer counts, not even
    # once everything is green again.
    supervisor.assess_go(1, poses, now=field.t_s + 3.0)  # states 3 s old: red
    red = supervisor.gonogo.current.participants
    assert book.update(1, red).generation == first.generation + 1
    again = book.update(1, green)
    assert again.go and not again.confirmed and not book.confirmed_for(1)
    with pytest.raises(StaleGoNoGo, match="no-go"):
        book.update(1, red)
        book.confirm(run_id=1, generation=book.current.generation, actor="i1", at=2.0)


def _queued_run(database_url: str) -> int:
    with session_scope(database_url) as session:
        sync_catalog(session)
        run = runs.create_run(
            session,
            field_id=FIELD,
            scenario_key="left-turn",
            method="baseline",
            params={},
            actor="o1",
        )
        return run.id


def _state(database_url: str, run_id: int) -> str:
    with session_scope(database_url) as session:
        run = session.get(Run, run_id)
        assert run is not None
        return run.state


@pytest.mark.database
def test_arming_waits_for_the_confirmation_of_the_current_go_nogo(database_url: str) -> None:
    outage = LinkOutage()
    field, supervisor, _ = supervised(database_url=database_url, outage=outage)
    run_id = _queued_run(database_url)
    field.run_for(5.0)
    supervisor.tick(now=field.t_s)
    go = supervisor.gonogo.current
    assert go.go and go.run_id == run_id and not go.confirmed
    assert _state(database_url, run_id) == "queued"
    assert supervisor.view.reason == f"go for run {run_id}: waiting for an instructor to confirm it"

    # Confirmed, then something goes red before the next tick: the confirmation is stale.
    supervisor.gonogo.confirm(run_id=run_id, generation=go.generation, actor="i1", at=field.t_s)
    outage.cut(field.t_s, 1.0)
    field.run_for(0.7)
    supervisor.tick(now=field.t_s)
    assert _state(database_url, run_id) == "queued"
    assert (supervisor.view.reason or "").startswith("cannot arm: vut: no state for")
    assert not supervisor.gonogo.current.go
    field.run_for(1.0)
    supervisor.tick(now=field.t_s)
    again = supervisor.gonogo.current
    assert again.go and again.generation > go.generation and not again.confirmed
    assert _state(database_url, run_id) == "queued"

    supervisor.gonogo.confirm(run_id=run_id, generation=again.generation, actor="i1", at=field.t_s)
    supervisor.tick(now=field.t_s)
    assert _state(database_url, run_id) == "armed"
    with session_scope(database_url) as session:
        armed = runs.get_run(session, run_id)
        reasons = [e.reason for e in armed.events]
    assert any("go/no-go confirmed by i1" in (r or "") for r in reasons)


@pytest.mark.database
def test_a_field_that_does_not_need_the_go_arms_unattended(database_url: str) -> None:
    field, supervisor, _ = supervised(database_url=database_url, arm_needs_go=False)
    run_id = _queued_run(database_url)
    field.run_for(5.0)
    supervisor.tick(now=field.t_s)
    assert _state(database_url, run_id) == "armed"


@pytest.mark.database
@pytest.mark.broker
def test_the_api_shows_the_go_nogo_and_refuses_to_confirm_a_no_go(
    client: TestClient, settings: Settings
) -> None:
    assert settings.database_url
    with session_scope(settings.database_url) as session:
        ensure_user(session, username="otto", password="operator-pw", role="operator")
    admin, operator = login(client), login(client, "otto", "operator-pw")
    run = client.post(
        "/api/runs",
        headers=admin,
        json={"scenario_key": "left-turn", "method": "baseline", "params": {}},
    ).json()

    def gonogo() -> dict | None:
        go = client.get("/api/field", headers=admin).json()["gonogo"]
        return go if go["run_id"] == run["id"] else None

    go = wait_for("the go/no-go of the scheduled run", gonogo)
    assert not go["go"] and not go["confirmed"]
    assert [p["id"] for p in go["participants"]] == ["vut", "t1"]
    assert go["participants"][0]["checks"][0] == {
        "name": "online", "ok": False, "reason": "vut: no status received yet"
    }  # fmt: skip
    confirm = f"/api/field/gonogo/{run['id']}/confirm"
    body = {"generation": go["generation"]}
    assert client.post(confirm, headers=operator, json=body).status_code == 403
    refused = client.post(confirm, headers=admin, json=body)
    assert refused.status_code == 409
    assert refused.json()["detail"] == "no-go: vut: no status received yet"
    stale = client.post(confirm, headers=admin, json={"generation": go["generation"] + 1})
    assert stale.status_code == 409 and "changed since you looked" in stale.json()["detail"]
    assert client.app.state.outbox.flush(5)  # type: ignore[attr-defined]
    paths = [(e["path"], e["status"]) for e in client.get("/api/audit", headers=admin).json()]
    assert (confirm, 409) in paths and (confirm, 403) in paths


@pytest.mark.database
@pytest.mark.broker
def test_a_per_participant_stop_ends_its_running_run_and_is_audited(
    client: TestClient, settings: Settings
) -> None:
    assert settings.database_url
    headers = login(client)
    unknown = client.post("/api/field/participants/ghost/stop", headers=headers)
    assert unknown.status_code == 404 and "ghost" in unknown.json()["detail"]
    run_id = running_run(settings.database_url, settings.field_id)
    # The supervisor learns the run's participants at its next tick.
    wait_for("the running run in the field view", lambda: client.get(
        "/api/field", headers=headers).json()["active_run_id"] == run_id)  # fmt: skip
    stopped = client.post("/api/field/participants/t1/stop", headers=headers)
    assert stopped.status_code == 200, stopped.text
    assert stopped.json() == {"participant": "t1", "aborted_run_id": run_id}
    after = client.get(f"/api/runs/{run_id}", headers=headers).json()
    assert after["state"] == "aborted"
    assert after["events"][-1]["reason"] == "stopped by admin: t1 stopped by admin"
    # No run with it any more: once the field shows it again, a stop stops t1 alone.
    wait_for("t1 in the field view", lambda: any(
        p["id"] == "t1" for p in client.get("/api/field", headers=headers).json()["participants"]
    ))  # fmt: skip
    again = client.post("/api/field/participants/t1/stop", headers=headers).json()
    assert again == {"participant": "t1", "aborted_run_id": None}
    assert not client.get("/api/field", headers=headers).json()["estop_latched"]
    assert client.app.state.outbox.flush(5)  # type: ignore[attr-defined]
    paths = [(e["path"], e["actor"]) for e in client.get("/api/audit", headers=headers).json()]
    assert ("/api/field/participants/t1/stop", "admin") in paths
