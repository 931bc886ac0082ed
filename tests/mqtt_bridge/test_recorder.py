import time

import psycopg
import pytest

from db.session import libpq_url
from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import AckMsg, StateMsg
from mqtt_bridge.recorder import Recorder
from mqtt_bridge.topics import Topic, participant_topic


def _state(pid: str, seq: int) -> StateMsg:
    return StateMsg(
        participant=pid,
        seq=seq,
        t=1.7e9 + seq * 0.05,
        x_m=seq,
        y_m=0,
        yaw_rad=0,
        speed_mps=1,
        accel_mps2=0,
    )


def _count(url: str, table: str) -> int:
    with psycopg.connect(libpq_url(url)) as conn:
        row = conn.execute(f"select count(*) from {table}").fetchone()
    assert row is not None
    return int(row[0])


@pytest.mark.database
def test_buffers_while_the_database_is_away_and_loses_nothing(database_url: str) -> None:
    recorder = Recorder("postgresql://nobody@127.0.0.1:9/none", "field1")
    topic = Topic(field="field1", participant="vut", channel="state")
    for seq in range(500):
        recorder.on_message(topic, _state("vut", seq), time.time())
    ack = AckMsg(participant="vut", seq=1, t=1.7e9, cmd_id="c1", ok=True)
    recorder.on_message(Topic(field="field1", participant="vut", channel="ack"), ack, time.time())
    assert recorder.flush() == 0
    assert recorder.backlog == 501 and recorder.stats.flush_failures == 1
    assert recorder.stats.last_error

    recorder._url = libpq_url(database_url)  # the database is back
    assert recorder.flush() == 501
    recorder.close()
    assert recorder.backlog == 0
    assert _count(database_url, "telemetry") == 500
    assert _count(database_url, "commands") == 1
    with psycopg.connect(libpq_url(database_url)) as conn:
        seqs = [r[0] for r in conn.execute("select seq from telemetry order by seq").fetchall()]
    assert seqs == list(range(500))


def test_memory_bound_drops_oldest_and_counts() -> None:
    recorder = Recorder("postgresql://nobody@127.0.0.1:9/none", "field1", max_buffered=100)
    topic = Topic(field="field1", participant="vut", channel="state")
    for seq in range(150):
        recorder.on_message(topic, _state("vut", seq), time.time())
    assert recorder.backlog == 100 and recorder.stats.dropped == 50


@pytest.mark.database
@pytest.mark.broker
def test_records_every_state_from_the_broker(
    database_url: str, mqtt_url: str, field_id: str
) -> None:
    recorder = Recorder(database_url, field_id)
    sub = MqttLink(mqtt_url, client_id="test-recorder")
    recorder.attach(sub)
    sub.connect()
    pub = MqttLink(mqtt_url, client_id="test-pub").connect()
    try:
        for seq in range(200):
            pub.publish(participant_topic(field_id, "t1", "state"), _state("t1", seq), qos=1)
        pub.publish_raw(participant_topic(field_id, "t1", "state"), b"{broken", qos=1)
        deadline = time.monotonic() + 10
        while recorder.stats.received < 200 and time.monotonic() < deadline:
            time.sleep(0.05)
        recorder.flush()
    finally:
        recorder.close()
        pub.close()
        sub.close()
    assert _count(database_url, "telemetry") == 200
    assert sub.rejected == 1
