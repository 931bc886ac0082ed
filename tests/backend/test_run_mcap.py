"""A run's MCAP download (``/api/runs/{id}/recording.mcap``), built from what Postgres holds and
read back with the ``mcap`` reader: every channel has its Foxglove schema, every message
decodes, the timestamps are the run's samples', and the counts are the recorded telemetry's."""

from __future__ import annotations

import io
import math
import time
from collections import Counter

import pytest
from fastapi.testclient import TestClient
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from config.settings import Settings
from db.models import CommandRecord, Run, TelemetrySample
from db.session import session_scope
from tests.backend.conftest import login
from tests.backend.test_site import SITE

pytestmark = [pytest.mark.database, pytest.mark.broker]

SAMPLES = 40
PLANS = 10


def _record_a_run(database_url: str, field_id: str, run_id: int, t0: float) -> None:
    """The run completed between t0 and t0 + 2 s on SITE, with 20 Hz states of vut and t1
    (and one sample of each outside the run, which the file must leave out) and 5 Hz planner
    output for t1, as the bridge persists them."""
    with session_scope(database_url) as session:
        run = session.get(Run, run_id)
        assert run is not None
        run.state, run.queue_position = "completed", None
        run.started_at, run.ended_at = t0, t0 + SAMPLES * 0.05
        run.site = SITE
        run.result = {"signed_pet_s": 1.0, "min_pet_s": 1.0}
        for pid, y in (("vut", -60.0), ("t1", 40.0)):
            for i in range(-1, SAMPLES + 1):  # -1 and SAMPLES: before and after the run
                t = t0 + i * 0.05 + (0.0 if 0 <= i < SAMPLES else 0.2 * (1 if i > 0 else -1))
                session.add(
                    TelemetrySample(
                        field_id=field_id,
                        participant=pid,
                        seq=i + 1,
                        t_sent=t,
                        t_recv=t + 0.012,
                        x_m=0.4 * i,
                        y_m=y,
                        yaw_rad=math.pi / 2,
                        speed_mps=8.0 + 0.1 * i,
                        accel_mps2=0.5,
                        fix="rtk_fixed",
                    )
                )
        for i in range(PLANS):
            t = t0 + i * 0.2
            session.add(
                CommandRecord(
                    field_id=field_id,
                    participant="t1",
                    channel="planner",
                    kind="planner",
                    run_id=run_id,
                    seq=i,
                    t_sent=t,
                    t_recv=t + 0.01,
                    payload={
                        "type": "planner",
                        "participant": "t1",
                        "run_id": run_id,
                        "t": t,
                        "plan_xy": [[0.0, 40.0 - k] for k in range(5)],
                        "predicted_pet_s": 1.5 - 0.1 * i,
                        "cycle_ms": 3.0,
                        "strategy": "rush" if i < 5 else "yield",
                    },
                )
            )


def test_the_mcap_of_a_run_reads_back_as_the_recorded_telemetry(
    client: TestClient, settings: Settings
) -> None:
    assert settings.database_url
    headers = login(client)
    run_id = client.post(
        "/api/runs",
        headers=headers,
        json={"scenario_key": "left-turn", "method": "troublemaker", "params": {}},
    ).json()["id"]
    early = client.get(f"/api/runs/{run_id}/recording.mcap", headers=headers)
    assert early.status_code == 409 and "once it has ended" in early.json()["detail"]
    t0 = time.time() - 600
    _record_a_run(settings.database_url, settings.field_id, run_id, t0)

    response = client.get(f"/api/runs/{run_id}/recording.mcap", headers=headers)
    assert response.status_code == 200
    assert f"run-{run_id}.mcap" in response.headers["content-disposition"]
    telemetry = client.get(f"/api/runs/{run_id}/telemetry", headers=headers).json()
    samples = {pid: s["t"] for pid, s in telemetry["participants"].items()}
    assert {pid: len(t) for pid, t in samples.items()} == {"vut": SAMPLES, "t1": SAMPLES}

    reader = make_reader(io.BytesIO(response.content), decoder_factories=[DecoderFactory()])
    summary = reader.get_summary()
    assert summary is not None
    schemas = {
        channel.topic: summary.schemas[channel.schema_id] for channel in summary.channels.values()
    }
    expected = {
        "/map": "foxglove.SceneUpdate",
        "/vehicles": "foxglove.SceneUpdate",
        "/tf": "foxglove.FrameTransform",
        "/planner/t1/plan": "foxglove.PosesInFrame",
        "/planner/t1/predicted_pet_s": "google.protobuf.DoubleValue",
        "/planner/t1/cycle_ms": "google.protobuf.DoubleValue",
        "/planner/strategy": "foxglove.Log",
    }
    for pid in samples:
        expected |= {
            f"/{pid}/pose": "foxglove.PoseInFrame",
            f"/{pid}/fix": "foxglove.LocationFix",
            f"/{pid}/speed_mps": "google.protobuf.DoubleValue",
            f"/{pid}/accel_mps2": "google.protobuf.DoubleValue",
            f"/{pid}/latency_ms": "google.protobuf.DoubleValue",
        }
    assert {topic: schema.name for topic, schema in schemas.items()} == expected
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == "protobuf" and schema.encoding == "protobuf"
        assert schema.data  # the FileDescriptorSet that lets a tool decode it

    counts: Counter[str] = Counter()
    times: dict[str, list[int]] = {}
    tf_children: Counter[str] = Counter()
    pets: list[float] = []
    for _schema, channel, message, decoded in reader.iter_decoded_messages():
        counts[channel.topic] += 1
        times.setdefault(channel.topic, []).append(message.log_time)
        assert message.publish_time == message.log_time
        if channel.topic == "/tf":
            assert decoded.parent_frame_id == "map"
            tf_children[decoded.child_frame_id] += 1
        elif channel.topic == "/planner/t1/predicted_pet_s":
            pets.append(decoded.value)
        elif channel.topic == "/map":
            ids = {e.id for e in decoded.entities}
            assert {"road/0", "lanes", "paths/vut", "paths/t1", "conflict/t1"} <= ids
        elif channel.topic == "/vut/fix":
            assert abs(decoded.latitude - SITE["origin"]["lat_deg"]) < 0.01  # type: ignore[index]
        elif channel.topic == "/planner/t1/plan":
            assert len(decoded.poses) == 5
    assert tf_children == {"vut": SAMPLES, "t1": SAMPLES}
    for pid, t in samples.items():
        ns = [round(s * 1e9) for s in t]
        for kind in ("pose", "fix", "speed_mps", "accel_mps2", "latency_ms"):
            assert counts[f"/{pid}/{kind}"] == SAMPLES
            assert times[f"/{pid}/{kind}"] == ns  # the samples' own times, in order
    for topic in ("/planner/t1/plan", "/planner/t1/predicted_pet_s", "/planner/strategy"):
        assert counts[topic] == PLANS
    assert pets == pytest.approx([1.5 - 0.1 * i for i in range(PLANS)])
    start, end = round(t0 * 1e9), round((t0 + SAMPLES * 0.05) * 1e9)
    assert times["/map"] == [start]
    assert all(start <= t <= end for ts in times.values() for t in ts)
    assert summary.statistics is not None
    assert summary.statistics.message_count == sum(counts.values())
