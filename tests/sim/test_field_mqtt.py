"""The simulated field in real time over a real MQTT broker."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from mqtt_bridge.client import MqttLink
from sim.field import run
from sim.transport import Impairment
from tests.sim.helpers import Cloud

pytestmark = pytest.mark.broker


@contextlib.contextmanager
def running_field(mqtt_url: str, field_id: str, **options: object) -> Iterator[Cloud]:
    """sim.field.run in a thread, and a cloud-side client that has seen every status."""
    link = MqttLink(mqtt_url, client_id="test-cloud").connect()
    cloud = Cloud(link, field_id)
    stop = threading.Event()
    errors: list[BaseException] = []

    def target() -> None:
        try:
            run(
                mqtt_url=mqtt_url,
                field_id=field_id,
                scenario_key="left-turn",
                vut="nominal",
                stop=stop,
                **options,
            )  # type: ignore[arg-type]
        except BaseException as exc:  # surfaced below
            errors.append(exc)

    thread = threading.Thread(target=target, name="sim-field", daemon=True)
    thread.start()
    try:
        assert wait_for(lambda: {"vut", "t1"} <= set(cloud.status), 15.0), errors
        yield cloud
    finally:
        stop.set()
        thread.join(timeout=10.0)
        link.close()
    assert not errors, errors
    assert not thread.is_alive()


@pytest.fixture
def live(mqtt_url: str, field_id: str) -> Iterator[Cloud]:
    with running_field(mqtt_url, field_id) as cloud:
        yield cloud


def wait_for(condition, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.02)
    return condition()


def control(cloud: Cloud, pid: str, action: str, **kw):
    cmd_id = cloud.control(pid, action, time.time(), **kw)
    assert wait_for(lambda: cmd_id in cloud.acks), f"no ack for {action} to {pid}"
    return cloud.acks[cmd_id]


def test_states_at_20_hz_and_commands(live: Cloud):
    cloud = live
    assert cloud.status["vut"].mode == "ready" and cloud.status["t1"].ready
    counts0 = {pid: len(cloud.states[pid]) for pid in ("vut", "t1")}
    time.sleep(3.0)
    for pid in ("vut", "t1"):
        window = cloud.states[pid][counts0[pid] :]
        span = window[-1][0].t - window[0][0].t
        rate = (len(window) - 1) / span
        assert rate >= 19.0, f"{pid}: {rate:.1f} Hz"
        seqs = [m.seq for m, _ in window]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)

    # start: VUT drives off; the target without trajectories trips its watchdog
    assert control(cloud, "vut", "start", cruise_speed_mps=8.0).ok
    assert control(cloud, "t1", "start").ok
    assert wait_for(lambda: cloud.latest("vut").speed_mps > 1.0, 5.0)
    assert wait_for(lambda: cloud.status["t1"].watchdog == "tripped", 2.0)
    assert not control(cloud, "t1", "start").ok

    # stop: controlled stop to "stopped"; estop latches
    assert control(cloud, "vut", "stop").ok
    assert wait_for(lambda: cloud.status["vut"].mode == "stopped", 8.0)
    assert control(cloud, "vut", "estop").ok
    assert wait_for(lambda: cloud.status["vut"].mode == "estopped", 1.0)

    # reset: back at the start pose, ready, and startable again
    pose = cloud.states["vut"][0][0]
    assert control(cloud, "vut", "reset", place=True, pose=(pose.x_m, pose.y_m, pose.yaw_rad)).ok
    assert control(cloud, "t1", "reset", place=True).ok
    assert wait_for(lambda: cloud.status["vut"].ready and cloud.status["t1"].ready, 2.0)
    time.sleep(0.15)
    st = cloud.latest("vut")
    assert (st.x_m, st.y_m, st.speed_mps) == pytest.approx((pose.x_m, pose.y_m, 0.0), abs=1e-6)
    assert cloud.status["t1"].watchdog == "ok"


def test_offline_status_after_shutdown(mqtt_url: str, field_id: str):
    with running_field(mqtt_url, field_id) as cloud:
        assert cloud.status["t1"].online
    assert wait_for(lambda: not cloud.status["t1"].online, 2.0)


def test_injected_latency_shows_over_mqtt(mqtt_url: str, field_id: str):
    imp = Impairment(mean_latency_s=0.1, jitter_s=0.02)
    with running_field(mqtt_url, field_id, impairment=imp) as cloud:
        n0 = len(cloud.states["t1"])
        time.sleep(2.0)
        window = cloud.states["t1"][n0:]
    latency = np.array([t_recv - m.t for m, t_recv in window])
    assert len(latency) >= 35
    # the broker and the loopback add a few milliseconds to the injected 100 ms
    assert 0.095 <= latency.mean() <= 0.13
