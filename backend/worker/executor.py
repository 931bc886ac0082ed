"""The solver worker's real-time adapter: one run's closed loop over MQTT.

It starts the participants, feeds their 20 Hz states into ``solver.closedloop.RunLoop``, sends
the target trajectories at 10 Hz, watches for stale links and for stop / e-stop from the backend,
and writes the outcome.  Nothing here decides *what* the target does; the RunLoop does.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

from backend.errors import Conflict
from backend.runs import service as runs
from db.session import session_scope
from mqtt_bridge.client import MqttLink
from mqtt_bridge.commands import Commander
from mqtt_bridge.protocol import Message, RunControlMsg, StateMsg, TrajectoryPoint
from mqtt_bridge.topics import Topic, all_participants, field_topic
from solver import catalog
from solver.closedloop import RunLoop
from troublemaker.settings import Settings

log = logging.getLogger(__name__)

CYCLE_S = 0.1
STALE_S = 0.5
# Participants need a moment to act on "start" before their silence means anything.
START_GRACE_S = 1.0


@dataclass
class _Shared:
    """What the network thread hands to the loop thread."""

    lock: threading.Lock
    last_seen: dict[str, float]
    stop_reason: str | None = None
    emergency: bool = False


def execute(run_id: int, settings: Settings) -> None:
    assert settings.database_url is not None
    with session_scope(settings.database_url) as session:
        run = runs.get_run(session, run_id)
        if run.state != "running":
            log.warning("run %s is %s, not running: nothing to do", run_id, run.state)
            return
        scenario_key, method, params = run.scenario_key, run.method, dict(run.params)
    concrete = catalog.get(scenario_key).concrete(params)
    scenario = concrete.scenario
    participants = [p.id for p in scenario.participants]
    t_start = time.time()
    loop = RunLoop(concrete, method=method, t_start_s=t_start)
    shared = _Shared(lock=threading.Lock(), last_seen={})

    def on_state(topic: Topic, message: Message, received: float) -> None:
        assert isinstance(message, StateMsg)
        with shared.lock:
            loop.observe(
                message.participant,
                t_s=message.t,
                x_m=message.x_m,
                y_m=message.y_m,
                speed_mps=message.speed_mps,
            )
            shared.last_seen[message.participant] = received

    def on_run_control(topic: Topic, message: Message, received: float) -> None:
        assert isinstance(message, RunControlMsg)
        if message.run_id == run_id:
            with shared.lock:
                shared.stop_reason = message.reason or f"{message.action} from the backend"
                shared.emergency = message.action == "estop"

    link = MqttLink(
        settings.effective_mqtt_url,
        client_id=f"tm-worker-run{run_id}",
        username=settings.mqtt_username,
        password=settings.mqtt_password,
    )
    link.subscribe(all_participants(settings.field_id, "state"), on_state)
    link.subscribe(field_topic(settings.field_id, "run_control"), on_run_control, qos=1)
    link.connect()
    commander = Commander(link, settings.field_id)
    outcome: tuple[str, str | None] = ("aborted", "worker failed")
    try:
        cruise = params.get("vut_cruise_speed_mps")
        for p in scenario.participants:
            commander.control(
                p.id, "start", run_id=run_id, cruise_speed_mps=cruise if p.role == "vut" else None
            )
        outcome = _drive(loop, commander, shared, run_id, participants, t_start)
    except Exception as exc:
        log.exception("run %s failed", run_id)
        outcome = ("aborted", f"worker error: {exc}")
        raise
    finally:
        with shared.lock:
            emergency = shared.emergency
        for pid in participants:
            commander.control(pid, "estop" if emergency else "stop", run_id=run_id)
        _finish(settings, run_id, outcome, loop)
        link.close()


def _drive(
    loop: RunLoop,
    commander: Commander,
    shared: _Shared,
    run_id: int,
    participants: list[str],
    t_start: float,
) -> tuple[str, str | None]:
    scenario = loop.scenario
    next_tick = time.monotonic()
    while True:
        now = time.time()
        with shared.lock:
            if shared.stop_reason is not None:
                return "aborted", shared.stop_reason
            if now - t_start > START_GRACE_S:
                for pid in participants:
                    age = now - shared.last_seen.get(pid, t_start)
                    if age > STALE_S:
                        return "aborted", f"{pid}: no state for {age * 1000:.0f} ms, run aborted"
            t_cycle = time.perf_counter()
            out = loop.step(now)
        for pid, trajectory in out.trajectories.items():
            path = scenario.path(pid)
            xs, ys, yaws = trajectory.cartesian(path)
            points = [
                TrajectoryPoint(
                    x_m=float(x),
                    y_m=float(y),
                    yaw_rad=float(yaw),
                    speed_mps=float(v),
                    accel_mps2=float(a),
                )
                for x, y, yaw, v, a in zip(
                    xs, ys, yaws, trajectory.speed_mps, trajectory.accel_mps2, strict=True
                )
            ]
            commander.trajectory(
                pid, run_id=run_id, t0=trajectory.t0_s, dt_s=trajectory.dt_s, points=points
            )
            commander.planner(
                pid,
                run_id=run_id,
                predicted_pet_s=out.predicted_pet_s,
                strategy=out.strategy,
                plan_xy=[(p.x_m, p.y_m) for p in points],
                cycle_ms=(time.perf_counter() - t_cycle) * 1000.0,
            )
        if out.done:
            return "completed", out.done_reason
        next_tick += CYCLE_S
        delay = next_tick - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            log.warning("run %s: cycle overran by %.0f ms", run_id, -delay * 1000)
            next_tick = time.monotonic()


def _finish(
    settings: Settings, run_id: int, outcome: tuple[str, str | None], loop: RunLoop
) -> None:
    state, reason = outcome
    result = loop.result()
    result["end_reason"] = reason
    assert settings.database_url is not None
    with session_scope(settings.database_url) as session:
        try:
            runs.transition(
                session,
                run_id,
                state,
                actor="worker",
                reason=reason,
                expect=("running",),
                result=result,
            )
        except Conflict:
            # Already aborted by the backend (stop / e-stop): keep its reason, add the data.
            run = runs.get_run(session, run_id, lock=True)
            run.result = result
            return
        runs.record_metrics(
            session,
            run_id,
            [
                {"name": "min_pet_s", "value": result["min_pet_s"], "expected": None, "units": "s"},
                {
                    "name": "signed_pet_s",
                    "value": result["signed_pet_s"],
                    "expected": None,
                    "units": "s",
                },
                {
                    "name": "min_predicted_pet_s",
                    "value": result["min_predicted_pet_s"],
                    "expected": None,
                    "units": "s",
                },
            ],
        )
    log.info("run %s %s: %s (PET %s s)", run_id, state, reason, result["min_pet_s"])
