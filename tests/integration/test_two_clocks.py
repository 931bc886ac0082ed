"""One scenario, both clocks: lockstep (simulated clock, in-memory bus) and real time (wall
clock, a real broker, the field in its own thread) give the same minimum PET within 0.2 s.

The scenario is one away from the VUT's decision boundaries: target 8 m from the conflict
point, triggered when the VUT is 6-7 s from it, so it is already moving when the VUT first
judges the gap (within 5 s of its waiting position, sim/generic_driver.py).  With the default
trigger window (4.5-5.5 s) the target sets off just after that first judgement and the outcome
is chaotic: over start distances 7.6-8.4 m and cruise speeds 7.9-8.1 m/s the lockstep PET ranges
from -1.1 to -7.1 s (the VUT passes behind, or yields for good and waits); with 6-7 s it is
-1.9 to -2.3 s, smoothly.  With a start of 14 m the baseline sat at such a boundary too.

The two clocks see states of different age at a planning cycle: 10 ms in lockstep, 0-50 ms
plus latency in real time, depending on the phase of the 10 Hz cycle against the 20 Hz states
(which moves with the load, run to run).  Baseline trajectories used to start at the cycle's
time from the state's position, so the target's station correction pulled it back by speed x
age, every cycle: it slowed from 3.0 to 2.5 m/s in real time and the PET moved by up to
0.24 s.  They now start from the state moved on by its age (``solver/closedloop.py``), and
the two clocks agree to ~0.04 s."""

from __future__ import annotations

import threading
import time

import pytest

from backend.worker.executor import drive_realtime
from engine.cloudloop import CloudLoop
from engine.lockstep import run_lockstep
from mqtt_bridge.client import MqttLink
from mqtt_bridge.protocol import Pose as WirePose
from sim import field as sim_field
from solver import catalog
from solver.closedloop import RunLoop
from solver.result import RunResult

pytestmark = [pytest.mark.broker, pytest.mark.slow]
PARAMS = {"target_start_distance_m": 8.0, "trigger_ttc_min_s": 6.0, "trigger_ttc_max_s": 7.0}


def _realtime_pet(mqtt_url: str, field_id: str) -> RunResult:
    concrete = catalog.get("left-turn").concrete(PARAMS)
    stop = threading.Event()
    field = threading.Thread(
        target=sim_field.run,
        kwargs={
            "mqtt_url": mqtt_url,
            "field_id": field_id,
            "scenario_key": "left-turn",
            "vut": "nominal",
            "stop": stop,
        },
        daemon=True,
    )
    field.start()
    link = MqttLink(mqtt_url, client_id="two-clocks-worker")
    loop = RunLoop(concrete, method="baseline", t_start_s=time.time())
    cloud = CloudLoop(loop=loop, link=link, field_id=field_id, run_id=1, clock=time.time)
    cloud.attach()
    link.connect()
    try:
        time.sleep(3.0)  # the field is up and every participant publishes
        for pid in concrete.start_s:  # to this concrete scenario's start poses
            pose = concrete.start_pose(pid)
            cloud.commander.control(
                pid,
                "reset",
                place=True,
                pose=WirePose(x_m=pose.x_m, y_m=pose.y_m, yaw_rad=pose.yaw_rad),
            )
        time.sleep(1.0)
        loop.t_start_s = time.time()
        cloud.start(cruise_speed_mps=concrete.params["vut_cruise_speed_mps"])
        outcome = drive_realtime(cloud, {"ms": 0.0}, 1)
        cloud.finish(outcome)
        assert outcome.state == "completed", outcome
        return loop.result()
    finally:
        link.close()
        stop.set()
        field.join(timeout=15)


def test_lockstep_and_real_time_agree_on_the_pet(mqtt_url: str, field_id: str) -> None:
    lockstep = run_lockstep(catalog.get("left-turn").concrete(PARAMS), method="baseline").result
    realtime = _realtime_pet(mqtt_url, field_id)
    assert lockstep.signed_pet_s is not None and realtime.signed_pet_s is not None
    assert abs(lockstep.signed_pet_s - realtime.signed_pet_s) <= 0.2, (lockstep, realtime)
