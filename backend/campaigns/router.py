from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path, Query
from fastapi.responses import HTMLResponse
from sqlalchemy.orm import Session

from backend.campaigns import service
from backend.campaigns.schemas import (
    CampaignCancelled,
    CampaignCreate,
    CampaignDetail,
    CampaignOut,
    CampaignProgress,
    CampaignRunOut,
    CampaignSpec,
    CampaignSummary,
    Sampling,
)
from backend.context import ContextDep
from backend.deps import CallerDep, OperatorDep, SessionDep, SettingsDep
from backend.types import Key
from db.models import Campaign

router = APIRouter(prefix="/api", tags=["campaigns"])
CampaignId = Annotated[int, Path(ge=1, le=2**31 - 1)]


def _out(campaign: Campaign, progress: dict[str, int]) -> CampaignOut:
    return CampaignOut(
        id=campaign.id,
        spec=CampaignSpec(
            scenario_key=campaign.scenario_key,
            method=campaign.method,
            sampling=campaign.sampling,
            runs=campaign.n_runs,
            seed=campaign.seed,
            pet_s=campaign.pet_s,
            proposal_mean_s=campaign.proposal_mean_s,
            proposal_std_s=campaign.proposal_std_s,
            calibrate=campaign.calibrate,
            start_spread_m=campaign.start_spread_m,
        ),
        data_source=campaign.data_source,
        data_provenance=campaign.data_provenance,
        created_by=campaign.created_by,
        created_at=campaign.created_at,
        status=service.status_of(progress),
        progress=CampaignProgress(**progress),
    )


def _detail(session: Session, campaign: Campaign) -> CampaignDetail:
    runs = service.runs_of(session, campaign.id)
    measured = service.summarise(session, campaign, runs)
    progress = service.progress_of(session, [campaign.id])[campaign.id]
    return CampaignDetail(
        **_out(campaign, progress).model_dump(),
        runs=[CampaignRunOut(**row) for row in service.run_rows(campaign, runs, measured)],
        summary=None if measured.summary is None else CampaignSummary(**measured.summary),
    )


@router.post("/campaigns", status_code=201)
def create_campaign(
    body: CampaignCreate,
    session: SessionDep,
    settings: SettingsDep,
    ctx: ContextDep,
    caller: OperatorDep,
) -> CampaignDetail:
    """Draw the campaign's concrete scenarios and queue one run per draw."""
    campaign, _ = service.create_campaign(
        session,
        field_id=settings.field_id,
        scenario_key=body.scenario_key,
        method=body.method,
        sampling=body.sampling,
        runs_wanted=body.runs,
        seed=body.seed,
        pet_s=body.pet_s,
        proposal_mean_s=body.proposal_mean_s,
        proposal_std_s=body.proposal_std_s,
        calibrate=body.calibrate,
        start_spread_m=body.start_spread_m,
        actor=caller.username,
    )
    detail = _detail(session, campaign)
    session.commit()  # before the broadcast, so a client that refetches sees the runs
    ctx.hub.broadcast({"type": "queue"})
    return detail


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
    campaigns = service.list_campaigns(
        session,
        limit=limit,
        offset=offset,
        scenario_key=scenario_key,
        method=method,
        sampling=sampling,
    )
    progress = service.progress_of(session, [c.id for c in campaigns])
    return [_out(c, progress[c.id]) for c in campaigns]


@router.get("/campaigns/{campaign_id}")
def get_campaign(campaign_id: CampaignId, session: SessionDep, caller: CallerDep) -> CampaignDetail:
    """The spec, every run, and Table II over the completed runs' persisted telemetry."""
    return _detail(session, service.get_campaign(session, campaign_id))


@router.get("/campaigns/{campaign_id}/report.html", response_class=HTMLResponse)
def campaign_report(
    campaign_id: CampaignId, session: SessionDep, caller: CallerDep
) -> HTMLResponse:
    """The campaign report (engine/report.py) over the completed runs: one self-contained
    HTML file, charts embedded; 409 while no run has completed with telemetry."""
    html = service.report_html(session, service.get_campaign(session, campaign_id))
    return HTMLResponse(
        html,
        headers={"Content-Disposition": f'inline; filename="campaign-{campaign_id}.html"'},
    )


@router.get("/campaigns/{campaign_id}/campaign.json")
def campaign_file(
    campaign_id: CampaignId, session: SessionDep, caller: CallerDep
) -> dict[str, Any]:
    """The campaign file (docs/metrics.md): every completed run with its curves and metrics,
    and the summary, as `troublemaker campaign --json` writes it; 409 while no run has
    completed with telemetry."""
    return service.campaign_file(session, service.get_campaign(session, campaign_id))


@router.post("/campaigns/{campaign_id}/cancel")
def cancel_campaign(
    campaign_id: CampaignId, session: SessionDep, ctx: ContextDep, caller: OperatorDep
) -> CampaignCancelled:
    """Cancel the campaign's queued and armed runs; a running run is left to an instructor."""
    campaign, cancelled, running = service.cancel_campaign(
        session, campaign_id, actor=caller.username
    )
    progress = service.progress_of(session, [campaign.id])[campaign.id]
    session.commit()
    ctx.hub.broadcast({"type": "queue"})
    return CampaignCancelled(
        campaign=_out(campaign, progress),
        cancelled_run_ids=cancelled,
        still_running_run_ids=running,
    )
