from __future__ import annotations

from fastapi import APIRouter

from backend.context import ContextDep
from backend.deps import CallerDep, InstructorDep, OperatorDep, SessionDep
from backend.field import service
from backend.field.schemas import FieldStatus

router = APIRouter(prefix="/api/field", tags=["field"])


@router.get("")
def get_field(ctx: ContextDep, caller: CallerDep) -> FieldStatus:
    return service.status(ctx)


@router.post("/estop")
def estop(ctx: ContextDep, session: SessionDep, caller: OperatorDep) -> dict[str, object]:
    run_id = service.emergency_stop(ctx, session, actor=caller.username)
    return {"ok": True, "aborted_run_id": run_id}


@router.post("/reset")
def reset(ctx: ContextDep, caller: InstructorDep) -> FieldStatus:
    """Clear a latched emergency stop; the supervisor then returns everyone to the start poses."""
    service.clear_estop(ctx, actor=caller.username)
    return service.status(ctx)
