from __future__ import annotations

from fastapi import APIRouter

from backend.context import ContextDep
from backend.deps import EstopCallerDep, InstructorDep
from backend.field import service
from backend.field.schemas import EstopOut, FieldStatus

router = APIRouter(prefix="/api/field", tags=["field"])


@router.get("")
def get_field(ctx: ContextDep, caller: EstopCallerDep) -> FieldStatus:
    """The field as the supervisor sees it.  Checked like the e-stop, without the database: in
    an outage the operator must still see the field (and that records wait for the database)."""
    return service.status(ctx)


@router.post("/estop")
async def estop(ctx: ContextDep, caller: EstopCallerDep) -> EstopOut:
    """Emergency stop, for every logged-in role: every participant is told on the event loop
    before anything else, re-told until it acknowledges; the reply does not wait for the
    database, not even to check the caller's token version (the latch, the run's abort and
    the record are written after it)."""
    return service.emergency_stop(ctx, actor=caller.username, role=caller.role)


@router.post("/reset")
def reset(ctx: ContextDep, caller: InstructorDep) -> FieldStatus:
    """Clear a latched emergency stop; the supervisor then returns everyone to the start poses,
    and nothing arms until an instructor confirms the go (``/confirm``)."""
    return service.reset_estop(ctx, actor=caller.username)


@router.post("/confirm")
def confirm(ctx: ContextDep, caller: InstructorDep) -> FieldStatus:
    """The instructor's go after an e-stop or a restart: the field may arm runs again."""
    return service.confirm_go(ctx, actor=caller.username)
