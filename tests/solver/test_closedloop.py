"""RunLoop with method "troublemaker" on the simulated field in lockstep (sim.lockstep): the game,
motion planning and the safe output against the built-in ``nominal`` VUT, a gap-acceptance driver
that is not the planner's model of the VUT."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from engine.cloudloop import trajectory_points
from mqtt_bridge.commands import Commander
from mqtt_bridge.protocol import Message, StateMsg
from mqtt_bridge.topics import Topic, all_participants
from sim.lockstep import Lockstep
from sim.vut import DriverCommand, DriverModel, Observation
from solver import catalog
from solver.closedloop import RunLoop, StepOutput
from solver.result import RunResult

CYCLE_S = 0.1
FIELD = "cl"


@dataclass
class Run:
    result: RunResult
    outputs: list[StepOutput]
    loop: RunLoop


def lockstep_run(method: str, params: dict[str, float], vut: str | DriverModel = "nominal") -> Run:
    """One run on the lockstep field, the cloud's loop cycling at 10 Hz of simulated time."""
    ls = Lockstep(field_id=FIELD, vut=vut)
    concrete = ls.scenario.concrete(params)
    for pid in concrete.start_s:
        ls.field.participants[pid].place(concrete.start_pose(pid))
    ls.run_for(0.3)
    loop = RunLoop(concrete, method=method, t_start_s=ls.t_s)
    link = ls.client("worker")
    commander = Commander(link, FIELD)  # type: ignore[arg-type]

    def on_state(topic: Topic, m: Message, received: float) -> None:
        assert isinstance(m, StateMsg)
        loop.observe(m.participant, t_s=m.t, x_m=m.x_m, y_m=m.y_m, speed_mps=m.speed_mps)

    link.subscribe(all_participants(FIELD, "state"), on_state)
    ls.run_for(0.2)
    cruise = concrete.params.get("vut_cruise_speed_mps")
    for p in ls.scenario.participants:
        commander.control(
            p.id, "start", run_id=1, cruise_speed_mps=cruise if p.role == "vut" else None
        )
    outputs: list[StepOutput] = []
    next_cycle = [ls.t_s]

    def cycle(t: float) -> None:
        if (outputs and outputs[-1].done) or t < next_cycle[0] - 1e-9:
            return
        next_cycle[0] += CYCLE_S
        out = loop.step(t)
        outputs.append(out)
        for pid, traj in out.trajectories.items():
            points = trajectory_points(traj, ls.scenario.path(pid))
            commander.trajectory(pid, run_id=1, t0=traj.t0_s, dt_s=traj.dt_s, points=points)

    ls.on_tick(cycle)
    assert ls.run_until(lambda: bool(outputs) and outputs[-1].done, timeout_s=45.0)
    assert ls.field.participants["t1"].watchdog == "ok"
    return Run(loop.result(), outputs, loop)


@pytest.fixture(scope="module")
def baseline() -> RunResult:
    return lockstep_run("baseline", {}).result


def test_the_baseline_predicts_the_signed_pet_too(baseline: RunResult) -> None:
    """The constant-speed prediction is signed as the measured ψ is: its closest prediction
    says who was to pass first.  (Here the shield holds the target for a VUT that could no
    longer stop, and the VUT passes first: ψ about +1.4 s.)"""
    assert baseline.signed_pet_s is not None and baseline.signed_pet_s != 0.0, baseline
    psi = baseline.min_predicted_psi_s
    assert psi is not None and baseline.min_predicted_pet_s is not None
    assert abs(psi) == pytest.approx(abs(baseline.min_predicted_pet_s), abs=1e-3)
    assert np.sign(psi) == np.sign(baseline.signed_pet_s), baseline


def _realised(psi_target: float) -> Run:
    run = lockstep_run("troublemaker", {"target_pet_s": psi_target})
    r = run.result
    assert r.valid, r
    assert r.target_pet_s == psi_target
    assert r.signed_pet_s is not None and abs(r.signed_pet_s - psi_target) <= 0.25, r
    assert r.first == ("vut" if psi_target > 0 else "target")
    return run


@pytest.mark.slow
@pytest.mark.parametrize("psi_target", [-2.0, 3.0, 4.0])
def test_troublemaker_realises_the_requested_pet_far_better_than_the_baseline(
    baseline: RunResult, psi_target: float
) -> None:
    # The baseline's PET is whatever its trigger gives (+1.4 s here: the shield holds its
    # target until the VUT, which could be at the area before the target has crossed, is
    # through; -3.5 s before the shield); the game aims at ψ*.
    # ψ* near -1.5 s is not reachable against this VUT: it yields unless the target clears its
    # path at least 1.5 s before it arrives, and then restarts (docs/method.md §8).
    run = _realised(psi_target)
    r = run.result
    assert r.signed_pet_s is not None and baseline.signed_pet_s is not None
    error = abs(r.signed_pet_s - psi_target)
    baseline_error = abs(baseline.signed_pet_s - psi_target)
    assert baseline_error > 1.0, baseline  # else this is no comparison: pick another ψ*
    assert error < baseline_error / 4.0, (error, baseline_error)
    planner = r.planner
    assert planner is not None
    assert planner.failed_solves == 0 and planner.fallbacks == 0, planner
    assert planner.cycles == len(run.outputs)
    assert planner.final_strategy == ("yield" if psi_target > 0 else "rush")
    # Every cycle sent a trajectory for the target and said what the game decided.
    assert all(
        "t1" in out.trajectories and out.strategy in ("rush", "yield") for out in run.outputs
    )
    assert all(out.predicted_signed_pet_s is not None for out in run.outputs)
    # The closest prediction carries the sign of the realised ψ: who was to pass first.
    assert r.min_predicted_psi_s is not None and r.min_predicted_pet_s is not None
    assert abs(r.min_predicted_psi_s) == pytest.approx(r.min_predicted_pet_s, abs=1e-3)
    assert (r.min_predicted_psi_s > 0) == (psi_target > 0), r
    assert not r.rationality_check_fired


@pytest.mark.slow
def test_a_deep_rush_is_realised_too() -> None:
    """ψ* = -4 s: the target passes well before the VUT (no baseline comparison here: its
    trigger happens to land near -3.5 s)."""
    r = _realised(-4.0).result
    assert r.planner is not None and r.planner.final_strategy == "rush"
    assert not r.rationality_check_fired


class _NeverEnters:
    """A VUT that drives up to the conflict area, creeps on at 0.5 m/s from 11 m before it and
    stops for good 3 m before it (nearer, the shield would never let the target pass: a VUT
    at rest within ~2.3 m of the area could be in it before the target is through).  It keeps
    moving while the target waits, so this is no standoff (solver.standoff: both at rest): the
    game's δ must end the deadlock.  (A VUT that stands before the area while the target waits
    is a standoff, which the target resolves within 3 s: tests/sim/test_standoff_closed_loop.py.)
    """

    default_cruise_speed_mps = 6.0

    def __init__(self) -> None:
        occupancy = catalog.get("left-turn").occupancy("vut", "t1")
        self._creep_at_m = occupancy.s_in_m - 11.0
        self._stop_at_m = occupancy.s_in_m - 3.0

    def reset(self) -> None:
        pass

    def step(self, obs: Observation) -> DriverCommand:
        v = obs.own.speed_mps
        if obs.own_s_m >= self._stop_at_m:
            return DriverCommand(-3.0 if v > 0.05 else 0.0, decision="waiting")
        gap = self._creep_at_m - obs.own_s_m
        wanted = 0.5 if gap <= 0.5 else min(obs.cruise_speed_mps, (2.0 * 2.0 * gap) ** 0.5)
        return DriverCommand(max(-3.0, min(1.5, 1.5 * (wanted - v))), decision="approaching")


@pytest.mark.slow
def test_rationality_check_ends_a_deadlock_and_the_target_drives_on() -> None:
    # The target yields (ψ* > 0) to a VUT that never comes: after δ of interaction the game
    # stops, the target returns to its reference speed and passes.
    run = lockstep_run("troublemaker", {"target_pet_s": 2.0}, vut=_NeverEnters())
    r = run.result
    assert r.rationality_check_fired, r
    assert run.loop.passage_of("t1").t_out_s is not None  # the target went through
    assert run.loop.passage_of("vut").t_in_s is None
    assert run.outputs[-1].done_reason is not None and "time limit" in run.outputs[-1].done_reason
    assert not r.valid
    assert r.standoff is None
    assert r.planner is not None and r.planner.failed_solves == 0


def test_an_unknown_method_is_refused() -> None:
    concrete = catalog.get("left-turn").concrete({})
    with pytest.raises(ValueError, match="not one of"):
        RunLoop(concrete, method="worst-case", t_start_s=0.0)


def test_a_troublemaker_loop_without_states_sends_nothing() -> None:
    loop = RunLoop(catalog.get("left-turn").concrete({}), method="troublemaker", t_start_s=0.0)
    out = loop.step(0.5)
    assert out.trajectories == {} and out.strategy is None and not out.done
    assert loop.result().planner.cycles == 0  # type: ignore[union-attr]


def _observe_at(loop: RunLoop, t_s: float, arcs: dict[str, tuple[float, float]]) -> None:
    """Both participants at arc length s with speed v on their own paths, at t_s."""
    for pid, (s, v) in arcs.items():
        x, y = loop.scenario.path(pid).point_at(s)
        loop.observe(pid, t_s=t_s, x_m=float(x), y_m=float(y), speed_mps=v)


@pytest.mark.parametrize("method", ["troublemaker", "baseline"])
def test_a_target_standing_in_the_area_creeps_out_and_stops_if_the_vut_comes(
    method: str,
) -> None:
    scenario = catalog.get("left-turn")
    loop = RunLoop(scenario.concrete({"target_pet_s": 2.0}), method=method, t_start_s=0.0)
    target_in = scenario.occupancy("t1").s_in_m
    vut_in = scenario.occupancy("vut", "t1").s_in_m
    waiting = {"t1": (target_in + 1.0, 0.0), "vut": (vut_in - 3.0, 0.0)}
    outs = []
    for k in range(30):  # both stand, the target in the area, the VUT 3 m before it
        t = 5.0 + 0.1 * k
        _observe_at(loop, t - 0.02, waiting)
        outs.append(loop.step(t))
    decided = loop.standoffs["t1"]
    assert decided.action == "clear" and decided.decided_at_s - 5.0 <= 1.6 + 1e-9
    out = outs[-1]
    assert out.alarm == "standoff at the conflict area: target t1 clears the area"
    assert method == "baseline" or out.strategy == "standoff: clear"
    creep = out.trajectories["t1"]
    assert creep.v[0] < 0.3 and 0.9 < creep.v[-1] <= 1.0 + 1e-9
    assert creep.s[-1] > creep.s[0] + 1.0  # it drives on, out of the area
    assert not out.done
    # The VUT moves off towards the area: the standoff gives up, the run ends, and the target,
    # in the VUT's path, does not stand there: the shield has it clear the area at full
    # acceleration (solver/shield.py, commit; docs/method.md §11).
    _observe_at(loop, 8.08, {"t1": (target_in + 1.5, 0.8), "vut": (vut_in - 0.3, 1.0)})
    out = loop.step(8.1)
    assert out.shield["t1"].action == "commit"
    clear = out.trajectories["t1"]
    assert np.all(np.diff(clear.v) >= -1e-12) and clear.s[-1] > scenario.occupancy("t1").s_out_m
    assert out.done and out.done_reason == (
        "standoff at the conflict area: target t1 stopped clearing, the VUT moved towards its"
        " path; run stopped"
    )
    assert loop.result().invalid_reason == "standoff at the conflict area (t1 clear, unresolved)"
