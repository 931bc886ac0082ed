from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path

from backend.context import ContextDep
from backend.deps import EstopCallerDep, InstructorDep, OperatorDep, SessionDep
from backend.field import service
from backend.field.schemas import EstopOut, FieldStatus, GoConfirmIn, GoNoGoOut
from backend.runs import workflows
from backend.runs.schemas import ParticipantStopOut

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


@router.post("/gonogo/{run_id}/confirm")
def confirm_gonogo(
    run_id: Annotated[int, Path(ge=1)], body: GoConfirmIn, ctx: ContextDep, caller: InstructorDep
) -> GoNoGoOut:
    """The instructor confirms the go/no-go they saw for ``run_id`` (its ``generation``): 409
    if it is no longer the current one or not a go.  Arming waits for this."""
    return service.confirm_gonogo(
        ctx, run_id=run_id, generation=body.generation, actor=caller.username
    )


@router.post("/participants/{participant}/stop")
def stop_participant(
    participant: Annotated[str, Path(pattern=r"^[a-z0-9][a-z0-9_-]{0,31}$")],
    session: SessionDep,
    ctx: ContextDep,
    caller: OperatorDep,
) -> ParticipantStopOut:
    """Controlled stop of one participant; the others keep their state.  If it takes part in
    the running run, that run is aborted (every participant of it brought to a controlled
    stop): a run cannot go on safely with one of its participants stopped."""
    return workflows.stop_participant(session, ctx, participant, actor=caller.username)
