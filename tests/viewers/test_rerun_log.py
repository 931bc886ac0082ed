import json
import re
import subprocess
import urllib.request
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from mqtt_bridge.protocol import PlannerMsg, StateMsg
from solver import catalog
from tests.mqtt_bridge.helpers import listening_addresses
from troublemaker.services import free_port
from viewers.rerun_log import (
    LiveRecording,
    RerunServer,
    rerun_cli,
    rerun_env,
    verify_rrd,
    write_run_recording,
)


def test_the_rerun_cli_ships_with_the_sdk() -> None:
    """The tests below run it: the rerun-sdk wheel brings it, so its absence is a broken install."""
    cli = rerun_cli()
    assert cli is not None and cli.exists()


@dataclass
class Series:
    t: list[float]
    x: list[float]
    y: list[float]
    yaw_rad: list[float]
    speed_mps: list[float]
    accel_mps2: list[float]
    t_recv: list[float]


@dataclass
class Telemetry:
    run_id: int
    t_start: float | None
    participants: dict[str, Series]


def rrd_entities(path: Path, home: Path) -> set[str]:
    """The entity paths of a ``.rrd`` file, as ``rerun rrd stats`` lists them."""
    stats = subprocess.run(
        [str(rerun_cli()), "rrd", "stats", str(path)],
        env=rerun_env(home),
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return set(re.findall(r"^/(\S+): \d+", stats, re.MULTILINE))


def _telemetry(scenario) -> Telemetry:
    t = 1.8e9 + np.arange(0.0, 8.0, 0.05)
    series = {}
    for spec in scenario.participants:
        path = scenario.path(spec.id)
        s = np.linspace(0.0, 0.8 * path.length_m, t.size)
        xy, yaw = path.point_at(s), path.yaw_at(s)
        series[spec.id] = Series(
            t=list(t),
            x=list(xy[:, 0]),
            y=list(xy[:, 1]),
            yaw_rad=list(yaw),
            speed_mps=[8.0] * t.size,
            accel_mps2=[0.0] * t.size,
            t_recv=list(t + 0.02),
        )
    return Telemetry(run_id=12, t_start=float(t[0]), participants=series)


def test_rerun_env_points_into_the_project_with_analytics_off(tmp_path: Path) -> None:
    env = rerun_env(tmp_path / "rerun", base={"FORCE_RERUN_ANALYTICS": "1", "PATH": "/bin"})
    assert env["XDG_CONFIG_HOME"] == str((tmp_path / "rerun" / "config").resolve())
    assert env["XDG_DATA_HOME"].startswith(str(tmp_path)) and "FORCE_RERUN_ANALYTICS" not in env
    settings = json.loads((tmp_path / "rerun/config/rerun/analytics.json").read_text())
    assert settings["analytics_enabled"] is False


def test_a_run_recording_verifies_and_has_the_entity_tree(tmp_path: Path) -> None:
    scenario = catalog.get("left-turn")
    target = scenario.targets[0].id
    planner = [
        {
            "participant": target,
            "t": 1.8e9 + k * 0.1,
            "plan_xy": [[0.0, 0.0], [1.0, 2.0]],
            "predicted_pet_s": 1.5,
            "cycle_ms": 2.0,
            "strategy": "baseline",
        }
        for k in range(20)
    ]
    path = write_run_recording(
        _telemetry(scenario), scenario, tmp_path / "runs" / "12.rrd", planner=planner
    )
    assert path.stat().st_size > 10_000
    assert [p.name for p in path.parent.iterdir()] == ["12.rrd"]  # no partial file left
    home = tmp_path / "rerun"
    verify_rrd(path, home)
    entities = rrd_entities(path, home)
    vut = scenario.vut.id
    for expected in (
        "world/vut",
        f"world/targets/{target}",
        "world/map/road/0",
        "world/map/lanes/solid",
        f"world/conflict/{target}",
        f"world/paths/{vut}",
        f"world/plans/{target}",
        f"planner/predicted_pet_s/{target}",
        "planner/strategy",
        f"plots/speed_mps/{vut}",
        f"links/latency_ms/{target}",
    ):
        assert expected in entities, (expected, sorted(entities))
    # Nothing but the disabled configuration: no queued analytics events.
    assert not list((home / "data").rglob("*.json"))


def test_a_broken_file_fails_verification(tmp_path: Path) -> None:
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"RRF2" + b"\0" * 100)
    with pytest.raises(RuntimeError, match="verify"):
        verify_rrd(bad, tmp_path / "rerun")


@dataclass
class RecordingSeen:
    """One recording of a ``.rrd`` file, as the SDK's reader sees it."""

    name: str | None
    entities: set[str]
    timelines: set[str]


NAME = "RecordingInfo:name"


def rrd_recordings(path: Path) -> dict[str, RecordingSeen]:
    """Recording id -> its name (the last ``RecordingInfo:name``), entity paths (without the
    leading slash) and timelines, read with ``rerun.chunk.RrdReader``."""
    from rerun.chunk import RrdReader

    out: dict[str, RecordingSeen] = {}
    with warnings.catch_warnings():  # a downloaded stream has no footer: the reader says so
        warnings.simplefilter("ignore")
        reader = RrdReader(path)
        for store in reader.recordings():
            seen = out.setdefault(store.recording_id, RecordingSeen(None, set(), set()))
            for chunk in reader.stream(store=store):
                seen.entities.add(chunk.entity_path.lstrip("/"))
                seen.timelines.update(chunk.timeline_names)
                batch = chunk.to_record_batch()
                if chunk.entity_path == "/__properties" and NAME in batch.schema.names:
                    seen.name = batch.column(NAME).to_pylist()[-1][0]
    return out


def download_stream(url: str, home: Path, out: Path, *, seconds: float = 3.0) -> list[Path]:
    """A late viewer's copy of what the Rerun server at ``url`` holds (``rerun download``,
    which follows a live stream until it is stopped): the ``.rrd`` files it wrote."""
    out.mkdir(parents=True, exist_ok=True)
    with subprocess.Popen(
        [str(rerun_cli()), "download", url, "-o", str(out)],
        env=rerun_env(home),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    ) as download:
        try:
            download.wait(timeout=seconds)
        except subprocess.TimeoutExpired:
            download.terminate()
    return sorted(out.glob("*.rrd"))


def stream_entities(url: str, home: Path, out: Path, *, seconds: float = 3.0) -> set[str]:
    """Entity paths a Rerun server at ``url`` holds (``download_stream``), as ``rrd stats``
    lists them."""
    rrds = download_stream(url, home, out, seconds=seconds)
    return set().union(*(rrd_entities(rrd, home) for rrd in rrds))


def test_live_stream_goes_to_a_loopback_server_and_its_web_viewer(tmp_path: Path) -> None:
    grpc_port, web_port = free_port(), free_port()
    home = tmp_path / "rerun"
    server = RerunServer(home, grpc_port=grpc_port, web_viewer_port=web_port)
    server.start()
    try:
        assert listening_addresses(grpc_port) == {"127.0.0.1"}
        assert listening_addresses(web_port) == {"127.0.0.1"}
        assert server.web_url is not None
        with urllib.request.urlopen(server.web_url, timeout=10) as response:
            assert response.status == 200
        scenario = catalog.get("left-turn")
        live = LiveRecording(scenario, connect_url=server.url, run_id=3)
        for k in range(50):
            state = StateMsg(
                participant="vut",
                seq=k,
                t=1.8e9 + k * 0.05,
                x_m=k * 0.4,
                y_m=-60.0,
                yaw_rad=1.57,
                speed_mps=8.0,
                accel_mps2=0.0,
            )
            live.log_state(state, state.t + 0.01)
        for run_id, target in ((3, "t1"), (4, "t9")):  # run 4's output is not this run's
            plan = PlannerMsg(
                participant=target,
                seq=0,
                t=1.8e9,
                run_id=run_id,
                plan_xy=[(0.0, 0.0), (1.0, 1.0)],
                predicted_pet_s=1.2,
                strategy="yield",
            )
            live.log_planner(plan)
        live.close()
        entities = stream_entities(server.url, home, tmp_path / "download")
    finally:
        server.stop()
    assert not listening_addresses(grpc_port)
    for expected in (
        "world/vut",
        "world/targets/t1",
        "world/map/road/0",
        "world/plans/t1",
        "planner/predicted_pet_s/t1",
        "planner/strategy",
        "plots/speed_mps/vut",
        "links/latency_ms/vut",
    ):
        assert expected in entities, (expected, sorted(entities))
    assert "world/plans/t9" not in entities
