"""The viewers beside the command centre: the Rerun web viewer served through the API under a
policy that keeps it from phoning home, and the live stream of the running run."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace
from urllib.parse import quote

import pytest
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.dashboards.service import LiveRerun
from backend.live.hub import LiveHub
from config.settings import Settings
from mqtt_bridge.protocol import PlannerMsg, StateMsg
from mqtt_bridge.topics import Topic
from tests.backend.conftest import login
from tests.mqtt_bridge.helpers import listening_addresses
from tests.viewers.test_rerun_log import download_stream, rrd_recordings, stream_entities
from troublemaker.services import free_port

pytestmark = [pytest.mark.database, pytest.mark.broker]


@pytest.fixture
def rerun_settings(settings: Settings) -> Settings:
    return settings.model_copy(
        update={"rerun_web_port": free_port(), "rerun_grpc_port": free_port()}
    )


@pytest.fixture
def rerun_client(rerun_settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(rerun_settings)) as c:
        yield c


def test_the_rerun_viewer_is_served_on_loopback_under_a_no_phoning_home_policy(
    rerun_client: TestClient, rerun_settings: Settings
) -> None:
    grpc = rerun_settings.rerun_grpc_port
    urls = rerun_client.get("/api/dashboards", headers=login(rerun_client)).json()
    stream = f"rerun+http://127.0.0.1:{grpc}/proxy"
    assert urls["rerun_url"] == f"/rerun/?url={quote(stream, safe='')}"
    assert listening_addresses(grpc) == {"127.0.0.1"}
    assert listening_addresses(rerun_settings.rerun_web_port) == {"127.0.0.1"}

    page = rerun_client.get(urls["rerun_url"])
    assert page.status_code == 200 and "re_viewer.js" in page.text
    policy = page.headers["content-security-policy"]
    assert "default-src 'none'" in policy
    assert f"connect-src 'self' http://127.0.0.1:{grpc};" in policy
    assert "tel.rerun.io" not in policy and "https:" not in policy
    wasm = rerun_client.get("/rerun/re_viewer_bg.wasm")
    assert wasm.status_code == 200 and wasm.content[:4] == b"\0asm"
    assert rerun_client.get("/rerun/no-such-file.js").status_code == 404


def test_without_rerun_the_dashboards_say_so(client: TestClient) -> None:
    assert client.get("/api/dashboards", headers=login(client)).json()["rerun_url"] is None
    assert client.get("/rerun/").status_code == 404


def _state(participant: str, k: int, t0: float) -> StateMsg:
    return StateMsg(
        participant=participant,
        seq=k,
        t=t0 + k * 0.05,
        x_m=k * 0.4,
        y_m=-60.0,
        yaw_rad=1.57,
        speed_mps=8.0,
        accel_mps2=0.0,
    )


async def _follow_a_run(live: LiveRerun, hub: LiveHub, view: SimpleNamespace, run_id: int) -> None:
    task = asyncio.create_task(live.run())
    try:
        await asyncio.sleep(0.2)  # idle field: nothing is streamed
        assert live.live is None
        view.state, view.active_run_id = "running", run_id
        # Opening the recording reads the run and may restart the server: seconds on a busy
        # machine, and states sampled before it are not streamed.
        for _ in range(300):
            if live.live is not None:
                break
            await asyncio.sleep(0.05)
        t0 = 1.8e9
        for k in range(20):
            for pid in ("vut", "t1"):
                state = _state(pid, k, t0)
                hub.on_message(
                    Topic(field=hub.field_id, participant=pid, channel="state"), state, state.t
                )
            if k % 2 == 0:
                plan = PlannerMsg(
                    participant="t1",
                    seq=k,
                    t=t0 + k * 0.05,
                    run_id=run_id,
                    plan_xy=[(0.0, 0.0), (2.0, 1.0)],
                    predicted_pet_s=1.1,
                    strategy="rush",
                    cycle_ms=4.0,
                )
                hub.on_message(Topic(field=hub.field_id, channel="planner"), plan, plan.t)
            await asyncio.sleep(0.05)
        assert live.live is not None and live.run_id == run_id
        view.state, view.active_run_id = "resetting", None
        await asyncio.sleep(0.2)
        assert live.live is None  # the run ended: its recording is closed
    finally:
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task


def test_the_running_run_is_streamed_with_its_entities(
    rerun_client: TestClient, rerun_settings: Settings, tmp_path: Path
) -> None:
    headers = login(rerun_client)
    run = rerun_client.post(
        "/api/runs",
        headers=headers,
        json={"scenario_key": "left-turn", "method": "troublemaker", "params": {}},
    ).json()
    viewers = rerun_client.app.state.ctx.viewers  # type: ignore[attr-defined]
    hub = LiveHub(rerun_settings.field_id, roles={"vut": "vut", "t1": "target"})
    view = SimpleNamespace(state="idle", active_run_id=None)
    assert rerun_settings.database_url is not None
    live = LiveRerun(
        server=viewers.rerun, hub=hub, view=view, database_url=rerun_settings.database_url
    )
    asyncio.run(_follow_a_run(live, hub, view, run["id"]))
    entities = stream_entities(viewers.rerun.url, tmp_path / "rerun", tmp_path / "download")
    for expected in (
        "world/map/road/0",
        "world/vut",
        "world/targets/t1",
        "world/plans/t1",
        "planner/predicted_pet_s/t1",
        "planner/cycle_ms/t1",
        "planner/strategy",
        "plots/speed_mps/vut",
        "plots/speed_mps/t1",
        "links/latency_ms/t1",
    ):
        assert expected in entities, (expected, sorted(entities))


def test_a_late_viewer_gets_the_last_run_only_and_named_by_its_id(
    rerun_client: TestClient, rerun_settings: Settings, tmp_path: Path
) -> None:
    """The server is fresh for each run: a viewer that connects after two runs is sent the
    second only (not the first's data ahead of it), and the finished run is "run <id>", not
    "(live)"; each has the run_time timeline."""
    headers = login(rerun_client)
    body = {"scenario_key": "left-turn", "method": "troublemaker", "params": {}}
    first, second = (
        rerun_client.post("/api/runs", headers=headers, json=body).json()["id"] for _ in range(2)
    )
    viewers = rerun_client.app.state.ctx.viewers  # type: ignore[attr-defined]
    hub = LiveHub(rerun_settings.field_id, roles={"vut": "vut", "t1": "target"})
    view = SimpleNamespace(state="idle", active_run_id=None)
    assert rerun_settings.database_url is not None
    live = LiveRerun(
        server=viewers.rerun, hub=hub, view=view, database_url=rerun_settings.database_url
    )

    async def both() -> None:
        await _follow_a_run(live, hub, view, first)
        await _follow_a_run(live, hub, view, second)

    asyncio.run(both())
    rrds = download_stream(viewers.rerun.url, tmp_path / "rerun", tmp_path / "download")
    seen = {rid: rec for rrd in rrds for rid, rec in rrd_recordings(rrd).items()}
    assert set(seen) == {f"run-{second}-live"}, sorted(seen)
    (recording,) = seen.values()
    assert recording.name == f"run {second}"
    assert "run_time" in recording.timelines
    assert {"world/vut", "plots/speed_mps/vut", "world/map/road/0"} <= recording.entities
