"""The outbox of an API or worker process (db/outbox.py) with every record kind they queue."""

from __future__ import annotations

from backend.field.records import EstopAbort, FieldLatch
from backend.runs.records import RunOutcome, RunTransition
from config.settings import Settings
from db.outbox import Outbox, Record
from db.records import AuditRow, EstopRow

KINDS: tuple[type[Record], ...] = (
    AuditRow,
    EstopRow,
    RunTransition,
    RunOutcome,
    FieldLatch,
    EstopAbort,
)


def open_outbox(settings: Settings, name: str) -> Outbox:
    """The outbox named ``name`` ("api", "worker") in ``<data_dir>/outbox``, not yet started:
    ``with open_outbox(settings, "api") as outbox:`` replays its spool and starts applying."""
    assert settings.database_url is not None
    return Outbox(
        database_url=settings.database_url,
        directory=settings.data_dir / "outbox",
        name=name,
        kinds=KINDS,
    )
