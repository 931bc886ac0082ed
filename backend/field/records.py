"""What an e-stop writes after its reply, as outbox records (db/outbox.py): the latch and the
running run's abort.  Each is idempotent, so a replay after a crash changes nothing twice."""

from __future__ import annotations

import logging
from typing import ClassVar

from sqlalchemy.orm import Session

from backend.errors import Conflict
from backend.field import safety
from backend.runs import service as runs
from db.outbox import Record

log = logging.getLogger(__name__)


class FieldLatch(Record, frozen=True, kw_only=True):
    """The e-stop's latch of ``field_id``, set at ``at`` (unix s) by ``actor``.

    Idempotent by its time: a latch as new or newer is already there, or an instructor's reset
    after it reached the database first (``safety.save_latch``).
    """

    kind: ClassVar[str] = "field.latch"
    field_id: str
    actor: str
    at: float

    def apply(self, session: Session) -> None:
        safety.save_latch(session, self.field_id, actor=self.actor, at=self.at)


class EstopAbort(Record, frozen=True, kw_only=True):
    """Abort whatever run of ``field_id`` was running when the e-stop went out at ``at``.

    The e-stop does not wait to learn which run that is: a run started a moment before it may
    not be in the supervisor's view yet, so the database says.  A run started after ``at``
    was started after the e-stop (which the latch refuses) and is left alone.
    """

    kind: ClassVar[str] = "field.estop_abort"
    field_id: str
    actor: str
    reason: str
    at: float

    def apply(self, session: Session) -> None:
        if runs.applied(session, self.key):
            return
        running = runs.active_run(session, field_id=self.field_id, states=("running",))
        if running is None or (running.started_at or 0.0) > self.at:
            return
        try:
            runs.transition(
                session,
                running.id,
                "aborted",
                actor=self.actor,
                reason=self.reason,
                expect=("running",),
                at=self.at,
                record_key=self.key,
            )
        except Conflict as exc:  # ended meanwhile: its own history says how
            log.info("run %s was not aborted for the e-stop: %s", running.id, exc)
