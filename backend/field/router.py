from __future__ import annotations

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool

from backend.context import ContextDep
from backend.deps import CallerDep, InstructorDep, OperatorDep, SettingsDep
from backend.field import service
from backend.field.schemas import FieldStatus

router = APIRouter(prefix="/api/field", tags=["field"])


@router.get("")
def get_field(ctx: ContextDep, caller: CallerDep) -> FieldStatus:
    return service.status(ctx)


@router.post("/estop")
async def estop(ctx: ContextDep, settings: SettingsDep, caller: OperatorDep) -> dict[str, object]:
    """Emergency stop: every participant is told on the event loop, before anything else."""
    service.broadcast_estop(ctx, actor=caller.username)
    run_id = await run_in_threadpool(
        service.abort_for_estop, ctx, database_url=settings.database_url, actor=caller.username
    )
    return {"ok": True, "aborted_run_id": run_id}


@router.post("/reset")
def reset(ctx: ContextDep, caller: InstructorDep) -> FieldStatus:
    """Clear a latched emergency stop; the supervisor then returns everyone to the start poses."""
    service.clear_estop(ctx, actor=caller.username)
    return service.status(ctx)
