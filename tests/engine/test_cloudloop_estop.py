"""The worker's loop stops planning for a field that has stopped, on a real broker: a
participant that reports an e-stop ends the run, and an e-stop published for the run before
the loop subscribed (while the worker was still claiming it) is heard too."""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from engine.cloudloop import CloudLoop, Outcome
from mqtt_bridge.client import MqttLink
from mqtt_bridge.commands import Commander
from mqtt_bridge.protocol import StatusMsg
from mqtt_bridge.topics import participant_topic
from solver import catalog
from solver.closedloop import RunLoop

pytestmark = pytest.mark.broker


@pytest.fixture
def links(mqtt_url: str) -> Iterator[list[MqttLink]]:
    made: list[MqttLink] = []
    yield made
    for link in made:
        link.close()


def _cloud(mqtt_url: str, field_id: str, run_id: int, links: list[MqttLink]) -> CloudLoop:
    link = MqttLink(mqtt_url, client_id="worker-under-test")
    links.append(link)
    concrete = catalog.get("left-turn").concrete({})
    loop = RunLoop(concrete, method="baseline", t_start_s=time.time())
    cloud = CloudLoop(loop=loop, link=link, field_id=field_id, run_id=run_id, clock=time.time)
    cloud.attach()
    link.connect()
    cloud.start(cruise_speed_mps=None)
    return cloud


def _outcome(cloud: CloudLoop, timeout_s: float = 5.0) -> Outcome:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        outcome = cloud.cycle(time.time())
        if outcome is not None:
            return outcome
        time.sleep(0.05)
    raise AssertionError("the loop did not end")


def test_a_participant_reporting_an_estop_ends_the_run(
    mqtt_url: str, field_id: str, links: list[MqttLink]
) -> None:
    cloud = _cloud(mqtt_url, field_id, 7, links)
    t1 = MqttLink(mqtt_url, client_id="t1").connect()
    links.append(t1)
    t1.publish(
        participant_topic(field_id, "t1", "status"),
        StatusMsg(participant="t1", seq=1, t=time.time(), online=True, mode="estopped"),
        qos=1,
        retain=True,
    )
    outcome = _outcome(cloud)
    assert outcome.state == "aborted" and outcome.emergency
    assert outcome.reason == "t1 reports an emergency stop"


def test_an_estop_sent_before_the_worker_subscribed_is_heard(
    mqtt_url: str, field_id: str, links: list[MqttLink]
) -> None:
    api = MqttLink(mqtt_url, client_id="api").connect()
    links.append(api)
    Commander(api, field_id).run_control(3, "estop", reason="an older run's e-stop")
    Commander(api, field_id).run_control(8, "estop", reason="emergency stop by o1")
    time.sleep(0.2)
    outcome = _outcome(_cloud(mqtt_url, field_id, 8, links))
    assert outcome.emergency and outcome.reason == "emergency stop by o1"
    # Another run is not stopped by the retained e-stop of run 8.
    other = _cloud(mqtt_url, field_id, 9, links)
    time.sleep(0.5)
    assert other.cycle(time.time()) is None
