import threading
import time

import psycopg
import pytest

from benchmarks.bridge import run_bridge_bench
from db.session import libpq_url
from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import StateMsg
from mqtt_bridge.topics import participant_topic
from recorder.recorder import Recorder, run_bridge


@pytest.mark.database
@pytest.mark.broker
def test_run_bridge_records_until_stopped(database_url: str, mqtt_url: str, field_id: str) -> None:
    stop, started = threading.Event(), threading.Event()
    recorder = Recorder(database_url, field_id)
    thread = threading.Thread(
        target=run_bridge,
        args=(recorder,),
        kwargs={"mqtt_url": mqtt_url, "stop": stop, "on_started": started.set},
    )
    thread.start()
    assert started.wait(10)
    pub = MqttLink(mqtt_url, client_id="test-pub").connect()
    for seq in range(30):
        state = StateMsg(
            participant="vut",
            seq=seq,
            t=time.time(),
            x_m=0,
            y_m=0,
            yaw_rad=0,
            speed_mps=0,
            accel_mps2=0,
        )
        pub.publish(participant_topic(field_id, "vut", "state"), state, qos=1)
    time.sleep(0.5)
    pub.close()
    stop.set()
    thread.join(20)
    assert recorder.snapshot()["persisted"] == 30
    with psycopg.connect(libpq_url(database_url)) as conn:
        assert conn.execute("select count(*) from telemetry").fetchone() == (30,)


@pytest.mark.database
@pytest.mark.broker
@pytest.mark.slow
def test_the_benchmark_runs_small(postgres_server_url: str, mqtt_url: str) -> None:
    result = run_bridge_bench(
        participants=20,
        seconds=2.0,
        mqtt_url=mqtt_url,
        database_url=postgres_server_url,
        search=False,
    )
    for key in (
        "participants",
        "messages_sent",
        "messages_persisted",
        "lost",
        "db_lag_ms",
        "stream_lag_ms",
        "max_sustained_msgs_per_s",
        "bare_subscriber_msgs_per_s",
    ):
        assert key in result
    assert result["messages_sent"] == 20 * 2 * 20
    assert result["lost"] == 0 and result["messages_persisted"] == result["messages_sent"]
    assert result["db_lag_ms"]["p99"] is not None and result["stream_lag_ms"]["count"] > 0
