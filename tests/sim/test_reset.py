"""Drive-back resets: along the own route, one participant at a time through the conflict area."""

from __future__ import annotations

import math

import pytest

from sim.lockstep import Lockstep
from solver.scenario import Pose
from tests.sim.helpers import Cloud, ramp


@pytest.fixture
def after_a_run() -> tuple[Lockstep, Cloud]:
    """Both have driven through the intersection and stopped (VUT first, target behind)."""
    ls = Lockstep(field_id="rs", place_on_reset=False)
    cloud = Cloud(ls.client("cloud"), "rs")
    ls.run_for(0.1)
    sc = ls.scenario
    path = sc.path("t1")
    cloud.control("vut", "start", ls.t_s)
    cloud.control("t1", "start", ls.t_s)
    motion = ramp(t_start_s=ls.t_s, s0_m=sc.concrete({}).start_s["t1"], speed_mps=5.0)
    for _ in range(120):
        cloud.trajectory("t1", path, t0_s=ls.t_s, motion=motion)
        ls.run_for(0.1)
    cloud.control("vut", "stop", ls.t_s)
    cloud.control("t1", "stop", ls.t_s)
    assert ls.run_until(
        lambda: all(cloud.status[p].mode == "stopped" for p in ("vut", "t1")), timeout_s=6.0
    )
    return ls, cloud


def test_both_drive_back_and_take_turns_at_the_conflict_area(after_a_run):
    ls, cloud = after_a_run
    sc = ls.scenario
    world = ls.field.world
    # The VUT stopped inside the conflict area; put the target just past it, so both need it.
    assert world.inside(0, "vut")
    path = sc.path("t1")
    x, y = path.point_at(sc.occupancy("t1").s_out_m + 4.0)
    ls.field.participants["t1"].place(Pose(float(x), float(y), -math.pi / 2))
    ls.field.participants["t1"].mode = "stopped"
    resets = [cloud.control(pid, "reset", ls.t_s) for pid in ("vut", "t1")]
    ls.run_for(0.1)
    assert all(cloud.acks[c].ok for c in resets)
    seen, both_inside = set(), False
    while not all(cloud.status[p].ready for p in ("vut", "t1")):
        assert ls.t_s - 1.7e9 < 200.0, "drive-back took too long"
        ls.run_for(0.1)
        for pid in ("vut", "t1"):
            status = cloud.status[pid]
            seen.add((status.mode, status.detail))
            if status.mode == "resetting":
                assert not status.ready
        both_inside |= world.inside(0, "vut") and world.inside(0, "t1")
    assert not both_inside, "never both in the conflict area"
    assert ("resetting", "driving back; waiting for vut to clear the conflict area") in seen
    ls.run_for(0.1)
    for pid in ("vut", "t1"):
        pose = sc.concrete({}).start_pose(pid)
        st = cloud.latest(pid)
        assert math.hypot(st.x_m - pose.x_m, st.y_m - pose.y_m) < 0.2
        assert abs(st.yaw_rad - pose.yaw_rad) < 0.05
        assert st.speed_mps == 0.0
    start = cloud.control("vut", "start", ls.t_s)
    assert ls.run_until(lambda: start in cloud.acks, timeout_s=1.0) and cloud.acks[start].ok


def test_a_pose_off_the_route_needs_place(after_a_run):
    ls, cloud = after_a_run
    cmd = cloud.control("t1", "reset", ls.t_s, pose=(30.0, 30.0, 0.0))
    assert ls.run_until(lambda: cmd in cloud.acks, timeout_s=1.0)
    assert not cloud.acks[cmd].ok and "place=true" in cloud.acks[cmd].detail
    assert cloud.status["t1"].mode == "stopped"
    cloud.control("t1", "reset", ls.t_s, pose=(30.0, 30.0, 0.0), place=True)
    assert ls.run_until(lambda: cloud.status["t1"].ready, timeout_s=1.0)


def test_stop_interrupts_a_drive_back(after_a_run):
    ls, cloud = after_a_run
    cloud.control("t1", "reset", ls.t_s)
    ls.run_for(3.0)
    assert cloud.latest("t1").speed_mps < -0.5, "reversing"
    cloud.control("t1", "stop", ls.t_s)
    assert ls.run_until(lambda: cloud.status["t1"].mode == "stopped", timeout_s=3.0)
    assert not ls.field.world.holders(), "a stopped drive-back holds no conflict area"
