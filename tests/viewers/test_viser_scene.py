import time
import urllib.request

import numpy as np
import pytest

from backend.live.hub import LiveHub
from mqtt_bridge.protocol import PlannerMsg, StateMsg
from mqtt_bridge.topics import Topic
from solver import catalog
from tests.mqtt_bridge.helpers import listening_addresses
from troublemaker.services import free_port
from viewers.viser_scene import serve_field_scene, yaw_quaternion


def test_yaw_quaternion() -> None:
    assert yaw_quaternion(0.0) == (1.0, 0.0, 0.0, 0.0)
    w, x, y, z = yaw_quaternion(np.pi / 2)
    assert (w, z) == pytest.approx((np.sqrt(0.5), np.sqrt(0.5))) and x == y == 0.0


def test_the_scene_serves_on_loopback_and_follows_the_hub() -> None:
    scenario = catalog.get("left-turn")
    hub = LiveHub("field1")
    port = free_port()
    scene = serve_field_scene(scenario, hub, port=port, update_hz=50.0)
    try:
        assert scene.url == f"http://127.0.0.1:{port}/"
        assert listening_addresses(port) == {"127.0.0.1"}
        with urllib.request.urlopen(scene.url, timeout=10) as response:
            assert response.status == 200 and b"<html" in response.read().lower()
        vut = scenario.vut.id
        hub.on_message(
            Topic(field="field1", participant=vut, channel="state"),
            StateMsg(
                participant=vut,
                seq=0,
                t=time.time(),
                x_m=1.75,
                y_m=-40.0,
                yaw_rad=np.pi / 2,
                speed_mps=8.0,
                accel_mps2=0.0,
            ),
            time.time(),
        )
        target = scenario.targets[0].id
        plan = PlannerMsg(
            participant=target, seq=0, t=time.time(), run_id=1, plan_xy=[(0.0, 10.0), (0.0, 5.0)]
        )
        hub.on_message(Topic(field="field1", channel="planner"), plan, time.time())
        deadline = time.monotonic() + 5
        while vut not in scene.vehicles and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.1)
        box = scene.vehicles[vut]
        assert tuple(box.position) == pytest.approx((1.75, -40.0, 0.75))
        assert tuple(box.wxyz) == pytest.approx(yaw_quaternion(np.pi / 2))
        assert box.visible and target in scene.plans
    finally:
        scene.close()
    assert not listening_addresses(port)
