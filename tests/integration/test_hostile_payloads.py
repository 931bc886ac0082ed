"""Hostile payloads from a participant's own account stop nothing, on the whole stack (issue 13,
items 1, 2 and 7).

As ``t1`` (its MQTT account on the authenticated broker `up` starts) a client publishes lax-typed
states and then the 40 KB bracket bomb, retained, QoS 1, on ``t1``'s state topic.  The bomb once
killed the paho thread of the API (``connected`` stayed true, and after 20 unacknowledged QoS 1
messages no e-stop left) and of the worker (every later run aborted: "no state for 538 ms"),
and the lax states were recorded as valid.  Expected now:

(a) the API's links are alive, and an e-stop through ``POST /api/field/estop`` reaches every
    participant's ``cmd`` topic, 25 times in a row (more than paho's 20 in flight);
(b) a run started while the bomb is retained completes;
(c) the bridge and the live feed count the garbage as rejected and go on recording and
    streaming t1's valid states; no lax state is recorded.
"""

from __future__ import annotations

import json
import re
import threading
import time
from pathlib import Path

import psycopg
import pytest

from mqtt_bridge import access
from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import ControlMsg, Message
from mqtt_bridge.topics import Topic, all_participants, participant_topic
from tests.stack import Stack, running_stack

pytestmark = [pytest.mark.database, pytest.mark.broker, pytest.mark.slow]

BOMB = b"[" * 20000 + b"]" * 20000
ESTOPS = 25
MARK_X_M = 1e5
"""Where every garbage state claims to be (x_m): a recorded row there is a lax state let in."""
LAX = ({"x_m": str(MARK_X_M)}, {"seq": True}, {"v": True}, {"seq": 5.0}, {"fix": 3})


class EstopWatch:
    """Every ``estop`` control on any participant's ``cmd`` topic, seen with the API's account."""

    def __init__(self, url: str, account: access.Account, field_id: str) -> None:
        self._lock = threading.Lock()
        self.cmd_ids: dict[str, set[str]] = {}
        self.link = MqttLink(
            url, client_id="test-estop-watch", username=account.username, password=account.password
        )
        self.link.subscribe(all_participants(field_id, "cmd"), self._on, qos=1)

    def _on(self, topic: Topic, message: Message, received: float) -> None:
        if isinstance(message, ControlMsg) and message.action == "estop":
            with self._lock:
                self.cmd_ids.setdefault(message.participant, set()).add(message.cmd_id)

    def count(self, participant: str) -> int:
        with self._lock:
            return len(self.cmd_ids.get(participant, ()))


def _accounts(workdir: Path, field_id: str) -> dict[str, access.Account]:
    path = workdir / "data" / "mqtt" / f"credentials-{field_id}.json"
    return {a.username: a for a in access.read_credentials(path)}


def _participants(stack: Stack) -> dict[str, dict]:
    return {p["id"]: p for p in stack.get("/api/field")["participants"]}


def _live_rejected(stack: Stack) -> int:
    (live,) = [s for s in stack.get("/api/field")["services"] if s["id"] == "live"]
    found = re.search(r"rejected (\d+)", live["detail"])
    assert found and live["online"], live
    return int(found.group(1))


def test_hostile_payloads_from_a_participant_stop_nothing(
    database_url: str, field_id: str, tmp_path: Path
) -> None:
    with running_stack(
        database_url=database_url, mqtt_url=None, field_id=field_id, workdir=tmp_path
    ) as stack:
        url = re.search(r"embedded MQTT broker on (mqtt://\S+)", stack.log.read_text())
        assert url, stack.tail()
        accounts = _accounts(tmp_path, field_id)
        stack.wait_for(
            "every participant to be fresh",
            lambda: (
                all(
                    p["age_s"] is not None and p["age_s"] < 0.5
                    for p in _participants(stack).values()
                )
                and len(_participants(stack)) >= 2
            ),
        )
        participants = sorted(_participants(stack))
        watch = EstopWatch(url.group(1), accounts["cloud-api"], field_id)
        watch.link.connect()
        t1 = accounts["t1"]
        hostile = MqttLink(
            url.group(1), client_id="hostile-t1", username=t1.username, password=t1.password
        ).connect()
        state_topic = participant_topic(field_id, "t1", "state")
        try:
            rejected_before = _live_rejected(stack)
            valid = {
                "v": 1,
                "type": "state",
                "participant": "t1",
                "seq": 0,
                "t": time.time(),
                "x_m": MARK_X_M,
                "y_m": 0.0,
                "yaw_rad": 0.0,
                "speed_mps": 0.0,
                "accel_mps2": 0.0,
            }
            garbage_at = time.time()
            for change in LAX:
                hostile.publish_raw(
                    state_topic, json.dumps({**valid, **change, "t": time.time()}).encode(), qos=1
                )
            hostile.publish_raw(state_topic, BOMB, qos=1, retain=True)
            # (c) the live feed counts all of it as rejected and streams t1 on.
            stack.wait_for(
                "the live feed to reject the garbage",
                lambda: _live_rejected(stack) >= rejected_before + len(LAX) + 1,
                timeout_s=10,
            )
            time.sleep(1.0)
            assert _participants(stack)["t1"]["age_s"] < 0.5, "t1's states still stream"

            # (a) the API's links are alive (a PUBACK within 1 s, paho's thread running) ...
            services = {s["id"]: s for s in stack.get("/api/field")["services"]}
            for name in ("api-link", "estop-link"):
                assert services[name]["online"] and services[name]["healthy"], services[name]
                assert " 0 liveness failures" in services[name]["detail"], services[name]
            # ... and e-stop after e-stop reaches every participant.
            for k in range(ESTOPS):
                reply = stack.post("/api/field/estop")
                assert reply["participants"], reply
                stack.wait_for(
                    f"e-stop {k + 1} on every cmd topic",
                    lambda k=k: all(watch.count(p) >= k + 1 for p in participants),
                    timeout_s=5,
                )
                stack.wait_for(
                    f"e-stop {k + 1} confirmed",
                    lambda: (stack.get("/api/field").get("estop") or {}).get("confirmed"),
                    timeout_s=5,
                )
                stack.post("/api/field/reset")
            assert all(watch.count(p) >= ESTOPS for p in participants)
            stack.post("/api/field/confirm")

            # (b) a run started while the bomb is retained (its worker receives it first)
            # completes.
            run_id = stack.start_when_armed()
            done = stack.wait_run_end(run_id)
            assert done["state"] == "completed", (done["abort_reason"], stack.tail())
        finally:
            hostile.publish_raw(state_topic, b"", qos=1, retain=True)  # clear the retained bomb
            hostile.close()
            watch.link.close()
        log = stack.log.read_text()
        assert not re.search(r"Exception in thread|RecursionError", log), stack.tail(200)
        assert re.search(rf"\[bridge\].*rejected message on {re.escape(state_topic)} ", log)
        # The run's worker subscribed after the bomb was retained: it got it first, and drove on.
        assert re.search(
            rf"\[worker\].*rejected message on {re.escape(state_topic)} .*nests deeper", log
        ), stack.tail(100)
        bridge_rejected = re.findall(r"\[bridge\] .*received \d+, .* rejected (\d+),", log)
        assert bridge_rejected and int(bridge_rejected[-1]) >= len(LAX) + 1, stack.tail(100)

    # (c) the bridge recorded t1's valid states throughout, and none of the lax ones.
    with psycopg.connect(database_url) as conn:
        rows = conn.execute(
            "select t_sent, x_m from telemetry where field_id = %s and participant = 't1'"
            " and t_sent > %s order by t_sent",
            (field_id, garbage_at - 1.0),
        ).fetchall()
    assert rows and rows[-1][0] > garbage_at + 10.0, "t1 recorded long after the garbage"
    assert all(x != MARK_X_M for _, x in rows), "a lax state was recorded"
