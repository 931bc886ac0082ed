import json
import time
from collections import deque

import psycopg
import pytest

from db.session import libpq_url
from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import AckMsg, ControlMsg, StateMsg, encode
from mqtt_bridge.topics import Topic, participant_topic
from recorder.recorder import COMMAND_COLUMNS, TELEMETRY_COLUMNS, Recorder
from tests.mqtt_bridge.helpers import wait_until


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
    sub = recorder.subscriber(mqtt_url).start()
    pub = MqttLink(mqtt_url, client_id="test-pub").connect()
    try:
        for seq in range(200):
            pub.publish(participant_topic(field_id, "t1", "state"), _state("t1", seq), qos=1)
        pub.publish_raw(participant_topic(field_id, "t1", "state"), b"{broken", qos=1)
        deadline = time.monotonic() + 10
        # The subscriber's messages are acknowledged (so the broker sends more) by flushes.
        while (
            recorder.stats.received < 200 or not recorder.stats.rejected
        ) and time.monotonic() < deadline:
            recorder.flush()
            time.sleep(0.05)
        recorder.flush()
    finally:
        sub.stop()
        recorder.close()
        pub.close()
    assert _count(database_url, "telemetry") == 200
    assert recorder.stats.rejected == 1


def test_raw_and_decoded_paths_make_the_same_rows() -> None:
    decoded = Recorder("postgresql://nobody@127.0.0.1:9/none", "field1")
    raw = Recorder("postgresql://nobody@127.0.0.1:9/none", "field1")
    topic = Topic(field="field1", participant="vut", channel="state")
    ack = AckMsg(participant="vut", seq=1, t=1.7e9, cmd_id="c1", ok=True)
    ack_topic = Topic(field="field1", participant="vut", channel="ack")
    for t, message in ((topic, _state("vut", 3)), (ack_topic, ack)):
        decoded.on_message(t, message, 1.8e9)
        raw.on_raw(str(t), encode(message), 1.8e9)
    assert list(decoded._states) == list(raw._states)
    assert list(decoded._commands) == list(raw._commands)
    raw.on_raw(str(topic), b'{"v":1}', 1.8e9)
    assert raw.stats.rejected == 1 and raw.backlog == 2


@pytest.mark.database
@pytest.mark.broker
def test_fast_path_records_states_commands_and_link_statistics(
    database_url: str, mqtt_url: str, field_id: str
) -> None:
    recorder = Recorder(database_url, field_id, stats_interval_s=0.0)
    sub = recorder.subscriber(mqtt_url).start()
    pub = MqttLink(mqtt_url, client_id="test-pub").connect()
    state_topic = participant_topic(field_id, "t1", "state")
    sent = [seq for seq in range(100) if not 50 <= seq < 55]  # five states lost on the way
    control = ControlMsg(participant="t1", seq=0, t=time.time(), cmd_id="c-9", action="stop")
    try:
        for seq in sent:
            pub.publish(state_topic, _state("t1", seq), qos=1)
        pub.publish(participant_topic(field_id, "t1", "cmd"), control, qos=1)
        time.sleep(0.05)
        ack = AckMsg(participant="t1", seq=0, t=time.time(), cmd_id="c-9", ok=True)
        pub.publish(participant_topic(field_id, "t1", "ack"), ack, qos=1)
        pub.publish_raw(state_topic, b"{broken", qos=1)
        wait_until(lambda: recorder.stats.received + recorder.stats.rejected >= len(sent) + 3)
        assert recorder.flush() == len(sent) + 2
    finally:
        recorder.close()
        pub.close()
        sub.stop()
    assert recorder.stats.rejected == 1
    (link,) = recorder.link_stats()
    assert link["participant"] == "t1"
    assert link["states"] == len(sent) and link["lost"] == 5 and link["last_seq"] == 99
    assert link["commands"] == 1 and link["acks"] == 1 and link["unacked"] == 0
    assert link["rtt_ms_last"] is not None and 0 < link["rtt_ms_last"] < 5000
    snapshot = recorder.snapshot()
    assert snapshot["persisted"] == len(sent) + 2 and snapshot["lost"] == 5
    assert snapshot["db_lag_ms"]["count"] == len(sent) + 2
    assert _count(database_url, "telemetry") == len(sent)
    with psycopg.connect(libpq_url(database_url)) as conn:
        kinds = conn.execute("select kind, cmd_id, payload from commands order by id").fetchall()
        stored = conn.execute("select participant, states, lost from link_stats").fetchall()
    assert [(k, c) for k, c, _ in kinds] == [("control", "c-9"), ("ack", "c-9")]
    assert kinds[0][2] == json.loads(encode(control))
    assert stored == [("t1", len(sent), 5)]


@pytest.mark.database
def test_runs_without_the_link_stats_table(database_url: str) -> None:
    with psycopg.connect(libpq_url(database_url), autocommit=True) as conn:
        conn.execute("drop table link_stats")  # an older schema, or a database of its own
    recorder = Recorder(database_url, "field1", stats_interval_s=0.0)
    topic = Topic(field="field1", participant="vut", channel="state")
    recorder.on_message(topic, _state("vut", 0), time.time())
    assert recorder.flush() == 1
    recorder.on_message(topic, _state("vut", 1), time.time())
    assert recorder.flush() == 1
    recorder.close()
    assert recorder.stats.flush_failures == 0 and _count(database_url, "telemetry") == 2


@pytest.mark.database
def test_large_backlog_goes_in_batches(database_url: str) -> None:
    recorder = Recorder(database_url, "field1", max_batch=1000)
    topic = Topic(field="field1", participant="vut", channel="state")
    for seq in range(3500):
        recorder.on_message(topic, _state("vut", seq), time.time())
    assert recorder.flush() == 3500
    recorder.close()
    assert _count(database_url, "telemetry") == 3500
    assert recorder.links.totals() == {"states": 3500, "lost": 0, "duplicates": 0, "restarts": 0}


def test_flushes_keep_their_rate_and_a_late_one_goes_at_once() -> None:
    recorder = Recorder("postgresql://nobody@127.0.0.1:9/none", "field1", flush_interval_s=0.2)
    assert 0.15 < recorder.flush_rate.delay() <= 0.2
    time.sleep(0.5)  # a flush (or the machine) ran over: the next one is due now
    assert recorder.flush_rate.delay() == 0.0
    # Then back on the rate, counted from the late one, not from the end of a flush.
    assert 0.15 < recorder.flush_rate.delay() <= 0.2


def test_rows_are_built_in_the_order_of_the_models_columns() -> None:
    recorder = Recorder("postgresql://nobody@127.0.0.1:9/none", "field1")
    state = _state("vut", 3)
    recorder.on_message(Topic(field="field1", participant="vut", channel="state"), state, 1.8e9)
    control = ControlMsg(participant="vut", seq=2, t=1.7e9, cmd_id="c1", action="start", run_id=7)
    recorder.on_message(Topic(field="field1", participant="vut", channel="cmd"), control, 1.8e9)
    assert dict(zip(TELEMETRY_COLUMNS, recorder._states[0], strict=True)) == {
        "field_id": "field1",
        "participant": "vut",
        "seq": 3,
        "t_sent": state.t,
        "t_recv": 1.8e9,
        "x_m": 3,
        "y_m": 0,
        "yaw_rad": 0,
        "speed_mps": 1,
        "accel_mps2": 0,
        "fix": state.fix,
    }
    command = dict(zip(COMMAND_COLUMNS, recorder._commands[0], strict=True))
    assert command["kind"] == "control" and command["cmd_id"] == "c1" and command["run_id"] == 7
    assert command["channel"] == "cmd" and command["seq"] == 2 and command["t_sent"] == 1.7e9
    assert command["payload"]["action"] == "start"


def _seqs(url: str, field_id: str) -> list[int]:
    with psycopg.connect(libpq_url(url)) as conn:
        rows = conn.execute(
            "select seq from telemetry where field_id = %s order by seq", (field_id,)
        ).fetchall()
    return [r[0] for r in rows]


@pytest.mark.database
@pytest.mark.broker
def test_a_bridge_that_dies_loses_nothing_that_reached_the_broker_and_stores_nothing_twice(
    database_url: str, mqtt_url: str, field_id: str
) -> None:
    """The bridge acknowledges a state only once it is committed: what it had received but not
    stored when it died, what it had stored but not yet acknowledged, and what arrived while
    it was away all come from the broker to the next bridge, and each is stored once."""
    state_topic = participant_topic(field_id, "t1", "state")
    pub = MqttLink(mqtt_url, client_id="test-pub").connect()
    first = Recorder(database_url, field_id)
    sub = first.subscriber(mqtt_url).start()
    try:
        for seq in range(100):
            pub.publish(state_topic, _state("t1", seq), qos=1)
        wait_until(lambda: first.stats.received == 100)
        assert first.flush() == 100  # stored and acknowledged
        for seq in range(100, 200):
            pub.publish(state_topic, _state("t1", seq), qos=1)
        wait_until(lambda: first.stats.received == 200)
        # The crash comes between the commit and the PUBACKs of 100-149 ...
        sub.acknowledge = lambda through: None  # type: ignore[method-assign]
        first._states = deque(list(first._states)[:50])
        assert first.flush() == 50
        # ... and before 150-199 were written.
        sub.stop()
        first.close()
        for seq in range(200, 250):  # while no bridge listens
            pub.publish(state_topic, _state("t1", seq), qos=1)
        time.sleep(0.3)
        assert _seqs(database_url, field_id) == list(range(150))

        second = Recorder(database_url, field_id)
        sub = second.subscriber(mqtt_url).start()
        wait_until(lambda: second.stats.received >= 150)
        time.sleep(0.2)
        assert second.flush() == 150
        second.close()
    finally:
        pub.close()
        sub.stop()
    assert _seqs(database_url, field_id) == list(range(250))
    assert second.stats.persisted == 150 and second.stats.already_stored == 50
