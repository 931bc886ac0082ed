"""Lockstep campaigns on the job queue: the campaign and its draws in Postgres, one queue job
per draw (``tm:campaign.run``, ids only), taken by any number of ``troublemaker worker``
processes sharing the database.

The draws are run in **rounds** of the campaign's ``round_size``: round k's jobs are deferred
when round k-1's last draw is recorded, in the same transaction, with each draw's ψ command
computed from the calibration learnt from rounds < k (``calibration_state``).  The in-process
runner (``engine.runner.run_campaign``) runs the same rounds, so a draw's run is the same
whichever process, and however many, run the campaign.

Exactly once: a draw is recorded under its row lock only while it is not yet done, so a job
retried after its worker died (procrastinate's stalled-job retry, backend/worker/tasks.py)
either runs the draw that was never recorded or finds it done and does nothing.  Pause: jobs
that find the campaign paused park their draw (resume defers it again); runs in flight
finish and count.  Cancel: every draw not yet begun is cancelled; runs in flight finish and
count.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from dataclasses import dataclass
from typing import Literal, cast

from sqlalchemy import select, text
from sqlalchemy.orm import Session

from backend.errors import Conflict, Invalid, NotFound
from backend.queue import LOCKSTEP_PRIORITY, LOCKSTEP_QUEUE, RUN_DRAW
from backend.scenarios import service as scenarios
from db.models import Campaign, CampaignDraw, ScenarioRow
from engine.campaign_file import CampaignFile
from engine.runner import (
    CampaignSpec,
    DrawResult,
    PreparedCampaign,
    Sampling,
    calibration_after,
    campaign_file,
    command_for,
    prepare,
    round_of,
)
from solver.calibration import PetCalibration
from solver.exposure.proposal import TwoSidedNormalProposal

KIND = "lockstep"
FIELD_ID = "lockstep"
Status = Literal["running", "paused", "cancelled", "finished"]
DRAW_STATES = ("waiting", "queued", "parked", "running", "done", "cancelled")


@dataclass(frozen=True)
class Claim:
    """A draw a job is to run: the prepared campaign and the ψ its round commands."""

    prepared: PreparedCampaign
    index: int
    psi_command_s: float | None


@dataclass(frozen=True)
class Progress:
    """A lockstep campaign's draws counted by state, and its round."""

    status: Status
    total: int
    counts: dict[str, int]
    round: int
    rounds: int
    retried: int
    """Draws started more than once (a worker died with them)."""

    @property
    def done(self) -> int:
        return self.counts.get("done", 0)

    @property
    def over(self) -> bool:
        return self.status in ("finished", "cancelled") and not self.counts.get("running", 0)


def spec_of(campaign: Campaign) -> CampaignSpec:
    """The engine's spec of a stored lockstep campaign."""
    default = TwoSidedNormalProposal()
    return CampaignSpec(
        method=campaign.method,
        sampling=cast(Sampling, campaign.sampling),
        runs=campaign.n_runs,
        scenario=campaign.scenario_key,
        pet_s=campaign.pet_s,
        vut=campaign.vut or "nominal",
        seed=campaign.seed,
        proposal_mean_s=default.centre_s
        if campaign.proposal_mean_s is None
        else campaign.proposal_mean_s,
        proposal_std_s=default.std_s
        if campaign.proposal_std_s is None
        else campaign.proposal_std_s,
        repeat_invalid=campaign.repeat_invalid,
        calibrate=campaign.calibrate,
        start_spread_m=campaign.start_spread_m,
        round_size=campaign.round_size,
    )


def create(session: Session, *, spec: CampaignSpec, actor: str) -> Campaign:
    """Store the campaign and its draws and defer round 0's jobs (committed with the
    session).  Invalid, naming what is wrong, for a spec that cannot be drawn."""
    try:
        prepared = prepare(spec)
    except ValueError as exc:
        raise Invalid(f"{spec.scenario} cannot be sampled: {exc}") from None
    if session.get(ScenarioRow, spec.scenario) is None:  # a database no API has started on
        scenarios.sync_catalog(session)
        session.flush()
    campaign = Campaign(
        kind=KIND,
        field_id=FIELD_ID,
        scenario_key=spec.scenario,
        method=spec.method,
        sampling=spec.sampling,
        n_runs=spec.runs,
        seed=spec.seed,
        pet_s=spec.pet_s,
        proposal_mean_s=spec.proposal_mean_s if spec.sampling == "proposal" else None,
        proposal_std_s=spec.proposal_std_s if spec.sampling == "proposal" else None,
        calibrate=prepared.calibrate,
        start_spread_m=spec.start_spread_m,
        data_source=spec.data_path.name,
        data_provenance=prepared.observations.provenance,
        draws=[s.to_dict() for s in prepared.samples],
        created_by=actor,
        created_at=time.time(),
        vut=spec.vut,
        repeat_invalid=spec.repeat_invalid,
        round_size=spec.round_size,
        status="running",
        round=0,
    )
    session.add(campaign)
    session.flush()
    session.add_all(
        CampaignDraw(
            campaign_id=campaign.id,
            index=i,
            round=round_of(i, spec.round_size),
            status="waiting",
            tries=0,
        )
        for i in range(len(prepared.samples))
    )
    session.flush()
    _open_round(session, campaign, prepared, 0)
    return campaign


def get(session: Session, campaign_id: int, *, lock: bool = False) -> Campaign:
    query = select(Campaign).where(Campaign.id == campaign_id, Campaign.kind == KIND)
    campaign = session.scalars(query.with_for_update() if lock else query).one_or_none()
    if campaign is None:
        raise NotFound(f"lockstep campaign {campaign_id} does not exist")
    return campaign


def _draws(session: Session, campaign_id: int, *, round: int | None = None) -> list[CampaignDraw]:
    query = select(CampaignDraw).where(CampaignDraw.campaign_id == campaign_id)
    if round is not None:
        query = query.where(CampaignDraw.round == round)
    return list(session.scalars(query.order_by(CampaignDraw.index)))


def _draw(session: Session, campaign_id: int, index: int) -> CampaignDraw:
    draw = session.scalars(
        select(CampaignDraw)
        .where(CampaignDraw.campaign_id == campaign_id, CampaignDraw.index == index)
        .with_for_update()
    ).one_or_none()
    if draw is None:
        raise NotFound(f"campaign {campaign_id} has no draw {index + 1}")
    return draw


def _defer(session: Session, campaign_id: int, draws: list[CampaignDraw]) -> None:
    """Defer one job per draw in the session's transaction (procrastinate's own SQL function,
    the one its connector calls), so that a round is begun and its jobs exist, or neither."""
    for draw in draws:
        session.execute(
            text(
                "select procrastinate_defer_jobs_v1(array[row(:queue, :task, :priority, null, "
                "null, cast(:args as jsonb), null)::procrastinate_job_to_defer_v1])"
            ),
            {
                "queue": LOCKSTEP_QUEUE,
                "task": RUN_DRAW,
                "priority": LOCKSTEP_PRIORITY,
                "args": json.dumps({"campaign_id": campaign_id, "index": draw.index}),
            },
        )
        draw.status = "queued"


def _open_round(session: Session, campaign: Campaign, prepared: PreparedCampaign, k: int) -> None:
    """Begin round ``k``: its draws' commands from the calibration of rounds < k, their jobs
    deferred (parked while the campaign is paused)."""
    done = [d for d in _draws(session, campaign.id) if d.round < k]
    calibration: PetCalibration | None = None
    if prepared.calibrate:
        calibration = calibration_after(
            [
                None if d.result is None else DrawResult.model_validate(d.result).observation
                for d in done
            ]
        )
        campaign.calibration_state = {
            "commands_s": list(calibration.commands_s),
            "realised_s": list(calibration.realised_s),
        }
    campaign.round = k
    draws = _draws(session, campaign.id, round=k)
    for draw in draws:
        draw.psi_command_s = command_for(prepared, draw.index, calibration)
    if campaign.status == "paused":
        for draw in draws:
            draw.status = "parked"
    else:
        _defer(session, campaign.id, draws)


def claim(session: Session, *, campaign_id: int, index: int, worker: str) -> Claim | None:
    """The draw for the job that took it, or None when there is nothing to run: the draw is
    done (a retried job whose worker recorded it) or cancelled, or the campaign is paused
    (the draw is parked) or cancelled."""
    campaign = get(session, campaign_id, lock=True)
    draw = _draw(session, campaign_id, index)
    if draw.status in ("done", "cancelled"):
        return None
    if campaign.status == "cancelled":
        draw.status = "cancelled"
        return None
    if campaign.status == "paused":
        draw.status = "parked"
        return None
    draw.status = "running"
    draw.tries += 1
    draw.worker = worker
    draw.started_at = time.time()
    return Claim(prepare(spec_of(campaign)), index, draw.psi_command_s)


def record(session: Session, *, campaign_id: int, result: DrawResult) -> bool:
    """Store a draw's result, once: False (nothing changed) when it is already done.  The
    round's last result begins the next round, the campaign's last finishes it."""
    campaign = get(session, campaign_id, lock=True)  # one round change at a time
    draw = _draw(session, campaign_id, result.index)
    if draw.status == "done":
        return False
    draw.status = "done"
    draw.result = result.model_dump(mode="json")
    draw.finished_at = time.time()
    session.flush()
    _advance(session, campaign)
    return True


def _advance(session: Session, campaign: Campaign) -> None:
    current = _draws(session, campaign.id, round=campaign.round)
    if any(d.status not in ("done", "cancelled") for d in current):
        return
    rounds = round_of(campaign.n_runs - 1, campaign.round_size) + 1
    if campaign.status == "cancelled" or campaign.round + 1 >= rounds:
        if campaign.status != "cancelled":
            campaign.status = "finished"
        campaign.finished_at = campaign.finished_at or time.time()
        return
    _open_round(session, campaign, prepare(spec_of(campaign)), campaign.round + 1)


def pause(session: Session, campaign_id: int) -> Campaign:
    """Hold the campaign: jobs not yet begun park their draws; runs in flight finish."""
    campaign = get(session, campaign_id, lock=True)
    if campaign.status != "running":
        raise Conflict(f"campaign {campaign_id} is {campaign.status}: only a running one pauses")
    campaign.status = "paused"
    return campaign


def resume(session: Session, campaign_id: int) -> Campaign:
    """Run a paused campaign on: its parked draws are deferred again."""
    campaign = get(session, campaign_id, lock=True)
    if campaign.status != "paused":
        raise Conflict(f"campaign {campaign_id} is {campaign.status}: only a paused one resumes")
    campaign.status = "running"
    parked = [d for d in _draws(session, campaign.id) if d.status == "parked"]
    _defer(session, campaign.id, parked)
    return campaign


def cancel(session: Session, campaign_id: int) -> Campaign:
    """Stop the campaign: every draw not begun is cancelled; runs in flight finish and count."""
    campaign = get(session, campaign_id, lock=True)
    if campaign.status in ("cancelled", "finished"):
        raise Conflict(f"campaign {campaign_id} is already {campaign.status}")
    campaign.status = "cancelled"
    for draw in _draws(session, campaign.id):
        if draw.status in ("waiting", "queued", "parked"):
            draw.status = "cancelled"
    session.flush()
    if not any(d.status == "running" for d in _draws(session, campaign.id)):
        campaign.finished_at = time.time()
    return campaign


def progress(session: Session, campaign: Campaign) -> Progress:
    rows = session.execute(
        select(CampaignDraw.status, CampaignDraw.tries).where(
            CampaignDraw.campaign_id == campaign.id
        )
    ).all()
    counts = Counter(status for status, _ in rows)
    return Progress(
        status=cast(Status, campaign.status),
        total=len(rows),
        counts={s: counts.get(s, 0) for s in DRAW_STATES},
        round=campaign.round,
        rounds=round_of(campaign.n_runs - 1, campaign.round_size) + 1,
        retried=sum(1 for _, tries in rows if tries > 1),
    )


def draw_rows(session: Session, campaign_id: int) -> list[CampaignDraw]:
    """The campaign's draws, in draw order."""
    return _draws(session, campaign_id)


def results(session: Session, campaign_id: int) -> list[DrawResult]:
    """The recorded draws, in draw order."""
    return [
        DrawResult.model_validate(d.result)
        for d in _draws(session, campaign_id)
        if d.status == "done" and d.result is not None
    ]


def file_of(session: Session, campaign_id: int) -> CampaignFile:
    """The campaign file over the draws recorded so far (the whole campaign once it is
    finished: the file ``engine.runner.run_campaign`` writes for the same spec, but for
    ``wall_time_s``).  Conflict while no draw is recorded."""
    campaign = get(session, campaign_id)
    done = results(session, campaign_id)
    if not done:
        raise Conflict(f"campaign {campaign_id} has no recorded run yet: nothing to measure")
    ended = campaign.finished_at or time.time()
    return campaign_file(
        prepare(spec_of(campaign)), done, wall_time_s=round(ended - campaign.created_at, 2)
    )
