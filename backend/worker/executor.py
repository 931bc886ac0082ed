"""The solver worker's real-time adapter: one run's ``CloudLoop`` over MQTT at 10 Hz on the
wall clock, then the outcome written to the database through the worker's outbox, so that a run
that ends while the database is away (or a worker killed before it came back) keeps its
result."""

from __future__ import annotations

import logging
import time
from typing import Any, Literal, cast

from backend.field.site import field_site
from backend.runs import service as runs
from backend.runs.records import MetricValue, RunOutcome
from config.settings import Settings
from db.outbox import Outbox
from db.session import session_scope
from engine.cloudloop import CYCLE_S, CloudLoop, Outcome
from mqtt_bridge.client import MqttLink
from mqtt_bridge.pacing import FixedRate
from solver import catalog
from solver.closedloop import RunLoop

log = logging.getLogger(__name__)
# How long a finished run's job waits for its outcome to be committed before it lets go (the
# outbox goes on trying; the log then says the result is waiting for the database).
COMMIT_WAIT_S = 2.0


def run_metrics(result: dict[str, Any]) -> list[dict[str, Any]]:
    """The run's metric rows: its PETs, and where it aimed at a ψ* (method troublemaker) the
    signed PET against it as its expected value and the error |ψ − ψ*|."""
    target = result.get("target_pet_s")
    rows = [
        {"name": "min_pet_s", "value": result.get("min_pet_s"), "expected": None, "units": "s"},
        {
            "name": "signed_pet_s",
            "value": result.get("signed_pet_s"),
            "expected": target,
            "units": "s",
        },
        {
            "name": "min_predicted_pet_s",
            "value": result.get("min_predicted_pet_s"),
            "expected": None,
            "units": "s",
        },
    ]
    if target is not None:
        rows.append(
            {
                "name": "pet_error_s",
                "value": result.get("pet_error_s"),
                "expected": 0.0,
                "units": "s",
            }
        )
    return rows


def execute(run_id: int, settings: Settings, *, outbox: Outbox) -> None:
    assert settings.database_url is not None
    with session_scope(settings.database_url) as session:
        run = runs.get_run(session, run_id)
        if run.state != "running":
            log.warning("run %s is %s, not running: nothing to do", run_id, run.state)
            return
        scenario_key, method, params = run.scenario_key, run.method, dict(run.params)
        command = run.psi_command_s  # decided when the run was started (backend/runs/workflows.py)
    concrete = catalog.get(scenario_key).concrete(params)
    loop = RunLoop(concrete, method=method, t_start_s=time.time(), psi_command_s=command)
    mqtt_user, mqtt_password = settings.mqtt_account("cloud-worker")
    link = MqttLink(
        settings.effective_mqtt_url,
        client_id=f"tm-worker-run{run_id}",
        username=mqtt_user,
        password=mqtt_password,
    )
    timing = {"ms": 0.0}
    cloud = CloudLoop(
        loop=loop,
        link=link,
        field_id=settings.field_id,
        run_id=run_id,
        clock=time.time,
        cycle_ms=lambda: timing["ms"],
        site=field_site(settings),  # its geofences, if the field has a site
        rtk_loss_s=settings.rtk_loss_s,
    )
    cloud.attach()
    link.connect()
    outcome = Outcome("aborted", "worker failed")
    try:
        cloud.start(cruise_speed_mps=params.get("vut_cruise_speed_mps"))
        outcome = drive_realtime(cloud, timing, run_id)
    except Exception as exc:
        log.exception("run %s failed", run_id)
        outcome = Outcome("aborted", f"worker error: {exc}")
        raise
    finally:
        cloud.finish(outcome)
        _finish(outbox, run_id, outcome, loop, alarms=cloud.alarms)
        link.close()


def drive_realtime(cloud: CloudLoop, timing: dict[str, float], run_id: int) -> Outcome:
    """Cycle ``cloud`` at 10 Hz on the wall clock until the run is over."""
    rate = FixedRate(CYCLE_S, what=f"run {run_id}: the cycle", logger=log)
    while True:
        started = time.perf_counter()
        outcome = cloud.cycle(time.time())
        timing["ms"] = (time.perf_counter() - started) * 1000.0
        if outcome is not None:
            return outcome
        rate.wait()


def _finish(
    outbox: Outbox,
    run_id: int,
    outcome: Outcome,
    loop: RunLoop,
    *,
    alarms: list[tuple[float, str]] | None = None,
) -> None:
    """The outcome, the result, the metrics and the final transition: one outbox record.
    ``alarms``: each distinct alarm the run raised, with when (unix s), into the result."""
    result = {
        **loop.result().to_json(),
        "end_reason": outcome.reason,
        "alarms": [{"at": at, "alarm": text} for at, text in alarms or []],
    }
    record = RunOutcome(
        run_id=run_id,
        state=cast(Literal["completed", "aborted"], outcome.state),
        reason=outcome.reason,
        result=result,
        metrics=[MetricValue(**m) for m in run_metrics(result)],
    )
    outbox.submit(record)
    pet = result.get("min_pet_s")
    if outbox.wait_applied(record.key, COMMIT_WAIT_S):
        log.info("run %s %s: %s (PET %s s)", run_id, outcome.state, outcome.reason, pet)
    else:
        log.warning(
            "run %s %s: %s (PET %s s); the database is away: the result waits in %s",
            run_id,
            outcome.state,
            outcome.reason,
            pet,
            outbox.spool,
        )
