from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Query
from fastapi.responses import HTMLResponse, Response

from backend.campaigns import service
from backend.campaigns.schemas import (
    CampaignCancelled,
    CampaignCreate,
    CampaignDetail,
    CampaignOut,
    Sampling,
)
from backend.context import ContextDep
from backend.deps import CallerDep, OperatorDep, SessionDep, SettingsDep
from backend.types import Key
from engine.campaign_file import CampaignFile

router = APIRouter(prefix="/api", tags=["campaigns"])
CampaignId = Annotated[int, Path(ge=1, le=2**31 - 1)]


@router.post("/campaigns", status_code=201)
def create_campaign(
    body: CampaignCreate,
    session: SessionDep,
    settings: SettingsDep,
    ctx: ContextDep,
    caller: OperatorDep,
) -> CampaignDetail:
    """Draw the campaign's concrete scenarios and queue one run per draw: on the field
    (``where: field``), or simulated in lockstep by the queue's workers (``simulation``)."""
    return service.schedule(session, body, field_id=settings.field_id, actor=caller.username)


@router.get("/campaigns")
def list_campaigns(
    session: SessionDep,
    caller: CallerDep,
    limit: int = Query(50, ge=1, le=500),
    offset: int = Query(0, ge=0, le=2**31 - 1),
    scenario_key: Key | None = None,
    method: Key | None = None,
    sampling: Sampling | None = None,
) -> list[CampaignOut]:
    return service.overviews(
        session,
        limit=limit,
        offset=offset,
        scenario_key=scenario_key,
        method=method,
        sampling=sampling,
    )


@router.get("/campaigns/{campaign_id}")
def get_campaign(campaign_id: CampaignId, session: SessionDep, caller: CallerDep) -> CampaignDetail:
    """The spec, every run, and Table II over the completed runs' persisted telemetry."""
    return service.detail(session, campaign_id)


@router.get("/campaigns/{campaign_id}/report.html", response_class=HTMLResponse)
def campaign_report(
    campaign_id: CampaignId, session: SessionDep, caller: CallerDep
) -> HTMLResponse:
    """The campaign report (engine/report.py) over the completed runs: one self-contained
    HTML file, charts embedded; 409 while no run has completed with telemetry."""
    return HTMLResponse(
        service.report_html(session, campaign_id),
        headers={"Content-Disposition": f'inline; filename="campaign-{campaign_id}.html"'},
    )


@router.get("/campaigns/{campaign_id}/campaign.json")
def campaign_file(campaign_id: CampaignId, session: SessionDep, caller: CallerDep) -> CampaignFile:
    """The campaign file (docs/metrics.md): every completed run with its curves and metrics,
    and the summary, as `troublemaker campaign --json` writes it; 409 while no run has
    completed with telemetry."""
    return service.campaign_file(session, campaign_id)


@router.get(
    "/campaigns/{campaign_id}/openscenario.zip",
    response_class=Response,
    responses={200: {"content": {"application/zip": {}}}},
)
def campaign_openscenario(
    campaign_id: CampaignId, session: SessionDep, caller: CallerDep
) -> Response:
    """Every executed run of the campaign as OpenSCENARIO 1.2 with its OpenDRIVE map, and
    `index.json` (each run's file, parameters, ψ*, weight, measured ψ; the runs that could not
    be exported, with why), zipped (docs/exports.md); 409 while no run has ended."""
    return Response(
        service.openscenario_zip(session, campaign_id),
        media_type="application/zip",
        headers={
            "Content-Disposition": (
                f'attachment; filename="campaign-{campaign_id}-openscenario.zip"'
            )
        },
    )


@router.post("/campaigns/{campaign_id}/cancel")
def cancel_campaign(
    campaign_id: CampaignId, session: SessionDep, caller: OperatorDep
) -> CampaignCancelled:
    """Cancel the campaign's queued and armed runs; a running run is left to an instructor.
    A simulated campaign: every draw not begun is cancelled; runs in flight finish."""
    return service.cancel(session, campaign_id, actor=caller.username)


@router.post("/campaigns/{campaign_id}/pause")
def pause_campaign(
    campaign_id: CampaignId, session: SessionDep, caller: OperatorDep
) -> CampaignOut:
    """Hold a simulated campaign: no draw begins until it is resumed; runs in flight finish.
    409 unless it is running; 404 for a field campaign."""
    return service.pause(session, campaign_id)


@router.post("/campaigns/{campaign_id}/resume")
def resume_campaign(
    campaign_id: CampaignId, session: SessionDep, caller: OperatorDep
) -> CampaignOut:
    """Run a paused simulated campaign on.  409 unless it is paused."""
    return service.resume(session, campaign_id)
