"""The issue's collision (issue 14, item 4), reproduced in lockstep: a late VUT that waits for
the target, decides to go once the target has been below 0.3 m/s for a second and is then
committed, and the game's fallback after its rationality check δ re-accelerating the target
towards it.

Before the shield (main at 3b10d4c) the same runs overlapped: footprints touched with δ = 1.4 s
and 1.6 s (at 15.9 and 15.95 s into the run; δ here is shortened so that it fires just as the
VUT commits, as the issue's 10 s did after the target's creep).  Now the shield stops the target
before the area, the VUT passes, and the target follows it through."""

from __future__ import annotations

import numpy as np
import pytest

from engine.cloudloop import CYCLE_S, CloudLoop, Outcome
from mqtt_bridge.protocol import Message, StateMsg
from mqtt_bridge.topics import Topic, all_participants
from sim.generic_driver import GenericDriver, crossing_zone, idm_accel, profile
from sim.lockstep import Lockstep
from sim.vut import DriverCommand, Observation
from solver import catalog
from solver.closedloop import RunLoop
from solver.game import GameConfig
from solver.metrics import first_collision

FIELD = "late"
SLOW_MPS = 0.3


class LateCommitDriver:
    """The nominal generic driver on the approach; within 25 m of a target's crossing it slows to
    ``approach_mps`` and holds ``stop_before_m`` before it until the target's rear has left it
    (it wants the target to go first).  Once the target has been below 0.3 m/s for
    ``decision_delay_s`` while the VUT is within 12 m, it goes, and from then on it is committed:
    it drives through at 2 m/s² whatever the target does (the issue's "reacts late" VUT)."""

    default_cruise_speed_mps = 8.0

    def __init__(self, decision_delay_s: float = 1.0, approach_mps: float = 2.5) -> None:
        self.decision_delay_s = decision_delay_s
        self.approach_mps = approach_mps
        self.stop_before_m = 1.0
        self.decide_within_m = 12.0
        self._inner = GenericDriver(profile("nominal"))
        self.reset()

    def reset(self) -> None:
        self._inner.reset()
        self._slow_since: float | None = None
        self.committed_at: float | None = None

    def step(self, obs: Observation) -> DriverCommand:
        cmd = self._inner.step(obs)
        v = max(obs.own.speed_mps, 0.0)
        if self.committed_at is not None:
            return DriverCommand(min(2.0, 2.0 * (obs.cruise_speed_mps - v)), decision="committed")
        zones = [
            (other, z)
            for other in obs.others.values()
            if (z := crossing_zone(obs.route, obs.own, obs.own_s_m, other)) is not None
            and obs.own_s_m < z.s_in_m
        ]
        if not zones:
            return cmd
        other, zone = zones[0]
        to_zone = zone.s_in_m - obs.own_s_m
        if other.speed_mps < SLOW_MPS and to_zone < self.decide_within_m:
            if self._slow_since is None:
                self._slow_since = obs.t_s
            if obs.t_s - self._slow_since >= self.decision_delay_s:
                self.committed_at = obs.t_s
                return DriverCommand(2.0, decision="committed")
        else:
            self._slow_since = None
        p = self._inner.profile
        a = cmd.accel_mps2
        if to_zone < 25.0:
            a = min(a, self.approach_mps - v)
        gap = to_zone - self.stop_before_m + p.standstill_gap_m
        a = min(a, idm_accel(p, v=v, v0=obs.cruise_speed_mps, gap_m=gap, dv_mps=v))
        return DriverCommand(max(a, -p.max_decel_mps2), decision=f"waiting for {other.id}")


def run_late(delta_s: float) -> tuple[RunLoop, dict[str, list[StateMsg]], Outcome, float | None]:
    """One troublemaker run (ψ* = +1.5 s) against the late VUT, δ = ``delta_s``."""
    concrete = catalog.get("left-turn").concrete({"target_pet_s": 1.5})
    driver = LateCommitDriver()
    field = Lockstep(scenario_key="left-turn", field_id=FIELD, vut=driver)
    link = field.client("worker")
    states: dict[str, list[StateMsg]] = {}

    def record(topic: Topic, message: Message, received: float) -> None:
        if isinstance(message, StateMsg):
            states.setdefault(message.participant, []).append(message)

    link.subscribe(all_participants(FIELD, "state"), record)
    field.run_for(0.3)
    loop = RunLoop(
        concrete, method="troublemaker", t_start_s=field.t_s,
        game_config=GameConfig(delta_s=delta_s),
    )  # fmt: skip
    cloud = CloudLoop(loop=loop, link=link, field_id=FIELD, run_id=1, clock=lambda: field.t_s)
    cloud.attach()
    cloud.start(cruise_speed_mps=None)
    finished: list[Outcome] = []
    next_cycle = [field.t_s]

    def tick(t: float) -> None:
        if finished or t < next_cycle[0] - 1e-9:
            return
        next_cycle[0] += CYCLE_S
        if (outcome := cloud.cycle(t)) is not None:
            finished.append(outcome)

    field.on_tick(tick)
    assert field.run_until(lambda: bool(finished), timeout_s=concrete.scenario.max_duration_s + 5)
    cloud.finish(finished[0])
    field.run_for(0.2)
    return loop, states, finished[0], driver.committed_at


def overlap(loop: RunLoop, states: dict[str, list[StateMsg]]) -> float | None:
    t = np.array([m.t for m in states["vut"]])

    def pose(pid: str) -> np.ndarray:
        ms = states[pid]
        ts = np.array([m.t for m in ms])
        return np.column_stack([
            np.interp(t, ts, [m.x_m for m in ms]),
            np.interp(t, ts, [m.y_m for m in ms]),
            np.interp(t, ts, np.unwrap([m.yaw_rad for m in ms])),
        ])  # fmt: skip

    size = {p.id: p.size for p in loop.scenario.participants}
    return first_collision(t, pose("vut"), size["vut"], pose("t1"), size["t1"])


@pytest.mark.parametrize("delta_s", [1.4, 1.6])
def test_the_fallback_no_longer_drives_the_target_into_a_committed_late_vut(
    delta_s: float,
) -> None:
    loop, states, outcome, committed_at = run_late(delta_s)
    result = loop.result()
    # The situation of the issue: δ fired, and the VUT had committed, near the area.
    assert result.rationality_check_fired
    assert committed_at is not None
    assert overlap(loop, states) is None
    # The shield did it: it stopped the target, whose plan would have entered while the VUT was
    # in the area (the VUT's measured passage).
    vut_pass = loop.passage_of("vut", "t1")
    assert vut_pass.t_in_s is not None and vut_pass.t_out_s is not None
    assert result.shield.stops > 0
    refused = [
        r.entry_s for _, _, r in loop.shield_events if r.action == "stop" and r.entry_s is not None
    ]
    assert any(vut_pass.t_in_s - 1.0 <= e <= vut_pass.t_out_s for e in refused)
    # ... and never made it clear the area in front of the VUT: it stopped, and went after it.
    assert result.shield.commits == 0
    target_pass = loop.passage_of("t1")
    assert target_pass.t_in_s is not None and target_pass.t_in_s > vut_pass.t_out_s
    assert result.first == "vut" and outcome.state == "completed"
