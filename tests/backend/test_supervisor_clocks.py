"""Arming with skewed participant clocks: the supervisor's readiness checks on a simulated field
(lockstep, in-memory bus through the codec, a real LiveHub), without a database."""

from __future__ import annotations

import pytest

from backend.field.readiness import Tolerances
from backend.field.supervisor import TICK_S, FieldSupervisor
from backend.live.hub import LiveHub
from mqtt_bridge.commands import Commander
from sim.lockstep import Lockstep
from sim.transport import Impairment, LinkOutage
from solver.scenario import Pose

TOL = Tolerances(fresh_state_s=0.5, position_m=1.0, yaw_rad=0.2)


def supervised(offsets: dict[str, float], outage: LinkOutage | None = None):  # type: ignore[no-untyped-def]
    field = Lockstep(
        field_id="skew",
        impairment=Impairment(mean_latency_s=0.02, jitter_s=0.005, clock_offsets_s=offsets),
        outages={"vut": outage} if outage else None,
    )
    hub = LiveHub("skew")
    hub.attach(field.client("api"))  # type: ignore[arg-type]
    supervisor = FieldSupervisor(
        database_url="postgresql://unused",
        field_id="skew",
        hub=hub,
        commander=Commander(field.client("cmd"), "skew", clock=lambda: field.t_s),
        tolerances=TOL,
    )
    last = [field.t_s]

    def tick(t: float) -> None:
        if t - last[0] >= TICK_S - 1e-9:  # the supervisor's 5 Hz
            supervisor.observe_clocks()
            last[0] = t

    field.on_tick(tick)
    concrete = field.scenario.concrete({})
    poses: dict[str, Pose] = {pid: concrete.start_pose(pid) for pid in concrete.start_s}
    return field, supervisor, poses


@pytest.mark.parametrize("skew_s", [3.0, -3.0])
def test_skewed_clocks_arm_and_a_silent_one_does_not(skew_s: float) -> None:
    outage = LinkOutage()
    field, supervisor, poses = supervised({"vut": skew_s, "t1": -skew_s}, outage)
    field.run_for(5.0)
    assert supervisor.problems(poses, now=field.t_s) == ([], [])
    vut = supervisor.clocks.estimate("vut")
    assert vut is not None
    # Late by the link's smallest latency (20 ms mean, 5 ms jitter): a few ms to ~20 ms.
    assert 0.0 < vut.offset_s + skew_s < 0.02

    outage.cut(field.t_s, 1.0)
    field.run_for(0.7)
    presence, _ = supervisor.problems(poses, now=field.t_s)
    assert len(presence) == 1 and presence[0].startswith("vut: no state for")
    field.run_for(0.8)  # the link is back; what it held arrives in a burst, then fresh states
    assert supervisor.problems(poses, now=field.t_s) == ([], [])
