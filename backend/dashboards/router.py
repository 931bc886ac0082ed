from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from backend.context import ContextDep
from backend.dashboards.schemas import Dashboards
from backend.deps import CallerDep

router = APIRouter(tags=["dashboards"])


@router.get("/api/dashboards")
def dashboards(ctx: ContextDep, caller: CallerDep) -> Dashboards:
    """Where the live 3D scene (viser) and the Rerun viewer of the running run are."""
    return ctx.viewers.urls()


# Without a token: a link opened in a new tab carries none, and these are the viewer's own
# program files (the run's data comes from the gRPC server, on loopback).
@router.get("/rerun/{path:path}", include_in_schema=False)
async def rerun_viewer(path: str, ctx: ContextDep) -> Response:
    viewers = ctx.viewers
    status, body, kind = await run_in_threadpool(viewers.rerun_asset, path)
    headers = {"Cache-Control": "no-cache"}
    if viewers.rerun is not None:
        headers["Content-Security-Policy"] = viewers.rerun_csp()
    return Response(body, status_code=status, media_type=kind, headers=headers)
