"""Control semantics of the simulated field, on the in-memory bus with a simulated clock."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.lockstep import Lockstep
from sim.transport import Impairment
from tests.sim.helpers import Cloud, ramp


@pytest.fixture
def field() -> tuple[Lockstep, Cloud]:
    ls = Lockstep(field_id="lock")
    cloud = Cloud(ls.client("cloud"), "lock")
    ls.run_for(0.2)
    return ls, cloud


def ack(ls: Lockstep, cloud: Cloud, cmd_id: str):
    assert ls.run_until(lambda: cmd_id in cloud.acks, timeout_s=1.0), f"no ack for {cmd_id}"
    return cloud.acks[cmd_id]


def test_start_up_at_start_poses_ready_and_stationary(field):
    ls, cloud = field
    concrete = ls.scenario.concrete({})
    for pid in ("vut", "t1"):
        pose = concrete.start_pose(pid)
        st = cloud.latest(pid)
        assert (st.x_m, st.y_m, st.yaw_rad) == pytest.approx((pose.x_m, pose.y_m, pose.yaw_rad))
        assert st.speed_mps == 0.0
        status = cloud.status[pid]
        assert status.online and status.mode == "ready" and status.ready


def test_states_are_20_hz_with_consecutive_seq(field):
    ls, cloud = field
    n0 = len(cloud.states["t1"])
    ls.run_for(2.0)
    new = cloud.states["t1"][n0:]
    assert len(new) == 40
    seqs = [m.seq for m, _ in new]
    assert seqs == list(range(seqs[0], seqs[0] + 40))


def test_trajectory_while_not_running_is_rejected(field):
    ls, cloud = field
    path = ls.scenario.path("t1")
    motion = ramp(t_start_s=ls.t_s, s0_m=85.0, speed_mps=3.0)
    a = ack(ls, cloud, cloud.trajectory("t1", path, t0_s=ls.t_s, motion=motion))
    assert not a.ok and "only while running" in a.detail
    assert cloud.status["t1"].mode == "ready"


def test_target_tracks_trajectories_then_stops(field):
    ls, cloud = field
    path = ls.scenario.path("t1")
    s0 = ls.scenario.concrete({}).start_s["t1"]
    assert ack(ls, cloud, cloud.control("t1", "start", ls.t_s, run_id=7)).ok
    assert cloud.status["t1"].mode == "running" and not cloud.status["t1"].ready
    motion = ramp(t_start_s=ls.t_s, s0_m=s0, speed_mps=3.0)
    errors = []
    for _ in range(80):  # 8 s of 10 Hz trajectories: 1 m/s^2 to 3 m/s
        cloud.trajectory("t1", path, t0_s=ls.t_s, motion=motion)
        ls.run_for(0.1)
        st = cloud.latest("t1")
        ref = path.point_at(motion(st.t)[0])
        errors.append(math.hypot(st.x_m - ref[0], st.y_m - ref[1]))
    assert max(errors) < 0.3, "position error while accelerating"
    assert max(errors[70:]) < 0.05, "position error at constant speed"
    assert cloud.latest("t1").speed_mps == pytest.approx(3.0, abs=0.15)
    assert ack(ls, cloud, cloud.control("t1", "stop", ls.t_s)).ok
    assert ls.run_until(lambda: cloud.status["t1"].mode == "stopped", timeout_s=3.0)
    ls.run_for(0.1)
    assert cloud.latest("t1").speed_mps == 0.0
    a = ack(ls, cloud, cloud.trajectory("t1", path, t0_s=ls.t_s, motion=motion))
    assert not a.ok


def test_watchdog_trips_a_controlled_stop(field):
    ls, cloud = field
    path = ls.scenario.path("t1")
    s0 = ls.scenario.concrete({}).start_s["t1"]
    assert ack(ls, cloud, cloud.control("t1", "start", ls.t_s)).ok
    motion = ramp(t_start_s=ls.t_s, s0_m=s0, speed_mps=3.0)
    for _ in range(30):
        t_last = ls.t_s
        cloud.trajectory("t1", path, t0_s=t_last, motion=motion)
        ls.run_for(0.1)
    assert ls.run_until(lambda: cloud.status["t1"].watchdog == "tripped", timeout_s=1.0)
    tripped = cloud.status["t1"]
    assert 0.3 <= tripped.t - t_last <= 0.45
    assert tripped.mode == "stopping" and "300 ms" in tripped.detail
    assert ls.run_until(lambda: cloud.status["t1"].mode == "stopped", timeout_s=3.0)
    assert cloud.status["t1"].watchdog == "tripped"


def test_watchdog_is_armed_by_start(field):
    ls, cloud = field
    assert ack(ls, cloud, cloud.control("t1", "start", ls.t_s)).ok
    ls.run_for(0.5)
    assert cloud.status["t1"].watchdog == "tripped"
    assert "since start" in cloud.status["t1"].detail


def test_estop_brakes_harder_than_stop_and_latches(field):
    ls, cloud = field
    assert ack(ls, cloud, cloud.control("vut", "start", ls.t_s, cruise_speed_mps=8.0)).ok
    ls.run_for(6.0)
    v0 = cloud.latest("vut").speed_mps
    assert v0 > 5.0
    assert ack(ls, cloud, cloud.control("vut", "estop", ls.t_s)).ok
    ls.run_for(0.6)
    assert cloud.latest("vut").accel_mps2 < -7.0
    assert ls.run_until(lambda: cloud.latest("vut").speed_mps == 0.0, timeout_s=3.0)
    assert cloud.status["vut"].mode == "estopped"
    a = ack(ls, cloud, cloud.control("vut", "start", ls.t_s))
    assert not a.ok and "reset" in a.detail
    a = ack(ls, cloud, cloud.control("vut", "stop", ls.t_s))
    assert a.ok and cloud.status["vut"].mode == "estopped"


def test_reset_places_at_the_pose_and_reports_ready(field):
    ls, cloud = field
    assert ack(ls, cloud, cloud.control("vut", "start", ls.t_s)).ok
    ls.run_for(3.0)
    a = ack(ls, cloud, cloud.control("vut", "reset", ls.t_s, place=True))
    assert not a.ok and "stop it first" in a.detail
    assert ack(ls, cloud, cloud.control("vut", "stop", ls.t_s)).ok
    a = ack(ls, cloud, cloud.control("vut", "start", ls.t_s))
    assert not a.ok
    assert ls.run_until(lambda: cloud.status["vut"].mode == "stopped", timeout_s=5.0)
    pose = ls.scenario.concrete({}).start_pose("vut")
    assert ack(
        ls,
        cloud,
        cloud.control("vut", "reset", ls.t_s, place=True, pose=(pose.x_m, pose.y_m, pose.yaw_rad)),
    ).ok
    assert ls.run_until(lambda: cloud.status["vut"].ready, timeout_s=1.0)
    ls.run_for(0.2)
    st = cloud.latest("vut")
    assert (st.x_m, st.y_m, st.speed_mps) == pytest.approx((pose.x_m, pose.y_m, 0.0))
    assert ack(ls, cloud, cloud.control("vut", "start", ls.t_s)).ok


def test_start_while_resetting_is_rejected():
    ls = Lockstep(field_id="lock", place_on_reset=True)
    cloud = Cloud(ls.client("cloud"), "lock")
    ls.run_for(0.1)
    cloud.control("t1", "reset", ls.t_s, place=True)
    cloud.control("t1", "start", ls.t_s)
    ls.run_for(0.1)
    first, second = cloud.acks["c0"], cloud.acks["c1"]
    assert first.ok and not second.ok and "resetting" in second.detail


def test_injected_latency_shows_in_measured_link_latency():
    imp = Impairment(mean_latency_s=0.08, jitter_s=0.02)
    ls = Lockstep(field_id="lat", impairment=imp)
    cloud = Cloud(ls.client("cloud"), "lat")
    ls.run_for(5.0)
    for pid in ("vut", "t1"):
        latency = np.array([t_recv - m.t for m, t_recv in cloud.states[pid]])
        assert len(latency) >= 95
        assert latency.mean() == pytest.approx(0.08, abs=0.01)
        assert latency.std() > 0.005
    # commands are delayed on the way down too: the ack comes back after two link crossings
    t_sent = ls.t_s
    cmd = cloud.control("t1", "start", t_sent)
    assert ls.run_until(lambda: cmd in cloud.acks, timeout_s=2.0)
    assert ls.t_s - t_sent > 2 * 0.05


def test_packet_loss_delays_states_and_commands_but_loses_neither():
    """States go at QoS 1 (so the bridge's persistent session gets every one): a lost packet is
    sent again, ``retransmit_s`` later, and holds up the states behind it."""
    ls = Lockstep(field_id="loss", impairment=Impairment(loss=0.2))
    cloud = Cloud(ls.client("cloud"), "loss")
    ls.run_for(5.0)
    seqs = [m.seq for m, _ in cloud.states["t1"]]
    assert seqs == list(range(seqs[0], seqs[-1] + 1)), "a gap in seq is a lost state"
    latency = np.array([t_recv - m.t for m, t_recv in cloud.states["t1"]])
    assert latency.max() >= 0.2 and np.mean(latency > 0.0) > 0.2
    cmd = cloud.control("t1", "start", ls.t_s)
    assert ls.run_until(lambda: cmd in cloud.acks, timeout_s=2.0)


def test_status_reports_battery_gnss_and_link_age(field):
    """The simulated device health: ages on the field's clock, a battery that drains only when
    the participant drives."""
    ls, cloud = field
    ls.run_for(1.1)
    idle = cloud.status["t1"]
    assert idle.battery_pct == 100.0
    assert idle.gnss_age_s is not None and 0.0 <= idle.gnss_age_s <= 0.05 + 1e-9
    assert idle.link_age_s is None  # nothing heard from the cloud yet
    path = ls.scenario.path("t1")
    s0 = ls.scenario.concrete({}).start_s["t1"]
    assert ack(ls, cloud, cloud.control("t1", "start", ls.t_s, run_id=7)).ok
    motion = ramp(t_start_s=ls.t_s, s0_m=s0, speed_mps=3.0)
    for _ in range(40):
        cloud.trajectory("t1", path, t0_s=ls.t_s, motion=motion)
        ls.run_for(0.1)
    ls.run_until(lambda: cloud.status["t1"].t > ls.t_s - 0.05, timeout_s=1.1)
    running = cloud.status["t1"]
    assert running.link_age_s is not None and running.link_age_s <= 0.15
    assert 99.0 < running.battery_pct < 100.0  # ~8 m driven at 0.005 %/m
    ls.run_for(2.0)  # the cloud falls silent: the link ages with the field's clock
    assert cloud.status["t1"].link_age_s >= 1.5
