"""A standoff at the conflict area in lockstep (issue 13, item 10): a VUT that stops before the
area and waits for the target to pass, against a target whose plan (ψ* > 0: the VUT first)
waits for the VUT.  Before the fix both stood still until the game's δ released the target
(4-5 s here; 28 s on the field, until the run's time limit), with no alarm.  Now the target
yields within 3 s of both being at rest, the operator's planner messages carry an alarm, and
the run ends before the time limit without a collision."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from backend.live.hub import planner_frame
from engine.cloudloop import CYCLE_S, CloudLoop, Outcome
from mqtt_bridge.protocol import Message, PlannerMsg, StateMsg
from mqtt_bridge.topics import Topic, all_participants, field_topic
from sim.generic_driver import GenericDriver, crossing_zone, idm_accel, profile
from sim.lockstep import Lockstep
from sim.vut import DriverCommand, Observation
from solver import catalog
from solver.closedloop import RunLoop
from solver.metrics import first_collision
from solver.standoff import NEAR_M, RESOLVE_WITHIN_S, REST_SPEED_MPS

FIELD = "standoff"


class StopAndWaitDriver:
    """The nominal generic driver, except that it stops ``stop_before_m`` before the conflict
    zone of any vehicle that has not passed it and waits there until it has (a moving or a
    standing one alike: a VUT whose ADS will not enter while an object is near its path).  With
    ``patience_s`` it goes once it has waited that long at rest: a driver who takes the way a
    standing target gives it."""

    default_cruise_speed_mps = 8.0

    def __init__(self, patience_s: float = math.inf, stop_before_m: float = 2.0) -> None:
        self.patience_s = patience_s
        self.stop_before_m = stop_before_m
        self._inner = GenericDriver(profile("nominal"))
        self.reset()

    def reset(self) -> None:
        self._inner.reset()
        self._rest_since: float | None = None
        self._going = False

    def step(self, obs: Observation) -> DriverCommand:
        cmd = self._inner.step(obs)
        v = max(obs.own.speed_mps, 0.0)
        if v >= REST_SPEED_MPS:
            self._rest_since = None
        elif self._rest_since is None:
            self._rest_since = obs.t_s
        if self._rest_since is not None and obs.t_s - self._rest_since >= self.patience_s:
            self._going = True
        if self._going:
            return cmd  # it has stopped waiting and drives as the generic driver does
        p = self._inner.profile
        for other in obs.others.values():
            zone = crossing_zone(obs.route, obs.own, obs.own_s_m, other)
            if zone is None or obs.own_s_m > zone.s_in_m - self.stop_before_m + 0.5:
                continue
            gap = zone.s_in_m - self.stop_before_m - obs.own_s_m + p.standstill_gap_m
            a = idm_accel(p, v=v, v0=obs.cruise_speed_mps, gap_m=gap, dv_mps=v)
            if a < cmd.accel_mps2:
                cmd = DriverCommand(max(a, -p.max_decel_mps2), decision=f"waiting for {other.id}")
        return cmd


@dataclass
class Run:
    outcome: Outcome
    loop: RunLoop
    cloud: CloudLoop
    t_start_s: float
    t_end_s: float
    states: dict[str, list[StateMsg]]
    planner: list[PlannerMsg]


def run_standoff(driver: StopAndWaitDriver, *, psi_target_s: float = 1.5) -> Run:
    """One troublemaker run in lockstep, as engine.lockstep runs it, recording the
    states and the planner messages the operator's live view receives."""
    concrete = catalog.get("left-turn").concrete({"target_pet_s": psi_target_s})
    field = Lockstep(scenario_key="left-turn", field_id=FIELD, vut=driver)
    link = field.client("worker")
    states: dict[str, list[StateMsg]] = {}
    planner: list[PlannerMsg] = []

    def record(topic: Topic, message: Message, received: float) -> None:
        if isinstance(message, StateMsg):
            states.setdefault(message.participant, []).append(message)
        elif isinstance(message, PlannerMsg):
            planner.append(message)

    link.subscribe(all_participants(FIELD, "state"), record)
    link.subscribe(field_topic(FIELD, "planner"), record)
    field.run_for(0.3)
    t_start = field.t_s
    loop = RunLoop(concrete, method="troublemaker", t_start_s=t_start)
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
    t_end = field.t_s
    cloud.finish(finished[0])
    field.run_for(0.2)
    return Run(finished[0], loop, cloud, t_start, t_end, states, planner)


def series(run: Run, pid: str, t: np.ndarray) -> dict[str, np.ndarray]:
    msgs = run.states[pid]
    ts = np.array([m.t for m in msgs])
    yaw = np.unwrap([m.yaw_rad for m in msgs])
    return {
        "speed": np.interp(t, ts, [m.speed_mps for m in msgs]),
        "pose": np.column_stack(
            [
                np.interp(t, ts, [m.x_m for m in msgs]),
                np.interp(t, ts, [m.y_m for m in msgs]),
                np.interp(t, ts, yaw),
            ]
        ),
    }


def both_at_rest_since(run: Run, t: np.ndarray, vut: dict, target: dict) -> float:
    """The start of the stretch of both at rest near the area that ended in the standoff,
    measured from the published states alone."""
    scenario = run.loop.scenario
    near = []
    for pid, s in (("vut", vut), ("t1", target)):
        path = scenario.path(pid)
        occ = scenario.occupancy(pid, None if pid == "t1" else "t1")
        arc = np.array([path.to_frenet(x, y)[0] for x, y, _ in s["pose"]])
        near.append((occ.s_in_m - arc <= NEAR_M) & (arc < occ.s_out_m))
    rest = (vut["speed"] < REST_SPEED_MPS) & (target["speed"] < REST_SPEED_MPS) & near[0] & near[1]
    decided = run.loop.standoffs["t1"].decided_at_s
    k = int(np.searchsorted(t, decided)) - 1
    assert rest[k], "both must be at rest near the area when the standoff is decided"
    while k > 0 and rest[k - 1]:
        k -= 1
    return float(t[k])


def checks(run: Run) -> tuple[np.ndarray, dict, dict]:
    """What every standoff run must show: no collision, and the target's decision within
    RESOLVE_WITHIN_S of both being at rest, with the alarm in the planner messages from then."""
    t = np.array([m.t for m in run.states["vut"]])
    vut, target = series(run, "vut", t), series(run, "t1", t)
    scenario = run.loop.scenario
    size = {p.id: p.size for p in scenario.participants}
    assert first_collision(t, vut["pose"], size["vut"], target["pose"], size["t1"]) is None
    standoff = run.loop.standoffs["t1"]
    assert standoff.action == "yield"
    began = both_at_rest_since(run, t, vut, target)
    assert standoff.decided_at_s - began <= RESOLVE_WITHIN_S
    alarmed = [m for m in run.planner if m.alarm is not None]
    assert alarmed, "the operator saw no alarm"
    assert alarmed[0].t <= standoff.decided_at_s + CYCLE_S
    assert alarmed[0].alarm == "standoff at the conflict area: target t1 yields"
    assert planner_frame(alarmed[0])["alarm"] == alarmed[0].alarm  # the live hub forwards it
    over = standoff.over_at_s
    assert over is not None
    assert all(m.strategy == "standoff: yield" for m in alarmed if m.t < over)
    assert run.t_end_s - run.t_start_s < scenario.max_duration_s
    assert run.cloud.alarms[0][1] == "standoff at the conflict area: target t1 yields"
    return t, vut, target


@pytest.mark.parametrize("stop_before_m", [2.0, 15.0])
def test_a_vut_that_never_takes_the_way_ends_the_run_with_the_target_holding(
    stop_before_m: float,
) -> None:
    # 15 m out the game's δ guard never saw the deadlock: both stood until the time limit.
    run = run_standoff(StopAndWaitDriver(stop_before_m=stop_before_m))
    t, _, target = checks(run)
    standoff = run.loop.standoffs["t1"]
    assert standoff.unresolved_at_s is not None
    # From its decision on the target stands: it never drove at the waiting VUT.
    after = t >= standoff.decided_at_s
    assert np.all(target["speed"][after] < REST_SPEED_MPS)
    assert run.outcome.state == "completed"
    assert run.outcome.reason == (
        "standoff at the conflict area: target t1 yielded, the VUT did not take the way;"
        " run stopped"
    )
    assert run.planner[-1].alarm == run.outcome.reason
    result = run.loop.result()
    assert result.valid is False
    assert result.invalid_reason == "standoff at the conflict area (t1 yield, unresolved)"
    assert result.standoff_resolved_at_s is None


def test_a_vut_that_takes_the_given_way_passes_first_and_the_run_ends_normally() -> None:
    run = run_standoff(StopAndWaitDriver(patience_s=3.0))
    t, _, target = checks(run)
    standoff = run.loop.standoffs["t1"]
    assert standoff.resolved_at_s is not None and standoff.released_at_s is not None
    assert standoff.unresolved_at_s is None
    # The target held until the VUT had left the area, then crossed behind it.
    held = (t >= standoff.decided_at_s) & (t <= standoff.released_at_s)
    assert np.all(target["speed"][held] < REST_SPEED_MPS)
    assert run.outcome.reason == "every participant has left the conflict area"
    result = run.loop.result()
    assert result.first == "vut"
    assert result.valid is False
    assert result.invalid_reason == "standoff at the conflict area (t1 yield)"
    assert result.standoff_resolved_at_s == round(standoff.resolved_at_s - run.t_start_s, 3)
    # The alarm says what happened, and lingers a few seconds after the standoff is over.
    texts = {m.alarm for m in run.planner if m.alarm}
    assert "standoff at the conflict area: target t1 yielded, the VUT has the way" in texts
    last_alarm = max(m.t for m in run.planner if m.alarm)
    assert last_alarm > standoff.released_at_s + 1.0
