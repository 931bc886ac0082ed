"""The field's safety state: the emergency-stop latch and the arming hold, kept in Postgres so
that no restart of the API forgets them (docs/safety.md, "Latch and hold").

- **Latched** (after an e-stop): nothing is reset, nothing arms, every participant that shows
  up is e-stopped too, until an instructor resets the latch.
- **Hold** (after that reset, or after the API died without shutting down): nothing arms until
  an instructor confirms the go; a hold left by an e-stop reset lets the field bring everyone
  back to their start poses meanwhile, a hold after a crash does not (nobody has looked yet).

The e-stop sets the latch in memory at once and persists it after its reply (the wire first,
the database after: ``backend/field/estop.py``); the instructor's reset and confirm are written
to the database first and refused while it is away, so nothing is released that a restart
would not remember.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

from sqlalchemy.orm import Session

from db.models import FieldSafety


@dataclass(frozen=True)
class SafetyState:
    latched: bool = False
    latched_at: float | None = None
    latched_by: str | None = None
    hold_reason: str | None = None
    hold_allows_reset: bool = False

    @property
    def may_reset(self) -> bool:
        """Whether the field may order participants back to their start poses."""
        return not self.latched and (self.hold_reason is None or self.hold_allows_reset)

    @property
    def may_arm(self) -> bool:
        return not self.latched and self.hold_reason is None

    def latch(self, *, actor: str, at: float) -> SafetyState:
        return SafetyState(
            latched=True,
            latched_at=at,
            latched_by=actor,
            hold_reason=f"after the emergency stop by {actor}: an instructor confirms the re-arm",
            hold_allows_reset=False,
        )

    def reset(self) -> SafetyState:
        """The latch cleared: participants may be brought back, nothing arms yet."""
        hold = self.hold_reason or "after an emergency stop: an instructor confirms the re-arm"
        return replace(self, latched=False, hold_reason=hold, hold_allows_reset=True)

    def confirm(self) -> SafetyState:
        """The instructor's go: arming (and resets) may proceed."""
        return replace(self, hold_reason=None, hold_allows_reset=False)


def _row(session: Session, field_id: str, *, lock: bool = False) -> FieldSafety:
    row = session.get(FieldSafety, field_id, with_for_update=lock)
    if row is None:
        row = FieldSafety(field_id=field_id, updated_at=time.time())
        session.add(row)
        session.flush()
    return row


def _state(row: FieldSafety) -> SafetyState:
    return SafetyState(
        latched=row.estop_latched,
        latched_at=row.latched_at,
        latched_by=row.latched_by,
        hold_reason=row.hold_reason,
        hold_allows_reset=row.hold_allows_reset,
    )


def load(session: Session, field_id: str) -> SafetyState:
    return _state(_row(session, field_id))


def save(session: Session, field_id: str, state: SafetyState) -> None:
    row = _row(session, field_id, lock=True)
    row.estop_latched = state.latched
    row.latched_at, row.latched_by = state.latched_at, state.latched_by
    row.hold_reason, row.hold_allows_reset = state.hold_reason, state.hold_allows_reset
    row.updated_at = time.time()


def save_latch(session: Session, field_id: str, *, actor: str, at: float) -> None:
    """Persist an e-stop's latch, whatever was written since: a latch is never undone by a
    late write (a reset that happened meanwhile went through the database and is newer only
    if it is later than the e-stop)."""
    row = _row(session, field_id, lock=True)
    if row.latched_at is not None and row.latched_at >= at:
        return
    if not row.estop_latched and row.updated_at > at:
        return  # an instructor reset after this e-stop already reached the database
    state = _state(row).latch(actor=actor, at=at)
    save(session, field_id, state)


def claim(session: Session, field_id: str, *, instance: str) -> SafetyState:
    """At start-up: the state as the last API left it, and this API recorded as running.

    Found another instance still recorded, the last API did not shut down (killed, crashed,
    power cut): the field is held until an instructor has looked.
    """
    row = _row(session, field_id, lock=True)
    state = _state(row)
    if row.api_instance is not None and not state.latched and state.hold_reason is None:
        state = replace(
            state,
            hold_reason="the command centre restarted after it stopped without shutting down: "
            "an instructor confirms before anything resets or arms",
            hold_allows_reset=False,
        )
        save(session, field_id, state)
    row.api_instance = instance
    return state


def release(session: Session, field_id: str, *, instance: str) -> None:
    """At a clean shutdown: this API is no longer running."""
    row = _row(session, field_id, lock=True)
    if row.api_instance == instance:
        row.api_instance = None
