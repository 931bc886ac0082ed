"""Runs: scheduling, the queue order, and every state transition (with its RunEvent).

Every change written here is announced to the live hub (``backend/runs/events.py``) in the
same transaction: whoever writes a run through these functions cannot forget to tell.
"""

from __future__ import annotations

import time
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.errors import Conflict, Invalid, NotFound
from backend.runs.events import announce
from backend.runs.schemas import MetricOut
from backend.runs.states import ACTIVE, STAMPS, TERMINAL, allowed
from backend.scenarios.service import get_scenario
from db.models import Metric, Run, RunEvent
from solver.scenario import ScenarioError


def create_run(
    session: Session,
    *,
    field_id: str,
    scenario_key: str,
    method: str,
    params: dict[str, float],
    actor: str,
    campaign_id: int | None = None,
    psi_target_s: float | None = None,
    weight: float | None = None,
    reason: str = "scheduled",
) -> Run:
    """Queue a run at the end of the field's queue, with its ``queued`` RunEvent.

    ``campaign_id``, ``psi_target_s`` (ψ*, s) and ``weight`` (p/q) are a campaign's run's;
    ``reason`` goes on the event.  Invalid for an unknown method or bad parameters.
    """
    scenario = get_scenario(scenario_key)
    if method not in scenario.methods:
        raise Invalid(
            f"method {method!r} is not available for {scenario_key}; "
            f"choose one of: {', '.join(scenario.methods)}"
        )
    try:
        # Only the method's own parameters are stored (no ψ* on a baseline run).
        values = scenario.params_for(method, scenario.concrete(params).params)
    except ScenarioError as exc:
        raise Invalid(str(exc)) from None
    last = session.scalar(
        select(func.max(Run.queue_position)).where(Run.field_id == field_id, Run.state.in_(ACTIVE))
    )
    run = Run(
        field_id=field_id,
        scenario_key=scenario_key,
        method=method,
        params=values,
        state="queued",
        queue_position=(last or 0) + 1,
        created_by=actor,
        created_at=time.time(),
        campaign_id=campaign_id,
        psi_target_s=psi_target_s,
        weight=weight,
    )
    session.add(run)
    session.flush()
    session.add(
        RunEvent(
            run_id=run.id,
            at=run.created_at,
            from_state=None,
            to_state="queued",
            actor=actor,
            reason=reason,
        )
    )
    announce(session, field_id=field_id, run_id=run.id)
    return run


def get_run(session: Session, run_id: int, *, lock: bool = False) -> Run:
    query = select(Run).where(Run.id == run_id)
    if lock:
        query = query.with_for_update()
    run = session.scalar(query)
    if run is None:
        raise NotFound(f"run {run_id} does not exist")
    return run


def set_verdict(
    session: Session, run_id: int, *, verdict: str | None, comment: str | None, actor: str
) -> Run:
    """An operator's pass/fail verdict and comment on a run that has ended (completed or
    aborted); who and when are kept with it, and the request is audited.  A blank comment is
    no comment."""
    run = get_run(session, run_id, lock=True)
    if run.state not in ("completed", "aborted"):
        raise Conflict(f"run {run_id} is {run.state}: a verdict is given once a run has ended")
    run.verdict = verdict
    run.verdict_comment = (comment or "").strip() or None
    run.verdict_by, run.verdict_at = actor, time.time()
    return run


def list_runs(
    session: Session,
    *,
    limit: int = 50,
    offset: int = 0,
    state: str | None = None,
    method: str | None = None,
    scenario_key: str | None = None,
    campaign_id: int | None = None,
) -> list[Run]:
    query = select(Run).order_by(Run.id.desc()).limit(limit).offset(offset)
    if state is not None:
        query = query.where(Run.state == state)
    if method is not None:
        query = query.where(Run.method == method)
    if scenario_key is not None:
        query = query.where(Run.scenario_key == scenario_key)
    if campaign_id is not None:
        query = query.where(Run.campaign_id == campaign_id)
    return list(session.scalars(query))


def reorder(session: Session, *, field_id: str, run_ids: list[int], actor: str) -> list[Run]:
    """New queue order for the queued (not yet armed) runs; Conflict if the set has changed."""
    queued = {
        r.id: r
        for r in session.scalars(
            select(Run).where(Run.field_id == field_id, Run.state == "queued").with_for_update()
        )
    }
    if sorted(run_ids) != sorted(queued):
        raise Conflict(
            "the queue has changed: give every queued run exactly once "
            f"(queued now: {sorted(queued)})"
        )
    base = min((r.queue_position or 0) for r in queued.values())
    for offset, run_id in enumerate(run_ids):
        queued[run_id].queue_position = base + offset
    session.flush()
    announce(session, field_id=field_id, run_id=None)
    return queue(session, field_id=field_id)


def queue(session: Session, *, field_id: str) -> list[Run]:
    """Active runs of a field in the order they will run: running, armed, then queued."""
    order = {"running": 0, "armed": 1, "queued": 2}
    runs = session.scalars(select(Run).where(Run.field_id == field_id, Run.state.in_(ACTIVE)))
    return sorted(runs, key=lambda r: (order[r.state], r.queue_position or 0, r.id))


def transition(
    session: Session,
    run_id: int,
    to_state: str,
    *,
    actor: str,
    reason: str | None = None,
    expect: tuple[str, ...] | None = None,
    result: dict[str, Any] | None = None,
    at: float | None = None,
    record_key: str | None = None,
) -> Run:
    """Move a run to ``to_state`` under a row lock; Conflict if that is not allowed now.

    ``at`` (unix s, default now) is when it happened: earlier for a transition that waited in
    the outbox, whose ``record_key`` goes on the event (backend/runs/records.py).
    """
    run = get_run(session, run_id, lock=True)
    if expect is not None and run.state not in expect:
        raise Conflict(f"run {run_id} is {run.state}, not {' or '.join(expect)}")
    if not allowed(run.state, to_state):
        raise Conflict(f"run {run_id} cannot go from {run.state} to {to_state}")
    now = time.time() if at is None else at
    session.add(
        RunEvent(
            run_id=run.id,
            at=now,
            from_state=run.state,
            to_state=to_state,
            actor=actor,
            reason=reason,
            record_key=record_key,
        )
    )
    run.state = to_state
    if to_state in STAMPS:
        setattr(run, STAMPS[to_state], now)
    if to_state in TERMINAL:
        run.queue_position = None
    if to_state == "aborted":
        run.abort_reason = reason
    if result is not None:
        run.result = result
    session.flush()
    announce(session, field_id=run.field_id, run_id=run.id)
    return run


def set_result(session: Session, run_id: int, result: dict[str, Any]) -> None:
    """Give a run its worker's result without moving it (it was aborted meanwhile)."""
    run = get_run(session, run_id, lock=True)
    run.result = result
    announce(session, field_id=run.field_id, run_id=run.id, queue=False)


def record_metrics(session: Session, run_id: int, metrics: list[dict[str, Any]]) -> None:
    for m in metrics:
        session.add(Metric(run_id=run_id, **m))


def applied(session: Session, record_key: str) -> bool:
    """Whether the outbox record ``record_key`` has already made its run event."""
    return session.scalar(select(RunEvent.id).where(RunEvent.record_key == record_key)) is not None


def metrics_of(session: Session, run_id: int) -> list[MetricOut]:
    rows = session.scalars(select(Metric).where(Metric.run_id == run_id).order_by(Metric.id))
    return [MetricOut(name=m.name, value=m.value, expected=m.expected, units=m.units) for m in rows]


def active_run(session: Session, *, field_id: str, states: tuple[str, ...]) -> Run | None:
    runs = queue(session, field_id=field_id)
    return next((r for r in runs if r.state in states), None)
