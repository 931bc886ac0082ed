import math

import pytest

from backend.field.readiness import Tolerances, pose_problem, presence_problem
from backend.live.hub import ParticipantLink
from mqtt_bridge.protocol import StateMsg, StatusMsg
from solver.clocksync import ClockBook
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


def _skewed_link(skew_s: float, *, sent_ago_s: float, received_ago_s: float) -> ParticipantLink:
    """A participant whose clock is ``skew_s`` ahead, its latest state sent ``sent_ago_s`` and
    received ``received_ago_s`` before NOW (true time)."""
    link = _link(age=received_ago_s)
    assert link.state is not None
    link.state = link.state.model_copy(update={"t": NOW - sent_ago_s + skew_s})
    return link


def _clock_of(skew_s: float) -> ClockBook:
    """10 s of 20 Hz states over a 4 ms link, as the supervisor would have seen them."""
    book = ClockBook()
    for k in range(200):
        t_true = NOW - 10.0 + k * 0.05
        book.observe("t1", t_true + skew_s, t_true + 0.004)
    return book


@pytest.mark.parametrize("skew_s", [-3.0, 3.0])
def test_a_skewed_clock_is_neither_stale_nor_fresh_by_mistake(skew_s: float) -> None:
    offset = _clock_of(skew_s).offset_s("t1")
    fresh = _skewed_link(skew_s, sent_ago_s=0.054, received_ago_s=0.05)
    assert presence_problem("t1", fresh, NOW, TOL, clock_offset_s=offset) is None
    # Held up for a second on its way (a queue): it arrived 50 ms ago, but it is 1.05 s old,
    # of which the cloud sees all but the link's 4 ms minimum latency.
    held = _skewed_link(skew_s, sent_ago_s=1.05, received_ago_s=0.05)
    problem = presence_problem("t1", held, NOW, TOL, clock_offset_s=offset) or ""
    assert "1046 ms old (it arrived 996 ms later than its link's fastest)" in problem


def test_without_the_offset_the_skew_itself_would_decide() -> None:
    """Why the offset is needed: read on the participant's own clock, a clock 3 s behind makes
    a fresh state 3 s stale, and one 3 s ahead makes a held-up state look fresh."""
    behind = _skewed_link(-3.0, sent_ago_s=0.054, received_ago_s=0.05)
    assert "3054 ms old" in (presence_problem("t1", behind, NOW, TOL) or "")
    ahead = _skewed_link(3.0, sent_ago_s=1.05, received_ago_s=0.05)
    assert presence_problem("t1", ahead, NOW, TOL) is None
