"""A stand-in for the cloud in sim tests: commands, and constant-speed target trajectories."""

from __future__ import annotations

import itertools
import threading
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from mqtt_bridge.protocol import (
    AckMsg,
    ControlMsg,
    Message,
    Pose,
    StateMsg,
    StatusMsg,
    TrajectoryMsg,
    TrajectoryPoint,
)
from mqtt_bridge.topics import Topic, all_participants, participant_topic
from sim.transport import Link
from solver.geometry import ReferencePath

Motion = Callable[[float], tuple[float, float, float]]
"""t (s) -> (s m, v m/s, a m/s^2) along a path."""
HORIZON_S = 3.0
POINT_DT_S = 0.1


class Cloud:
    """Records what the field publishes; sends commands and trajectories."""

    def __init__(self, link: Link, field_id: str) -> None:
        self.link = link
        self.field_id = field_id
        self.states: dict[str, list[tuple[StateMsg, float]]] = defaultdict(list)
        self.status: dict[str, StatusMsg] = {}
        self.acks: dict[str, AckMsg] = {}
        self._seq = itertools.count()
        self._ids = itertools.count()
        self._lock = threading.Lock()
        self.ack_event = threading.Condition(self._lock)
        for channel in ("state", "status", "ack"):
            link.subscribe(all_participants(field_id, channel), self._on, qos=1)

    def _on(self, topic: Topic, msg: Message, t_recv: float) -> None:
        with self._lock:
            if isinstance(msg, StateMsg):
                self.states[msg.participant].append((msg, t_recv))
            elif isinstance(msg, StatusMsg):
                self.status[msg.participant] = msg
            elif isinstance(msg, AckMsg):
                self.acks[msg.cmd_id] = msg
                self.ack_event.notify_all()

    def latest(self, pid: str) -> StateMsg:
        with self._lock:
            return self.states[pid][-1][0]

    def control(self, pid: str, action: str, t_s: float, **kw: object) -> str:
        cmd_id = f"c{next(self._ids)}"
        if "pose" in kw and kw["pose"] is not None and not isinstance(kw["pose"], Pose):
            x, y, yaw = kw["pose"]  # type: ignore[misc]
            kw["pose"] = Pose(x_m=x, y_m=y, yaw_rad=yaw)
        msg = ControlMsg(
            participant=pid, seq=next(self._seq), t=t_s, cmd_id=cmd_id, action=action, **kw
        )  # type: ignore[arg-type]
        self.link.publish(participant_topic(self.field_id, pid, "cmd"), msg, qos=1)
        return cmd_id

    def trajectory(self, pid: str, path: ReferencePath, *, t0_s: float, motion: Motion) -> str:
        """Points along ``path`` every 0.1 s for 3 s from t0, following ``motion``."""
        cmd_id = f"tr{next(self._ids)}"
        t = t0_s + POINT_DT_S * np.arange(int(HORIZON_S / POINT_DT_S) + 1)
        s, v, a = (np.array(c) for c in zip(*(motion(float(tk)) for tk in t), strict=True))
        xy = path.point_at(s)
        yaw = path.yaw_at(s)
        points = [
            TrajectoryPoint(
                x_m=float(p[0]),
                y_m=float(p[1]),
                yaw_rad=float(h),
                speed_mps=float(vk),
                accel_mps2=float(ak),
            )
            for p, h, vk, ak in zip(xy, yaw, v, a, strict=True)
        ]
        msg = TrajectoryMsg(
            participant=pid,
            seq=next(self._seq),
            t=t0_s,
            cmd_id=cmd_id,
            t0=t0_s,
            dt_s=POINT_DT_S,
            points=points,
        )
        self.link.publish(participant_topic(self.field_id, pid, "cmd"), msg, qos=1)
        return cmd_id


def ramp(*, t_start_s: float, s0_m: float, speed_mps: float, accel_mps2: float = 1.0) -> Motion:
    """Rest at s0 until t_start, then accelerate to ``speed_mps`` and hold it."""

    def motion(t: float) -> tuple[float, float, float]:
        tau = max(t - t_start_s, 0.0)
        t_acc = speed_mps / accel_mps2
        if tau < t_acc:
            return s0_m + 0.5 * accel_mps2 * tau**2, accel_mps2 * tau, accel_mps2
        return s0_m + 0.5 * speed_mps * t_acc + speed_mps * (tau - t_acc), speed_mps, 0.0

    return motion


@dataclass
class Trace:
    """Sampled at 100 Hz by a lockstep run: times, arc lengths on own routes, VUT details."""

    t_s: list[float] = field(default_factory=list)
    s_m: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    speed_mps: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    accel_mps2: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    lateral_m: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    decisions: list[str] = field(default_factory=list)

    def overlapped(self) -> bool:
        """Were both ever inside their conflict-area occupancy at the same time?"""
        from solver import catalog

        sc = catalog.get("left-turn")
        occ_v, occ_t = sc.occupancy("vut"), sc.occupancy("t1")
        sv, st = np.array(self.s_m["vut"]), np.array(self.s_m["t1"])
        both = (
            (sv >= occ_v.s_in_m)
            & (sv <= occ_v.s_out_m)
            & (st >= occ_t.s_in_m)
            & (st <= occ_t.s_out_m)
        )
        return bool(both.any())

    def pet(self):
        from solver import catalog
        from solver.pet import passage, pet

        sc = catalog.get("left-turn")
        t = np.array(self.t_s)
        return pet(
            passage(t, np.array(self.s_m["vut"]), sc.occupancy("vut")),
            passage(t, np.array(self.s_m["t1"]), sc.occupancy("t1")),
        )


def left_turn(
    vut: object,
    *,
    target_distance_m: float,
    target_speed_mps: float,
    duration_s: float = 25.0,
    cruise_speed_mps: float = 8.0,
    target_delay_s: float = 0.0,
) -> Trace:
    """Both start together; the target waits ``target_delay_s``, then is driven at constant
    speed (after a 2 m/s^2 ramp) from ``target_distance_m`` before the conflict point."""
    from sim.lockstep import Lockstep

    ls = Lockstep(field_id="lt", vut=vut)  # type: ignore[arg-type]
    cloud = Cloud(ls.client("cloud"), "lt")
    sc = ls.scenario
    path = sc.path("t1")
    s0 = sc.occupancy("t1").s_point_m - target_distance_m
    x, y = path.point_at(s0)
    cloud.control(
        "t1", "reset", ls.t_s, place=True, pose=(float(x), float(y), float(path.yaw_at(s0)))
    )
    ls.run_for(0.1)
    cloud.control("vut", "start", ls.t_s, cruise_speed_mps=cruise_speed_mps)
    cloud.control("t1", "start", ls.t_s)
    ls.run_for(0.02)
    motion = ramp(
        t_start_s=ls.t_s + target_delay_s, s0_m=s0, speed_mps=target_speed_mps, accel_mps2=2.0
    )
    trace = Trace()
    vehicles = ls.field.participants
    for _ in range(int(duration_s / 0.1)):
        cloud.trajectory("t1", path, t0_s=ls.t_s, motion=motion)
        for _ in range(10):
            ls.step()
            trace.t_s.append(ls.t_s)
            for pid, p in vehicles.items():
                s, l = sc.path(pid).to_frenet(p.state.x_m, p.state.y_m)
                trace.s_m[pid].append(float(s))
                trace.lateral_m[pid].append(float(l))
                trace.speed_mps[pid].append(p.state.speed_mps)
                trace.accel_mps2[pid].append(p.state.accel_mps2)
            detail = vehicles["vut"].detail or ""
            if not trace.decisions or trace.decisions[-1] != detail:
                trace.decisions.append(detail)
    assert vehicles["t1"].watchdog == "ok"
    return trace
