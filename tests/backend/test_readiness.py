import math

from backend.field.readiness import Tolerances, pose_problem, presence_problem
from mqtt_bridge.live import ParticipantLink
from mqtt_bridge.protocol import StateMsg, StatusMsg
from solver.scenario import Pose

TOL = Tolerances(fresh_state_s=0.5, position_m=1.0, yaw_rad=0.2)
NOW = 1.7e9


def _link(
    *,
    age: float = 0.05,
    x: float = 0.0,
    yaw: float = 0.0,
    speed: float = 0.0,
    mode: str = "ready",
    ready: bool = True,
    online: bool = True,
    watchdog: str = "ok",
    fix: str = "rtk_fixed",
) -> ParticipantLink:
    link = ParticipantLink("t1")
    link.state = StateMsg(
        participant="t1",
        seq=1,
        t=NOW - age,
        x_m=x,
        y_m=0.0,
        yaw_rad=yaw,
        speed_mps=speed,
        accel_mps2=0.0,
        fix=fix,
    )  # type: ignore[arg-type]
    link.state_received_at = NOW - age
    link.status = StatusMsg(
        participant="t1",
        seq=1,
        t=NOW,
        online=online,
        mode=mode,  # type: ignore[arg-type]
        ready=ready,
        watchdog=watchdog,
    )  # type: ignore[arg-type]
    return link


def test_a_ready_participant_has_no_problem() -> None:
    link = _link()
    assert presence_problem("t1", link, NOW, TOL) is None
    assert pose_problem("t1", link, Pose(0.5, 0.0, 0.1), TOL) is None


def test_presence_problems_say_what_is_wrong() -> None:
    assert "no state received" in (presence_problem("t1", None, NOW, TOL) or "")
    assert "no state for 800 ms" in (presence_problem("t1", _link(age=0.8), NOW, TOL) or "")
    assert "offline" in (presence_problem("t1", _link(online=False), NOW, TOL) or "")
    assert "fix" in (presence_problem("t1", _link(fix="none"), NOW, TOL) or "")


def test_pose_problems_say_how_far_off() -> None:
    assert "3.0 m from its start pose" in (
        pose_problem("t1", _link(x=3.0), Pose(0, 0, 0), TOL) or ""
    )
    # A tripped watchdog is cured by a reset, so it must not stop the supervisor ordering one.
    assert presence_problem("t1", _link(watchdog="tripped"), NOW, TOL) is None
    assert "watchdog" in (pose_problem("t1", _link(watchdog="tripped"), Pose(0, 0, 0), TOL) or "")
    assert "heading" in (pose_problem("t1", _link(yaw=0.5), Pose(0, 0, 0), TOL) or "")
    assert "still moving" in (pose_problem("t1", _link(speed=1.0), Pose(0, 0, 0), TOL) or "")
    assert "not ready" in (
        pose_problem("t1", _link(mode="stopped", ready=False), Pose(0, 0, 0), TOL) or ""
    )
    # Heading wraps: -pi and +pi are the same direction.
    assert pose_problem("t1", _link(yaw=math.pi - 0.05), Pose(0, 0, -math.pi + 0.05), TOL) is None
