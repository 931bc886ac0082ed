from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Path, Query, Response
from fastapi.responses import FileResponse

from backend.context import ContextDep
from backend.deps import CallerDep, InstructorDep, OperatorDep, SessionDep, SettingsDep
from backend.field.site import field_site
from backend.runs import service, workflows
from backend.runs.exports import openscenario_zip
from backend.runs.recording import recording_of
from backend.runs.schemas import (
    QueueOrder,
    RunCreate,
    RunDetail,
    RunEventOut,
    RunOut,
    StopRequest,
    VerdictIn,
)
from backend.runs.states import RunState
from backend.runs.telemetry import (
    RunTelemetry,
    as_csv,
    as_parquet,
    export_table,
    mcap_of,
    telemetry_of,
)
from backend.runs.timeline import RunTimeline, timeline_of
from backend.types import Key
from db.models import Run

router = APIRouter(prefix="/api", tags=["runs"])
# Run ids are Postgres integers: anything else cannot exist, so it is a 422, not a lookup.
RunId = Annotated[int, Path(ge=1, le=2**31 - 1)]


def _out(run: Run) -> RunOut:
    return RunOut.model_validate(run, from_attributes=True)


@router.post("/runs", status_code=201)
def create_run(
    body: RunCreate,
    session: SessionDep,
    settings: SettingsDep,
    caller: OperatorDep,
) -> RunOut:
    run = service.create_run(
        session,
        field_id=settings.field_id,
        scenario_key=body.scenario_key,
        method=body.method,
        params=body.params,
        actor=caller.username,
    )
    return _out(run)


@router.get("/runs")
def list_runs(
    session: SessionDep,
    caller: CallerDep,
    limit: int = Query(50, ge=1, le=500),
    offset: int = Query(0, ge=0, le=1_000_000),
    state: RunState | None = None,
    method: Key | None = None,
    scenario_key: Key | None = None,
    campaign_id: int | None = Query(None, ge=1, le=2**31 - 1),
) -> list[RunOut]:
    runs = service.list_runs(
        session,
        limit=limit,
        offset=offset,
        state=state,
        method=method,
        scenario_key=scenario_key,
        campaign_id=campaign_id,
    )
    return [_out(r) for r in runs]


@router.get("/queue")
def get_queue(session: SessionDep, settings: SettingsDep, caller: CallerDep) -> list[RunOut]:
    return [_out(r) for r in service.queue(session, field_id=settings.field_id)]


@router.get("/runs/{run_id}")
def get_run(run_id: RunId, session: SessionDep, caller: CallerDep) -> RunDetail:
    run = service.get_run(session, run_id)
    return RunDetail(
        **_out(run).model_dump(),
        events=[RunEventOut.model_validate(e, from_attributes=True) for e in run.events],
        metrics=service.metrics_of(session, run_id),
    )


@router.get("/runs/{run_id}/telemetry")
def get_telemetry(run_id: RunId, session: SessionDep, caller: CallerDep) -> RunTelemetry:
    return telemetry_of(session, service.get_run(session, run_id))


@router.get("/runs/{run_id}/events")
def get_timeline(run_id: RunId, session: SessionDep, caller: CallerDep) -> RunTimeline:
    """The run's timeline for the replay: armed, start, strategy switches, the rationality
    check, the baseline's trigger, e-stops and the end, each with its time (unix s)."""
    return timeline_of(session, service.get_run(session, run_id))


@router.get("/runs/{run_id}/telemetry.{fmt}", response_class=Response)
def download_telemetry(
    run_id: RunId, fmt: Literal["csv", "parquet"], session: SessionDep, caller: CallerDep
) -> Response:
    """The run's telemetry, one row per state message, for analysis outside the app."""
    table = export_table(session, service.get_run(session, run_id))
    body, media = (
        (as_csv(table), "text/csv")
        if fmt == "csv"
        else (as_parquet(table), "application/vnd.apache.parquet")
    )
    return Response(
        body,
        media_type=media,
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}-telemetry.{fmt}"'},
    )


@router.get("/runs/{run_id}/recording.rrd", response_class=FileResponse)
def download_recording(
    run_id: RunId, session: SessionDep, settings: SettingsDep, caller: CallerDep
) -> FileResponse:
    """The run's Rerun recording (built once from the persisted telemetry and planner output)."""
    run = service.get_run(session, run_id)
    path = recording_of(session, run, directory=settings.data_dir / "recordings")
    return FileResponse(path, media_type="application/octet-stream", filename=f"run-{run_id}.rrd")


@router.get(
    "/runs/{run_id}/openscenario.zip",
    response_class=Response,
    responses={200: {"content": {"application/zip": {}}}},
)
def download_openscenario(run_id: RunId, session: SessionDep, caller: CallerDep) -> Response:
    """The ended run as OpenSCENARIO 1.2 (`run-N.xosc`: every participant's recorded
    trajectory, the concrete parameters) with its OpenDRIVE map and `index.json`, zipped
    (docs/exports.md); 409 while it has not ended or lacks a participant's telemetry."""
    body = openscenario_zip(session, service.get_run(session, run_id))
    return Response(
        body,
        media_type="application/zip",
        headers={"Content-Disposition": f'attachment; filename="run-{run_id}-openscenario.zip"'},
    )


@router.get("/runs/{run_id}/recording.mcap", response_class=FileResponse)
def download_mcap(
    run_id: RunId, session: SessionDep, settings: SettingsDep, caller: CallerDep
) -> FileResponse:
    """The run as MCAP in Foxglove's well-known schemas (poses, transforms, the map as scene
    entities, the planner's plan, PET and speed series), for Foxglove or Lichtblick; built
    once from the persisted telemetry and planner output.  409 until the run has ended."""
    run = service.get_run(session, run_id)
    path = mcap_of(session, run, directory=settings.data_dir / "recordings")
    return FileResponse(path, media_type="application/octet-stream", filename=f"run-{run_id}.mcap")


@router.post("/queue/order")
def reorder_queue(
    body: QueueOrder,
    session: SessionDep,
    settings: SettingsDep,
    caller: OperatorDep,
) -> list[RunOut]:
    """Put the queued runs in the given order (all of them, so a concurrent change is noticed)."""
    runs = service.reorder(
        session, field_id=settings.field_id, run_ids=body.run_ids, actor=caller.username
    )
    return [_out(r) for r in runs]


@router.post("/runs/{run_id}/start")
def start_run(
    run_id: RunId,
    session: SessionDep,
    ctx: ContextDep,
    settings: SettingsDep,
    caller: InstructorDep,
) -> RunOut:
    site = field_site(settings)
    return _out(workflows.start(session, ctx, run_id, actor=caller.username, site=site))


@router.post("/runs/{run_id}/stop")
def stop_run(
    run_id: RunId,
    session: SessionDep,
    ctx: ContextDep,
    caller: InstructorDep,
    body: StopRequest | None = None,
) -> RunOut:
    """Controlled stop of every participant, then the run is aborted (the worker lets go)."""
    why = body.reason if body else None
    return _out(workflows.stop(session, ctx, run_id, actor=caller.username, why=why))


@router.put("/runs/{run_id}/verdict")
def set_verdict(run_id: RunId, body: VerdictIn, session: SessionDep, caller: OperatorDep) -> RunOut:
    """An operator's pass/fail verdict and comment on a run that has ended (409 before); the
    campaign report and the campaign file carry it."""
    return _out(
        service.set_verdict(
            session, run_id, verdict=body.verdict, comment=body.comment, actor=caller.username
        )
    )


@router.post("/runs/{run_id}/cancel")
def cancel_run(run_id: RunId, session: SessionDep, caller: OperatorDep) -> RunOut:
    return _out(workflows.cancel(session, run_id, actor=caller.username))
