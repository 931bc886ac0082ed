"""The cloud's closed loop (solver.closedloop.RunLoop + mqtt_bridge.commands.Commander) on the
simulated field in lockstep: the same objects the real-time worker uses, on a simulated clock."""

from __future__ import annotations

from mqtt_bridge.commands import Commander
from mqtt_bridge.protocol import Message, StateMsg, TrajectoryPoint
from mqtt_bridge.topics import Topic, all_participants
from sim.lockstep import Lockstep
from sim.transport import Impairment
from solver.closedloop import RunLoop

CYCLE_S = 0.1


def baseline_run(vut: str, impairment: Impairment | None = None) -> dict[str, object]:
    ls = Lockstep(field_id="cl", vut=vut, impairment=impairment)
    concrete = ls.scenario.concrete({})
    loop = RunLoop(concrete, method="baseline", t_start_s=ls.t_s)
    link = ls.client("worker")
    commander = Commander(link, "cl")  # type: ignore[arg-type]

    def on_state(topic: Topic, m: Message, received: float) -> None:
        assert isinstance(m, StateMsg)
        loop.observe(m.participant, t_s=m.t, x_m=m.x_m, y_m=m.y_m, speed_mps=m.speed_mps)

    link.subscribe(all_participants("cl", "state"), on_state)
    ls.run_for(0.2)
    for p in ls.scenario.participants:
        commander.control(
            p.id, "start", run_id=1, cruise_speed_mps=8.0 if p.role == "vut" else None
        )
    done: list[str | None] = []
    next_cycle = [ls.t_s]

    def cycle(t: float) -> None:
        if done or t < next_cycle[0] - 1e-9:
            return
        next_cycle[0] += CYCLE_S
        out = loop.step(t)
        for pid, traj in out.trajectories.items():
            xs, ys, yaws = traj.cartesian(ls.scenario.path(pid))
            points = [
                TrajectoryPoint(x_m=x, y_m=y, yaw_rad=h, speed_mps=v, accel_mps2=a)
                for x, y, h, v, a in zip(xs, ys, yaws, traj.speed_mps, traj.accel_mps2, strict=True)
            ]
            commander.trajectory(pid, run_id=1, t0=traj.t0_s, dt_s=traj.dt_s, points=points)
        if out.done:
            done.append(out.done_reason)

    ls.on_tick(cycle)
    assert ls.run_until(lambda: bool(done), timeout_s=45.0)
    assert ls.field.participants["t1"].watchdog == "ok"
    return loop.result()


def test_baseline_closed_loop_in_lockstep():
    result = baseline_run("nominal")
    assert result["valid"], result
    assert result["trigger_t_s"] is not None


def test_closed_loop_survives_injected_latency():
    result = baseline_run("nominal", Impairment(mean_latency_s=0.05, jitter_s=0.02, loss=0.02))
    assert result["valid"], result
