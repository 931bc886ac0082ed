"""The real-time loop applies the safety shield (issue 14, item 4): ``CloudLoop`` on the wall
clock, as the worker runs it (backend/worker/executor.py), through the codec on an in-memory
bus.  The VUT is creeping through the conflict area; the baseline's trigger fires and its
constant-speed profile would drive the target in after it.  What reaches the target never
crosses the shield's guarded line."""

from __future__ import annotations

import time

import numpy as np

from engine.cloudloop import CYCLE_S, CloudLoop
from mqtt_bridge.protocol import Message, StateMsg, TrajectoryMsg
from mqtt_bridge.topics import Topic, participant_topic
from sim.transport import ManualScheduler, MemoryBus
from solver import catalog
from solver.closedloop import RunLoop
from solver.shield import ShieldConfig
from solver.trajectory import speed_profile

SECONDS = 3.0


def test_the_wall_clock_loop_sends_the_target_only_shielded_trajectories() -> None:
    scenario = catalog.get("left-turn")
    concrete = scenario.concrete({})
    scheduler = ManualScheduler(time.time())
    bus = MemoryBus(scheduler)
    loop = RunLoop(concrete, method="baseline", t_start_s=time.time())
    cloud = CloudLoop(loop=loop, link=bus.link("worker"), field_id="f", run_id=1, clock=time.time)
    cloud.attach()
    received: list[TrajectoryMsg] = []

    def on_trajectory(topic: Topic, message: Message, at: float) -> None:
        if isinstance(message, TrajectoryMsg):
            received.append(message)

    t1 = bus.link("t1")
    t1.subscribe(participant_topic("f", "t1", "cmd"), on_trajectory)
    vut_link = bus.link("vut")
    cloud.start(cruise_speed_mps=None)
    vut_path, occ_vut = scenario.path("vut"), scenario.occupancy("vut", "t1")
    # 0.2 m into the area at 0.7 m/s: 5.0 s from the conflict point, inside the trigger's
    # window; braking at 3 m/s² it could stop in the area, so the target may not go in.
    s_vut, v_vut = occ_vut.s_in_m + 0.2, 0.7
    start = concrete.start_pose("t1")
    began = time.time()
    next_cycle, seq = began, 0
    while (now := time.time()) - began < SECONDS:
        scheduler.advance(now)
        s_now = s_vut + v_vut * (now - began)
        x, y = vut_path.point_at(s_now)
        vut_link.publish(participant_topic("f", "vut", "state"), StateMsg(
            participant="vut", seq=seq, t=now, x_m=float(x), y_m=float(y),
            yaw_rad=float(vut_path.yaw_at(s_now)), speed_mps=v_vut, accel_mps2=0.0,
        ))  # fmt: skip
        t1.publish(participant_topic("f", "t1", "state"), StateMsg(
            participant="t1", seq=seq, t=now, x_m=start.x_m, y_m=start.y_m,
            yaw_rad=start.yaw_rad, speed_mps=0.0, accel_mps2=0.0,
        ))  # fmt: skip
        seq += 1
        scheduler.advance(time.time())
        if now >= next_cycle:
            next_cycle += CYCLE_S
            assert cloud.cycle(now) is None
        time.sleep(0.02)
    scheduler.advance(time.time() + 0.1)
    assert loop.triggers["t1"].triggered_at_s is not None, "the baseline's trigger fired"
    assert len(received) >= 10
    path, occ = scenario.path("t1"), scenario.occupancy("t1")
    guard = occ.s_in_m - ShieldConfig().stop_margin_m
    s_start = float(path.to_frenet(start.x_m, start.y_m)[0])
    # Unshielded, the baseline would have sent the target over the line.
    raw = speed_profile(t0_s=0.0, s0_m=s_start, v0_mps=0.0, v_goal_mps=3.0, accel_max_mps2=1.5,
                        decel_max_mps2=3.0, dt_s=0.1, steps=31)  # fmt: skip
    assert raw.s.max() > guard
    furthest = max(
        float(np.max(path.to_frenet(np.array([p.x_m for p in m.points]),
                                    np.array([p.y_m for p in m.points]))[0]))
        for m in received
    )  # fmt: skip
    assert furthest <= guard + 0.05  # the wire's points, projected back: behind the line
    assert loop.result().shield.stops > 0


def test_a_standoff_on_the_wall_clock_resolves_the_target_yields_then_proceeds() -> None:
    """Both at rest near the area (the VUT 2 m before its entry, the target at its start 5 m
    before its own): within 3 s the target yields and holds; the VUT then goes through, and the
    target is sent a trajectory into the area once the VUT has left it."""
    scenario = catalog.get("left-turn")
    concrete = scenario.concrete({"target_pet_s": 1.5})
    scheduler = ManualScheduler(time.time())
    bus = MemoryBus(scheduler)
    began = time.time()
    loop = RunLoop(concrete, method="troublemaker", t_start_s=began)
    cloud = CloudLoop(loop=loop, link=bus.link("worker"), field_id="f", run_id=1, clock=time.time)
    cloud.attach()
    received: list[tuple[float, TrajectoryMsg]] = []

    def on_trajectory(topic: Topic, message: Message, at: float) -> None:
        if isinstance(message, TrajectoryMsg):
            received.append((at, message))

    t1 = bus.link("t1")
    t1.subscribe(participant_topic("f", "t1", "cmd"), on_trajectory)
    vut_link = bus.link("vut")
    cloud.start(cruise_speed_mps=None)
    vut_path, occ_vut = scenario.path("vut"), scenario.occupancy("vut", "t1")
    s_rest, go_at, v_go = occ_vut.s_in_m - 2.0, 3.5, 4.0
    start = concrete.start_pose("t1")
    next_cycle, seq = began, 0
    while (now := time.time()) - began < 7.0:
        scheduler.advance(now)
        moving = now - began > go_at
        s_now = s_rest + (v_go * (now - began - go_at) if moving else 0.0)
        x, y = vut_path.point_at(s_now)
        vut_link.publish(participant_topic("f", "vut", "state"), StateMsg(
            participant="vut", seq=seq, t=now, x_m=float(x), y_m=float(y),
            yaw_rad=float(vut_path.yaw_at(s_now)), speed_mps=v_go if moving else 0.0,
            accel_mps2=0.0,
        ))  # fmt: skip
        t1.publish(participant_topic("f", "t1", "state"), StateMsg(
            participant="t1", seq=seq, t=now, x_m=start.x_m, y_m=start.y_m,
            yaw_rad=start.yaw_rad, speed_mps=0.0, accel_mps2=0.0,
        ))  # fmt: skip
        seq += 1
        scheduler.advance(time.time())
        if now >= next_cycle:
            next_cycle += CYCLE_S
            cloud.cycle(now)
        time.sleep(0.02)
    scheduler.advance(time.time() + 0.1)
    standoff = loop.standoffs["t1"]
    assert standoff.action == "yield"
    assert standoff.decided_at_s - began <= 3.0  # both at rest from the first state on
    assert standoff.resolved_at_s is not None and standoff.released_at_s is not None
    assert standoff.unresolved_at_s is None
    path, occ = scenario.path("t1"), scenario.occupancy("t1")

    def furthest(m: TrajectoryMsg) -> float:
        xs, ys = np.array([p.x_m for p in m.points]), np.array([p.y_m for p in m.points])
        return float(np.max(path.to_frenet(xs, ys)[0]))

    held = [m for at, m in received if standoff.decided_at_s + 0.2 < at < standoff.released_at_s]
    assert held and all(furthest(m) < occ.s_in_m for m in held)  # it held while the VUT went
    after = [m for at, m in received if at > standoff.released_at_s + 0.2]
    assert after and max(furthest(m) for m in after) > occ.s_in_m  # then it proceeds
