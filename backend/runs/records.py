"""Run transitions as outbox records (db/outbox.py): made when the database is away, applied
when it is back, each exactly once (its key goes on the run event it makes)."""

from __future__ import annotations

import logging
import time
from typing import Any, ClassVar, Literal

import msgspec
from sqlalchemy.orm import Session

from backend.errors import Conflict
from backend.runs import service as runs
from db.outbox import Record

log = logging.getLogger(__name__)


class RunTransition(Record, frozen=True, kw_only=True):
    """A transition decided while the database may be away (e.g. an e-stop's abort).

    Applied as ``runs.transition`` would have done it at ``at``; if the run has meanwhile gone
    where this transition is not allowed (the worker's result came first), it is logged and
    not applied: the run's own history then says what happened.
    """

    kind: ClassVar[str] = "run.transition"
    run_id: int
    to_state: str
    actor: str
    reason: str | None = None
    expect: tuple[str, ...] | None = None
    at: float = msgspec.field(default_factory=time.time)
    """When it was decided (unix s): the time on its run event."""

    def apply(self, session: Session) -> None:
        if runs.applied(session, self.key):
            return
        try:
            runs.transition(
                session,
                self.run_id,
                self.to_state,
                actor=self.actor,
                reason=self.reason,
                expect=self.expect,
                at=self.at,
                record_key=self.key,
            )
        except Conflict as exc:
            log.warning(
                "run %s: %s's transition to %s (queued at %.3f) not applied: %s",
                self.run_id,
                self.actor,
                self.to_state,
                self.at,
                exc,
            )


class MetricValue(msgspec.Struct, frozen=True, kw_only=True):
    """One ``metrics`` row of a run: a named measurement with what was expected."""

    name: str
    value: float | None
    expected: float | None
    units: str


class RunOutcome(Record, frozen=True, kw_only=True):
    """How a run ended, from its worker: the final transition, the result document (the run's
    JSONB ``result``, as ``solver.closedloop.RunLoop.result`` builds it) and the metrics, one
    transaction.  A run the backend aborted meanwhile (stop, e-stop, silent worker) keeps its
    state and reason and gets the result only."""

    kind: ClassVar[str] = "run.outcome"
    run_id: int
    state: Literal["completed", "aborted"]
    reason: str | None
    result: dict[str, Any]
    metrics: list[MetricValue]
    at: float = msgspec.field(default_factory=time.time)
    """When the run ended (unix s)."""

    def apply(self, session: Session) -> None:
        if runs.applied(session, self.key):
            return
        try:
            runs.transition(
                session,
                self.run_id,
                self.state,
                actor="worker",
                reason=self.reason,
                expect=("running",),
                result=self.result,
                at=self.at,
                record_key=self.key,
            )
        except Conflict:
            runs.set_result(session, self.run_id, self.result)
            return
        runs.record_metrics(session, self.run_id, [msgspec.to_builtins(m) for m in self.metrics])
