"""One participant's link drops mid-run and comes back, on the whole stack.

Target t1's connection is cut for 2.5 s by a proxy between the stack and the broker (a radio
outage under a TCP connection that survives it: what t1 sends meanwhile arrives in a burst
afterwards).  Expected: t1's own watchdog stops it; the worker aborts the run naming t1;
every state t1 sent reaches the database; t1 is fresh again; the next run arms and completes.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import psycopg
import pytest

from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import Message, StateMsg, StatusMsg
from mqtt_bridge.topics import Topic, participant_topic
from tests.netcut import FreezingProxy
from tests.stack import running_stack

pytestmark = [pytest.mark.database, pytest.mark.broker, pytest.mark.slow]
OUTAGE_S = 2.5


class Observer:
    """t1 as the broker sees it, on a connection of its own that nothing cuts."""

    def __init__(self, mqtt_url: str, field_id: str) -> None:
        self.states: list[StateMsg] = []
        self.statuses: list[StatusMsg] = []
        self._lock = threading.Lock()
        self.link = MqttLink(mqtt_url, client_id="link-drop-observer")
        self.link.subscribe(participant_topic(field_id, "t1", "state"), self._on)
        self.link.subscribe(participant_topic(field_id, "t1", "status"), self._on, qos=1)

    def _on(self, topic: Topic, message: Message, received: float) -> None:
        with self._lock:
            if isinstance(message, StateMsg):
                self.states.append(message)
            elif isinstance(message, StatusMsg):
                self.statuses.append(message)

    def speed(self) -> float:
        with self._lock:
            return self.states[-1].speed_mps if self.states else 0.0


def test_one_targets_link_drops_and_returns(
    database_url: str, mqtt_url: str, field_id: str, tmp_path: Path
) -> None:
    proxy = FreezingProxy(mqtt_url).start()
    observer = Observer(mqtt_url, field_id)
    observer.link.connect()
    try:
        with running_stack(
            database_url=database_url, mqtt_url=proxy.url, field_id=field_id, workdir=tmp_path
        ) as stack:
            run_id = stack.start_when_armed()
            stack.wait_for("t1 to drive", lambda: observer.speed() > 1.0, timeout_s=30)
            cut_at = time.time()
            proxy.freeze(f"sim-{field_id}-t1-", OUTAGE_S)
            back_at = cut_at + OUTAGE_S

            run = stack.wait_run_end(run_id, timeout_s=30)
            assert run["state"] == "aborted"
            assert run["abort_reason"].startswith("t1: no state for"), run["abort_reason"]
            assert run["ended_at"] < back_at, "aborted while t1 was still cut off"

            # What t1 did while cut off arrives once the link is back.
            stack.wait_for(
                "t1's held-up states",
                lambda: observer.states and observer.states[-1].t > back_at + 0.5,
                timeout_s=15,
            )
            outage = [s for s in observer.states if cut_at <= s.t < back_at]
            tripped = [s.t for s in observer.statuses if s.watchdog == "tripped" and s.t >= cut_at]
            assert tripped and tripped[0] - cut_at < 0.3 + 0.2, "its watchdog tripped"
            at_rest = [s.t for s in outage if abs(s.speed_mps) < 0.05]
            assert at_rest, "t1 stopped by itself before anything could reach it again"

            # Nothing t1 sent was lost: at the broker, and in the database.
            seqs = [s.seq for s in observer.states if cut_at - 1.0 <= s.t < back_at + 0.5]
            assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "no gap at the broker"
            assert len(outage) >= 19 * OUTAGE_S
            stack.wait_for(
                "t1 fresh again",
                lambda: any(
                    p["id"] == "t1" and p["online"] and p["age_s"] is not None and p["age_s"] < 0.5
                    for p in stack.get("/api/field")["participants"]
                ),
                timeout_s=15,
            )
            t1 = next(p for p in stack.get("/api/field")["participants"] if p["id"] == "t1")
            assert t1["clock_offset_s"] is not None and abs(t1["clock_offset_s"]) < 0.5

            # The field recovers: a next run completes.  A run that a stall of the loaded test
            # machine (any link silent for 500 ms, everything here goes through the proxy in
            # this process) aborts may be followed by one more, but no other abort is excused.
            done = stack.wait_run_end(stack.start_when_armed())
            if done["state"] == "aborted" and "no state for" in (done["abort_reason"] or ""):
                done = stack.wait_run_end(stack.start_when_armed())
            assert done["state"] == "completed", done["abort_reason"]
    finally:
        observer.link.close()
        proxy.close()

    with psycopg.connect(database_url) as conn:
        stored = [
            r[0]
            for r in conn.execute(
                "select seq from telemetry where field_id = %s and participant = 't1' and "
                "t_sent >= %s and t_sent < %s order by seq",
                (field_id, cut_at - 1.0, back_at + 0.5),
            ).fetchall()
        ]
    assert stored == seqs, "the bridge persisted every state of t1 the broker saw"
    assert np.all(np.diff(stored) == 1)
