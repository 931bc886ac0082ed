"""The OpenSCENARIO downloads (backend/runs/exports.py, docs/exports.md) over what is in a real
Postgres: a run's zip and a campaign's, read back and passed through the ASAM quality checker."""

from __future__ import annotations

import io
import json
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from config.settings import Settings
from db.models import Run, TelemetrySample
from db.session import session_scope
from exchange.frame import ExportFrame
from solver import catalog
from tests.backend.conftest import login
from tests.exchange.qc import check, problems
from tests.exchange.runs import SITE, T0, samples_along, vertices

pytestmark = [pytest.mark.database, pytest.mark.broker]
SCENARIO = catalog.get("left-turn")


def _record(
    settings: Settings, run_id: int, *, t0: float, state: str, site: bool, who: tuple[str, ...]
) -> dict[str, dict[str, list[float]]]:
    """End the run at ``t0`` + 8 s with the participants ``who`` recorded (as the bridge
    stores states) and the site recorded on it or not; the samples persisted."""
    assert settings.database_url
    samples = samples_along(SCENARIO)
    with session_scope(settings.database_url) as session:
        run = session.get(Run, run_id)
        assert run is not None
        run.state, run.queue_position = state, None
        run.started_at, run.ended_at = t0, t0 + 8.5
        run.result = {"signed_pet_s": -1.2}
        run.site = SITE.to_dict() if site else None
        for pid in who:
            s = samples[pid]
            for i, t in enumerate(s["t"]):
                session.add(
                    TelemetrySample(
                        field_id=settings.field_id,
                        participant=pid,
                        seq=i,
                        t_sent=t - T0 + t0,
                        t_recv=t - T0 + t0 + 0.01,
                        x_m=s["x"][i],
                        y_m=s["y"][i],
                        yaw_rad=s["yaw_rad"][i],
                        speed_mps=5.0,
                        accel_mps2=0.0,
                        fix="rtk_fixed",
                    )
                )
    return samples


def _unzip(body: bytes) -> dict[str, bytes]:
    with zipfile.ZipFile(io.BytesIO(body)) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


@pytest.mark.slow
def test_runs_and_campaigns_download_as_openscenario(
    client: TestClient, settings: Settings, tmp_path: Path
) -> None:
    headers = login(client)
    campaign = client.post(
        "/api/campaigns",
        headers=headers,
        json={
            "scenario_key": "left-turn",
            "method": "baseline",
            "sampling": "fixed",
            "pet_s": -1.5,
            "runs": 4,
        },
    ).json()
    cid = campaign["id"]
    r1, r2, r3, r4 = (r["id"] for r in campaign["runs"])
    assert client.get(f"/api/campaigns/{cid}/openscenario.zip", headers=headers).status_code == 409
    queued = client.get(f"/api/runs/{r1}/openscenario.zip", headers=headers)
    assert queued.status_code == 409 and "once it has ended" in queued.json()["detail"]

    t0 = time.time() - 600
    recorded = _record(settings, r1, t0=t0, state="completed", site=False, who=("vut", "t1"))
    _record(settings, r2, t0=t0 + 60, state="aborted", site=True, who=("vut", "t1"))
    _record(settings, r3, t0=t0 + 120, state="completed", site=False, who=("vut",))

    # One run: its scenario, its map, the index.
    reply = client.get(f"/api/runs/{r1}/openscenario.zip", headers=headers)
    assert reply.status_code == 200 and reply.headers["content-type"] == "application/zip"
    assert f'filename="run-{r1}-openscenario.zip"' in reply.headers["content-disposition"]
    files = _unzip(reply.content)
    assert set(files) == {f"run-{r1}.xosc", "left-turn.xodr", "index.json"}
    [entry] = json.loads(files["index.json"])["runs"]
    run = client.get(f"/api/runs/{r1}", headers=headers).json()
    assert entry["params"] == run["params"] and entry["state"] == "completed"
    back = vertices(files[f"run-{r1}.xosc"])
    for pid in ("vut", "t1"):  # times since the run's start, poses as persisted
        np.testing.assert_allclose(back[pid][:, 0], np.asarray(recorded[pid]["t"]) - T0, atol=1e-6)
        np.testing.assert_array_equal(back[pid][:, 1], recorded[pid]["x"])
        np.testing.assert_array_equal(back[pid][:, 2], recorded[pid]["y"])
    for name, content in files.items():
        (tmp_path / name).write_bytes(content)
    assert problems(check("xosc", tmp_path / f"run-{r1}.xosc", tmp_path)) == []

    missing = client.get(f"/api/runs/{r3}/openscenario.zip", headers=headers)
    assert missing.status_code == 409 and "no telemetry of t1" in missing.json()["detail"]

    # The campaign: every executed run, one map per site, the one without a target skipped.
    reply = client.get(f"/api/campaigns/{cid}/openscenario.zip", headers=headers)
    assert reply.status_code == 200
    assert f'filename="campaign-{cid}-openscenario.zip"' in reply.headers["content-disposition"]
    files = _unzip(reply.content)
    site_map = "left-turn_demo-proving-ground.xodr"
    assert set(files) == {
        f"run-{r1}.xosc",
        f"run-{r2}.xosc",
        "left-turn.xodr",
        site_map,
        "index.json",
    }
    index = json.loads(files["index.json"])
    assert index["campaign"] == f"campaign-{cid}"
    assert [(r["run"], r["road_file"], r["state"]) for r in index["runs"]] == [
        (f"run-{r1}", "left-turn.xodr", "completed"),
        (f"run-{r2}", site_map, "aborted"),
    ]
    assert [s["run"] for s in index["skipped"]] == [f"run-{r3}"]  # r4 never ran: not listed
    assert "no telemetry of t1" in index["skipped"][0]["reason"]
    # The run on the site is in the site's east-north frame, and its map says where that is.
    assert b"+proj=tmerc" in files[site_map] and b"+proj=tmerc" not in files["left-turn.xodr"]
    on_site = vertices(files[f"run-{r2}.xosc"])["vut"]
    x, _ = ExportFrame.of(SITE).to_map(on_site[:, 1], on_site[:, 2])
    np.testing.assert_allclose(x, recorded["vut"]["x"], atol=1e-9)
    (tmp_path / site_map).write_bytes(files[site_map])
    assert problems(check("xodr", tmp_path / site_map, tmp_path)) == []
    assert client.get(f"/api/runs/{r4}", headers=headers).json()["state"] == "queued"
    assert client.get("/api/campaigns/999999/openscenario.zip", headers=headers).status_code == 404
