"""Outbox records that are one table row each, written as they are (``db/outbox.py``).

Each is idempotent by its key: an ``INSERT ... ON CONFLICT`` on the row's unique key column.
"""

from __future__ import annotations

from typing import Any, ClassVar

from sqlalchemy.dialects.postgresql import insert
from sqlalchemy.orm import Session

from db.models import AuditEntry, EstopRecord
from db.outbox import Record


class AuditRow(Record, frozen=True, kw_only=True):
    """One ``audit_log`` row (db.models.AuditEntry): a write request and how it ended."""

    kind: ClassVar[str] = "audit"
    at: float
    """When the request arrived (unix s)."""
    actor: str | None
    role: str | None
    method: str
    path: str
    status: int
    client: str | None
    duration_ms: float

    def apply(self, session: Session) -> None:
        values = {
            "record_key": self.key,
            "at": self.at,
            "actor": self.actor,
            "role": self.role,
            "method": self.method,
            "path": self.path,
            "status": self.status,
            "client": self.client,
            "duration_ms": self.duration_ms,
        }
        session.execute(
            insert(AuditEntry)
            .values(**values)
            .on_conflict_do_nothing(index_elements=["record_key"])
        )


class EstopRow(Record, frozen=True, kw_only=True):
    """One state of an ``estops`` row (db.models.EstopRecord), keyed by the e-stop's id
    (``estop``, 32 hex).

    Submitted again for the same e-stop (a record of its own, with a key of its own: the outbox
    keeps one record per key), it updates the row with what is known by then (the
    acknowledgements, the sends, the confirmation or the alarm): submit one when the e-stop goes
    out and another when it is confirmed or alarmed.  Applied in order, the last one wins.
    """

    kind: ClassVar[str] = "estop"
    estop: str
    """The e-stop's id (``estops.key``)."""
    field_id: str
    actor: str
    role: str
    at: float
    """When the e-stop went out (unix s)."""
    participants: list[str]
    acked_at: dict[str, float]
    """Participant id → unix s of its acknowledgement (absent: not acknowledged yet)."""
    sends: int
    confirmed_at: float | None = None
    alarm: str | None = None

    def apply(self, session: Session) -> None:
        values: dict[str, Any] = {
            "key": self.estop,
            "field_id": self.field_id,
            "actor": self.actor,
            "role": self.role,
            "at": self.at,
            "participants": self.participants,
            "acked_at": self.acked_at,
            "sends": self.sends,
            "confirmed_at": self.confirmed_at,
            "alarm": self.alarm,
        }
        later = ("acked_at", "sends", "confirmed_at", "alarm")
        statement = insert(EstopRecord).values(**values)
        session.execute(
            statement.on_conflict_do_update(
                index_elements=["key"], set_={k: statement.excluded[k] for k in later}
            )
        )
