"""One run in lockstep: the simulated field and the cloud's loop on one simulated clock, in one
process, as fast as the CPU allows.  The same ``CloudLoop`` and ``RunLoop`` as on the wall clock.
"""

from __future__ import annotations

from dataclasses import dataclass

from engine.cloudloop import CYCLE_S, CloudLoop, Outcome
from mqtt_bridge.protocol import Message, StateMsg
from mqtt_bridge.topics import Topic, all_participants
from sim.lockstep import Lockstep
from sim.transport import Impairment
from solver.closedloop import RunLoop
from solver.result import RunResult
from solver.scenario import ConcreteScenario
from solver.site import Site
from solver.vut_fit import FollowerParams

FIELD = "lockstep"
SETTLE_BEFORE_START_S = 0.3


@dataclass(frozen=True)
class LockstepRun:
    outcome: Outcome
    result: RunResult
    vut_entered_conflict: bool
    predicted_pets: list[tuple[float, float]]
    """The live predicted PET of every cycle that had one: [(t, s)] on the simulated clock."""
    samples: dict[str, dict[str, list[float]]]
    """Per participant: t, x, y, yaw_rad, speed_mps, accel_mps2 as the field published them."""
    alarms: tuple[tuple[float, str], ...] = ()
    """What the cloud loop raised, with when (simulated clock)."""


def run_lockstep(
    concrete: ConcreteScenario,
    *,
    method: str,
    vut: str = "nominal",
    impairment: Impairment | None = None,
    seed: int = 0,
    run_id: int = 1,
    psi_command_s: float | None = None,
    site: Site | None = None,
    vut_model: FollowerParams | None = None,
) -> LockstepRun:
    field = Lockstep(
        scenario_key=concrete.scenario.key,
        field_id=FIELD,
        vut=vut,
        impairment=impairment,
        seed=seed,
    )
    for pid in concrete.start_s:  # the concrete scenario's start poses, not the defaults
        field.field.participants[pid].place(concrete.start_pose(pid))
    link = field.client("worker")
    samples: dict[str, dict[str, list[float]]] = {}

    def record(topic: Topic, message: Message, received: float) -> None:
        assert isinstance(message, StateMsg)
        s = samples.setdefault(
            message.participant,
            {k: [] for k in ("t", "x", "y", "yaw_rad", "speed_mps", "accel_mps2")},
        )
        for key, value in (
            ("t", message.t),
            ("x", message.x_m),
            ("y", message.y_m),
            ("yaw_rad", message.yaw_rad),
            ("speed_mps", message.speed_mps),
            ("accel_mps2", message.accel_mps2),
        ):
            s[key].append(value)

    link.subscribe(all_participants(FIELD, "state"), record)
    field.run_for(SETTLE_BEFORE_START_S)
    loop = RunLoop(
        concrete,
        method=method,
        t_start_s=field.t_s,
        psi_command_s=psi_command_s,
        vut_model=vut_model,
    )
    cloud = CloudLoop(
        loop=loop, link=link, field_id=FIELD, run_id=run_id, clock=lambda: field.t_s, site=site
    )
    cloud.attach()
    cloud.start(cruise_speed_mps=concrete.params.get("vut_cruise_speed_mps"))
    finished: list[Outcome] = []
    next_cycle = [field.t_s]

    def tick(t: float) -> None:
        if finished or t < next_cycle[0] - 1e-9:
            return
        next_cycle[0] += CYCLE_S
        outcome = cloud.cycle(t)
        if outcome is not None:
            finished.append(outcome)

    field.on_tick(tick)
    limit = concrete.scenario.max_duration_s + 5.0
    if not field.run_until(lambda: bool(finished), timeout_s=limit):
        finished.append(Outcome("aborted", f"lockstep run exceeded {limit:.0f} s"))
    cloud.finish(finished[0])
    field.run_for(0.2)
    return LockstepRun(
        outcome=finished[0],
        result=loop.result(),
        vut_entered_conflict=loop.passage_of(concrete.scenario.vut.id).t_in_s is not None,
        predicted_pets=list(loop.predicted_pets),
        samples=samples,
        alarms=tuple(cloud.alarms),
    )
