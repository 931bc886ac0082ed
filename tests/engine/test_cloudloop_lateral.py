"""The lateral plan reaches the wire and the field: a target that starts off its lane centre is
sent trajectories that carry its offset back to the centre (``l_m``, and x, y off the path by
it), and the simulated chassis follows them.  Lockstep: the cloud loop and the field on one
simulated clock, every message through the real codec."""

from __future__ import annotations

import numpy as np
import pytest

from engine.cloudloop import CYCLE_S, CloudLoop, Outcome
from mqtt_bridge.protocol import Message, StateMsg, TrajectoryMsg
from mqtt_bridge.topics import Topic, all_participants, participant_topic
from sim.lockstep import Lockstep
from solver.closedloop import RunLoop
from solver.scenario import Pose

FIELD = "lateral"
OFFSET_M = 0.4


Drive = tuple[list[TrajectoryMsg], list[StateMsg], Lockstep]


def drive_off_centre() -> Drive:
    """A troublemaker run whose target starts 0.4 m left of its lane centre."""
    ls = Lockstep(field_id=FIELD)
    concrete = ls.scenario.concrete({})
    for pid in concrete.start_s:
        ls.field.participants[pid].place(concrete.start_pose(pid))
    start = concrete.start_pose("t1")
    left = np.array([-np.sin(start.yaw_rad), np.cos(start.yaw_rad)])
    x, y = np.array([start.x_m, start.y_m]) + OFFSET_M * left
    ls.field.participants["t1"].place(Pose(float(x), float(y), start.yaw_rad))
    link = ls.client("worker")
    sent: list[TrajectoryMsg] = []
    states: list[StateMsg] = []

    def on_cmd(topic: Topic, message: Message, received: float) -> None:
        if isinstance(message, TrajectoryMsg):
            sent.append(message)

    def on_state(topic: Topic, message: Message, received: float) -> None:
        assert isinstance(message, StateMsg)
        if message.participant == "t1":
            states.append(message)

    link.subscribe(participant_topic(FIELD, "t1", "cmd"), on_cmd)
    link.subscribe(all_participants(FIELD, "state"), on_state)
    ls.run_for(0.3)
    loop = RunLoop(concrete, method="troublemaker", t_start_s=ls.t_s)
    cloud = CloudLoop(loop=loop, link=link, field_id=FIELD, run_id=1, clock=lambda: ls.t_s)
    cloud.attach()
    cloud.start(cruise_speed_mps=None)
    next_cycle = [ls.t_s]
    outcomes: list[Outcome] = []

    def tick(t: float) -> None:
        if not outcomes and t >= next_cycle[0] - 1e-9:
            next_cycle[0] += CYCLE_S
            if (outcome := cloud.cycle(t)) is not None:
                outcomes.append(outcome)

    ls.on_tick(tick)
    assert ls.run_until(lambda: bool(outcomes), timeout_s=concrete.scenario.max_duration_s)
    assert outcomes[0].state == "completed", outcomes
    assert ls.field.participants["t1"].watchdog == "ok"
    return sent, states, ls


@pytest.fixture(scope="module")
def sent_and_driven() -> Drive:
    return drive_off_centre()


def test_the_sent_trajectory_carries_the_targets_lateral_offset(
    sent_and_driven: Drive,
) -> None:
    sent, _, ls = sent_and_driven
    path = ls.scenario.path("t1")
    first = sent[0].points
    assert first[0].l_m == pytest.approx(OFFSET_M, abs=0.03)
    # The points themselves are off the path by l_m: a chassis follows x, y as they are.
    _, l = path.to_frenet(np.array([p.x_m for p in first]), np.array([p.y_m for p in first]))
    assert np.allclose(l, [p.l_m for p in first], atol=0.01)
    # Every plan takes the target back towards its lane centre, never beyond it.
    assert first[-1].l_m < 0.75 * first[0].l_m
    for m in sent:
        offsets = np.array([p.l_m for p in m.points])
        assert np.all(offsets >= 0.0) and np.all(np.diff(offsets) <= 1e-12)


def test_the_simulated_target_follows_the_lateral_plan(
    sent_and_driven: Drive,
) -> None:
    sent, states, ls = sent_and_driven
    path = ls.scenario.path("t1")
    t = np.array([m.t for m in states])
    s, l = path.to_frenet(np.array([m.x_m for m in states]), np.array([m.y_m for m in states]))
    # Where each plan said the target would be across its lane, 0.5 s on, and where it was.
    errors = []
    for m in sent:
        due = m.t0 + 0.5
        if t[0] <= due <= t[-1]:
            stamps = m.t0 + m.dt_s * np.arange(len(m.points))
            planned = np.interp(due, stamps, [p.l_m for p in m.points])
            errors.append(abs(np.interp(due, t, l) - planned))
    assert max(errors) < 0.05, max(errors)
    # It drove back to its lane centre.
    assert l[0] == pytest.approx(OFFSET_M, abs=0.02)
    assert abs(l[-1]) < 0.05 and s[-1] - s[0] > 10.0
