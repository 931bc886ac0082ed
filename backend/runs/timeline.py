"""A run's timeline: what happened when, for the replay's markers (``GET /api/runs/{id}/events``).

Built from what is recorded, nothing new: the run's state transitions (``run_events``: armed,
started, ended, with who and why), the field's emergency stops during the run (``estops``), the
planner's messages the bridge persisted (``commands``, kind ``planner``: each change of a
target's strategy) and the worker's result (the game's rationality check δ, the baseline's
trigger).  Times are unix seconds as everywhere; the planner's and the result's are the
worker's clock, the transitions' the writer's (one host, or NTP-synchronised ones).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.runs.telemetry import planner_frames
from db.models import EstopRecord, Run

EventKind = Literal[
    "scheduled", "armed", "start", "strategy", "trigger", "rationality_check", "estop", "end"
]

ESTOP_AFTER_END_S = 1.0
"""An e-stop this soon after the run's end is still the run's (its abort is written first)."""


class TimelineEvent(BaseModel):
    at: float
    """Unix s."""
    kind: EventKind
    label: str
    """What the marker says: "start", "t1: rush", "e-stop by admin"..."""
    detail: str | None = None
    """Who and why, where recorded."""


class RunTimeline(BaseModel):
    run_id: int
    events: list[TimelineEvent]
    """In time order."""


_STATE_KIND: dict[str, EventKind] = {
    "queued": "scheduled",
    "armed": "armed",
    "running": "start",
    "completed": "end",
    "aborted": "end",
    "cancelled": "end",
}


def _transitions(run: Run) -> list[TimelineEvent]:
    out: list[TimelineEvent] = []
    for e in run.events:
        kind = _STATE_KIND.get(e.to_state)
        # A run put back in the queue (a participant dropped out) is not "scheduled" again.
        if kind is None or (kind == "scheduled" and e.from_state is not None):
            continue
        label = e.to_state if kind == "end" else kind
        detail = f"by {e.actor}" + (f": {e.reason}" if e.reason else "")
        out.append(TimelineEvent(at=e.at, kind=kind, label=label, detail=detail))
    return out


def _strategy_switches(session: Session, run: Run) -> list[TimelineEvent]:
    """Each target's first strategy and every change of it (a frame without one is skipped)."""
    out: list[TimelineEvent] = []
    last: dict[str, str] = {}
    for frame in planner_frames(session, run):
        pid, strategy = frame.get("participant"), frame.get("strategy")
        if not isinstance(pid, str) or not isinstance(strategy, str) or strategy == "baseline":
            continue
        if last.get(pid) != strategy:
            last[pid] = strategy
            out.append(
                TimelineEvent(at=float(frame["t"]), kind="strategy", label=f"{pid}: {strategy}")
            )
    return out


def _from_result(run: Run) -> list[TimelineEvent]:
    result = run.result or {}
    out: list[TimelineEvent] = []
    fired = result.get("rationality_check_t_s")
    if isinstance(fired, int | float):
        out.append(
            TimelineEvent(
                at=float(fired),
                kind="rationality_check",
                label="rationality check δ",
                detail="the game reached its interaction limit δ and stopped playing",
            )
        )
    trigger = result.get("trigger_t_s")
    if isinstance(trigger, int | float):
        out.append(
            TimelineEvent(
                at=float(trigger),
                kind="trigger",
                label="trigger",
                detail="the baseline's pre-collision time entered its window: the target drives",
            )
        )
    return out


def _estops(session: Session, run: Run) -> list[TimelineEvent]:
    if run.started_at is None:
        return []
    until = (run.ended_at + ESTOP_AFTER_END_S) if run.ended_at is not None else None
    query = select(EstopRecord).where(
        EstopRecord.field_id == run.field_id, EstopRecord.at >= run.started_at
    )
    if until is not None:
        query = query.where(EstopRecord.at <= until)
    return [
        TimelineEvent(
            at=e.at,
            kind="estop",
            label="e-stop",
            detail=f"by {e.actor} ({e.role})" + (f": {e.alarm}" if e.alarm else ""),
        )
        for e in session.scalars(query.order_by(EstopRecord.at))
    ]


def timeline_of(session: Session, run: Run) -> RunTimeline:
    """Every recorded event of ``run``, in time order (ties: the order above)."""
    events = [
        *_transitions(run),
        *_strategy_switches(session, run),
        *_from_result(run),
        *_estops(session, run),
    ]
    return RunTimeline(run_id=run.id, events=sorted(events, key=lambda e: e.at))
