"""Restarts under `up`.  A bridge killed mid-run loses no telemetry (issue 13, item 5): its
session with the broker is persistent and acknowledged only after commit, so the restarted bridge
gets from the broker what the dead one had not stored, and stores what it had stored already only
once.  A killed embedded broker is restarted like any other child, and everyone comes back."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections import defaultdict
from pathlib import Path

import psutil
import psycopg
import pytest

from db.session import libpq_url
from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import Message, StateMsg
from mqtt_bridge.topics import Topic, all_participants
from tests.stack import Stack, running_stack

pytestmark = [pytest.mark.database, pytest.mark.broker, pytest.mark.slow]


def _bridge(stack: Stack) -> psutil.Process:
    for child in psutil.Process(stack.process.pid).children(recursive=True):
        if "bridge" in child.cmdline():
            return child
    raise AssertionError(f"no bridge under `troublemaker up`\n{stack.tail()}")


def _bridge_healthy(stack: Stack) -> bool:
    return any(s["id"] == "bridge" and s["healthy"] for s in stack.get("/api/field")["services"])


def test_bridge_killed_mid_run_loses_no_state(
    database_url: str, mqtt_url: str, field_id: str, tmp_path: Path
) -> None:
    seen: dict[str, set[int]] = defaultdict(set)
    lock = threading.Lock()

    def observe(topic: Topic, message: Message, received: float) -> None:
        if isinstance(message, StateMsg):
            with lock:
                seen[message.participant].add(message.seq)

    # What reached the broker, as a second subscriber of every state saw it.
    observer = MqttLink(mqtt_url, client_id="bridge-restart-observer")
    observer.subscribe(all_participants(field_id, "state"), observe, qos=1)
    with running_stack(
        database_url=database_url, mqtt_url=mqtt_url, field_id=field_id, workdir=tmp_path
    ) as stack:
        stack.wait_for("the bridge to report", lambda: _bridge_healthy(stack))
        stack.start_when_armed()
        stack.wait_for(
            "the run to drive",
            lambda: any(p["mode"] == "running" for p in stack.get("/api/field")["participants"]),
        )
        observer.connect()
        time.sleep(2.0)
        old = _bridge(stack)
        os.kill(old.pid, signal.SIGKILL)
        stack.wait_for(
            "up to restart the bridge",
            lambda: "bridge exited with code -9; restarting it" in stack.log.read_text(),
            timeout_s=15,
        )
        stack.wait_for("the new bridge to report", lambda: _bridge_healthy(stack), timeout_s=30)
        time.sleep(2.0)
        observer.close()
        assert _bridge(stack).pid != old.pid
    # `up` has stopped the field first and the bridge last: it has written what it had.

    with psycopg.connect(libpq_url(database_url)) as conn:
        rows = conn.execute(
            "select participant, seq from telemetry where field_id = %s order by participant, seq",
            (field_id,),
        ).fetchall()
    stored: dict[str, list[int]] = defaultdict(list)
    for participant, seq in rows:
        stored[participant].append(seq)
    assert seen and set(seen) == set(stored)
    for participant, seqs in stored.items():
        assert len(seqs) == len(set(seqs)), f"{participant}: a state stored twice"
        assert seqs == list(range(seqs[0], seqs[-1] + 1)), f"{participant}: a gap in seq"
        missing = seen[participant] - set(seqs)
        assert not missing, f"{participant}: {len(missing)} states reached the broker, not the db"
        # The observer listened for 2 s before the kill and 2 s after the restart.
        assert len(seen[participant]) > 20 * 4


def test_up_restarts_its_broker(database_url: str, field_id: str, tmp_path: Path) -> None:
    with running_stack(
        database_url=database_url, mqtt_url=None, field_id=field_id, workdir=tmp_path
    ) as stack:
        stack.wait_for("the bridge to report", lambda: _bridge_healthy(stack))
        (broker,) = (
            child
            for child in psutil.Process(stack.process.pid).children(recursive=True)
            if "mosquitto" in child.name()
        )
        os.kill(broker.pid, signal.SIGKILL)
        stack.wait_for(
            "up to restart the broker",
            lambda: "broker exited with code -9; restarting it" in stack.log.read_text(),
            timeout_s=15,
        )
        # Every process reconnects on its own: the field arms a run again.
        stack.wait_armed(stack.schedule())
        assert stack.process.poll() is None
