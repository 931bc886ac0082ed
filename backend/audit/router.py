from __future__ import annotations

from fastapi import APIRouter, Query
from pydantic import BaseModel

from backend.audit import service
from backend.deps import CallerDep, SessionDep
from backend.types import Username

router = APIRouter(prefix="/api/audit", tags=["audit"])


class AuditOut(BaseModel):
    at: float
    actor: str | None
    role: str | None
    method: str
    path: str
    status: int
    client: str | None
    duration_ms: float


@router.get("")
def list_audit(
    session: SessionDep,
    caller: CallerDep,
    limit: int = Query(200, ge=1, le=2000),
    actor: Username | None = None,
) -> list[AuditOut]:
    return [
        AuditOut.model_validate(e, from_attributes=True)
        for e in service.entries(session, limit=limit, actor=actor)
    ]
