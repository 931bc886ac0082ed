"""Campaigns on the field: draw the concrete scenarios, queue one run per draw, and measure the
completed runs from their persisted telemetry (Table II, the report).

The draws and the measurement are the lockstep runner's (``engine.runner``), so a
campaign scheduled from the web UI and one run by ``troublemaker campaign`` are sampled and
measured alike; only the clock and the source of the samples differ.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any, Literal, cast

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.campaigns import lockstep
from backend.campaigns.schemas import (
    MAX_RUNS,
    MAX_SIMULATED_RUNS,
    CampaignCancelled,
    CampaignCreate,
    CampaignDetail,
    CampaignOut,
    CampaignProgress,
    CampaignRunOut,
    CampaignSpec,
    CampaignSummary,
    DrawOut,
    RiskShapeOut,
    SimulationProgress,
)
from backend.errors import Conflict, Invalid, NotFound
from backend.runs import service as runs
from backend.runs.exports import add_to
from backend.runs.states import ACTIVE
from backend.runs.telemetry import predicted_pets, samples_of
from db.models import Campaign, Run
from engine.campaign_file import (
    CampaignFile,
    CampaignRun,
    RunVerdict,
    build_campaign_file,
    campaign_summary,
    exposure_record,
)
from engine.runner import (
    DATA,
    TARGET_PET_PARAMETER,
    VUT_PROFILES,
    DrawResult,
    MissingTelemetry,
    Sampling,
    aims_at_psi,
    draw_samples,
    measure_run,
    run_params,
)
from engine.runner import CampaignSpec as EngineSpec
from exchange.bundle import Bundle
from solver import catalog
from solver.calibration import PetCalibration
from solver.exposure.io import load_pet_csv
from solver.exposure.proposal import ProposalError, TwoSidedNormalProposal
from solver.metrics import CampaignMetrics, RunMetrics, campaign_metrics
from solver.result import RunResult
from solver.risk import RISK_M_S, RISK_N_S

STATES = ("queued", "armed", "running", "completed", "aborted", "cancelled")
_DEFAULT_PROPOSAL = TwoSidedNormalProposal()


def create_campaign(
    session: Session,
    *,
    field_id: str,
    scenario_key: str,
    method: str,
    sampling: Sampling,
    runs_wanted: int,
    seed: int,
    pet_s: float | None,
    proposal_mean_s: float | None,
    proposal_std_s: float | None,
    actor: str,
    calibrate: bool = True,
    start_spread_m: float = 0.0,
) -> tuple[Campaign, list[Run]]:
    """Draw ``runs_wanted`` concrete scenarios as the lockstep runner does, store the campaign
    and queue one run per draw (ψ* and weight on the run).  Invalid, naming the field, for an
    unknown scenario or method, ``pet_s`` missing in fixed mode or given in another, proposal
    parameters outside proposal mode, or a scenario that cannot be sampled."""
    scenario = catalog.scenarios().get(scenario_key)
    if scenario is None:
        raise Invalid(
            f"scenario_key: no scenario {scenario_key!r}; "
            f"choose one of: {', '.join(catalog.scenarios())}"
        )
    if method not in scenario.methods:
        raise Invalid(
            f"method: {method!r} is not available for {scenario_key}; "
            f"choose one of: {', '.join(scenario.methods)}"
        )
    if sampling == "fixed" and pet_s is None:
        raise Invalid("pet_s: sampling 'fixed' needs the PET ψ* every run is asked for")
    if sampling != "fixed" and pet_s is not None:
        raise Invalid(f"pet_s: only used with sampling 'fixed', not {sampling!r}")
    if sampling != "proposal" and (proposal_mean_s, proposal_std_s) != (None, None):
        raise Invalid(
            f"proposal_mean_s, proposal_std_s: only used with sampling 'proposal', not {sampling!r}"
        )
    try:
        proposal = TwoSidedNormalProposal(
            _DEFAULT_PROPOSAL.centre_s if proposal_mean_s is None else proposal_mean_s,
            _DEFAULT_PROPOSAL.std_s if proposal_std_s is None else proposal_std_s,
        )
    except ProposalError as exc:
        raise Invalid(f"proposal_mean_s, proposal_std_s: {exc}") from None
    try:
        observations, samples = draw_samples(
            scenario_key=scenario_key,
            sampling=sampling,
            runs=runs_wanted,
            seed=seed,
            pet_s=pet_s,
            proposal_mean_s=proposal.centre_s,
            proposal_std_s=proposal.std_s,
            start_spread_m=start_spread_m,
        )
    except ValueError as exc:
        raise Invalid(f"{scenario_key} cannot be sampled: {exc}") from None
    if any(s.weight is not None and not math.isfinite(s.weight) for s in samples):
        raise Invalid(
            f"proposal_std_s: q centred on |ψ| = {proposal.centre_s} s with std "
            f"{proposal.std_s} s is too narrow: "
            "a draw's weight p/q is not finite; widen the proposal"
        )
    campaign = Campaign(
        field_id=field_id,
        scenario_key=scenario_key,
        method=method,
        sampling=sampling,
        n_runs=runs_wanted,
        seed=seed,
        pet_s=pet_s,
        proposal_mean_s=proposal.centre_s if sampling == "proposal" else None,
        proposal_std_s=proposal.std_s if sampling == "proposal" else None,
        calibrate=calibrate and aims_at_psi(scenario, method),
        start_spread_m=start_spread_m,
        data_source=DATA.name,
        data_provenance=observations.provenance,
        draws=[s.to_dict() for s in samples],
        created_by=actor,
        created_at=time.time(),
    )
    session.add(campaign)
    session.flush()
    queued = [
        runs.create_run(
            session,
            field_id=field_id,
            scenario_key=scenario_key,
            method=method,
            params=run_params(scenario, method, sample),
            actor=actor,
            campaign_id=campaign.id,
            psi_target_s=sample.psi_target_s,
            weight=sample.weight,
            reason=f"scheduled by campaign {campaign.id} (run {i + 1} of {runs_wanted})",
        )
        for i, sample in enumerate(samples)
    ]
    return campaign, queued


def get_campaign(session: Session, campaign_id: int) -> Campaign:
    campaign = session.get(Campaign, campaign_id)
    if campaign is None:
        raise NotFound(f"campaign {campaign_id} does not exist")
    return campaign


def list_campaigns(
    session: Session,
    *,
    limit: int = 50,
    offset: int = 0,
    scenario_key: str | None = None,
    method: str | None = None,
    sampling: str | None = None,
) -> list[Campaign]:
    """Newest first."""
    query = select(Campaign).order_by(Campaign.id.desc()).limit(limit).offset(offset)
    if scenario_key is not None:
        query = query.where(Campaign.scenario_key == scenario_key)
    if method is not None:
        query = query.where(Campaign.method == method)
    if sampling is not None:
        query = query.where(Campaign.sampling == sampling)
    return list(session.scalars(query))


def runs_of(session: Session, campaign_id: int) -> list[Run]:
    """The campaign's runs in the order of its draws."""
    return list(session.scalars(select(Run).where(Run.campaign_id == campaign_id).order_by(Run.id)))


def progress_of(session: Session, campaign_ids: list[int]) -> dict[int, dict[str, int]]:
    """Per campaign, its runs counted by state (every state present, ``total`` too)."""
    counts: dict[int, dict[str, int]] = {
        cid: {"total": 0, **dict.fromkeys(STATES, 0)} for cid in campaign_ids
    }
    if not campaign_ids:
        return counts
    rows = session.execute(
        select(Run.campaign_id, Run.state, func.count())
        .where(Run.campaign_id.in_(campaign_ids))
        .group_by(Run.campaign_id, Run.state)
    )
    for cid, state, n in rows:
        assert cid is not None  # selected by campaign id
        counts[cid][state] = n
        counts[cid]["total"] += n
    return counts


def status_of(progress: dict[str, int]) -> Literal["active", "finished"]:
    return "active" if any(progress[s] for s in ACTIVE) else "finished"


# -- what the API shows ------------------------------------------------------------------------


def simulation_of(session: Session, campaign: Campaign) -> SimulationProgress | None:
    if campaign.kind != lockstep.KIND:
        return None
    p = lockstep.progress(session, campaign)
    return SimulationProgress(
        status=p.status,
        total=p.total,
        done=p.done,
        running=p.counts["running"],
        queued=p.counts["queued"] + p.counts["parked"] + p.counts["waiting"],
        cancelled=p.counts["cancelled"],
        retried=p.retried,
        round=p.round + 1,
        rounds=p.rounds,
        round_size=campaign.round_size,
        vut=campaign.vut or "nominal",
    )


def overview(
    campaign: Campaign, progress: dict[str, int], *, session: Session | None = None
) -> CampaignOut:
    """What a list shows of a campaign; ``session`` to count a simulated campaign's draws."""
    simulation = None if session is None else simulation_of(session, campaign)
    status: Literal["active", "finished"] = status_of(progress)
    if simulation is not None:
        over = simulation.status in ("finished", "cancelled") and not simulation.running
        status = "finished" if over else "active"
        # The draws in the field's terms, so that a list shows both kinds alike.
        progress = {
            "total": simulation.total,
            "queued": simulation.queued,
            "armed": 0,
            "running": simulation.running,
            "completed": simulation.done,
            "aborted": 0,
            "cancelled": simulation.cancelled,
        }
    return CampaignOut(
        id=campaign.id,
        kind="lockstep" if campaign.kind == lockstep.KIND else "field",
        simulation=simulation,
        spec=CampaignSpec(
            scenario_key=campaign.scenario_key,
            method=campaign.method,
            sampling=cast(Sampling, campaign.sampling),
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
        status=status,
        progress=CampaignProgress(**progress),
    )


def detail(session: Session, campaign_id: int) -> CampaignDetail:
    """The spec, every run, and Table II over the completed runs' persisted telemetry."""
    campaign = get_campaign(session, campaign_id)
    progress = progress_of(session, [campaign.id])[campaign.id]
    if campaign.kind == lockstep.KIND:
        summary, draws = _simulated(session, campaign)
        return CampaignDetail(
            **overview(campaign, progress, session=session).model_dump(),
            runs=[],
            draws=draws,
            summary=summary,
            risk=RiskShapeOut(m_s=RISK_M_S, n_s=RISK_N_S),
        )
    campaign_runs = runs_of(session, campaign.id)
    measured = summarise(session, campaign, campaign_runs)
    return CampaignDetail(
        **overview(campaign, progress).model_dump(),
        runs=[CampaignRunOut(**row) for row in run_rows(campaign, campaign_runs, measured)],
        summary=None if measured.summary is None else CampaignSummary(**measured.summary),
        risk=RiskShapeOut(m_s=RISK_M_S, n_s=RISK_N_S),
    )


def overviews(
    session: Session,
    *,
    limit: int = 50,
    offset: int = 0,
    scenario_key: str | None = None,
    method: str | None = None,
    sampling: str | None = None,
) -> list[CampaignOut]:
    """Newest first, with their progress."""
    campaigns = list_campaigns(
        session,
        limit=limit,
        offset=offset,
        scenario_key=scenario_key,
        method=method,
        sampling=sampling,
    )
    progress = progress_of(session, [c.id for c in campaigns])
    return [overview(c, progress[c.id], session=session) for c in campaigns]


def schedule(
    session: Session, body: CampaignCreate, *, field_id: str, actor: str
) -> CampaignDetail:
    """``create_campaign`` for the request ``body`` on the field (the live clients hear of
    the queued runs once they are committed), or ``lockstep.create`` in simulation."""
    if body.where == "simulation":
        return detail(session, _schedule_simulation(session, body, actor=actor).id)
    if body.vut is not None or body.repeat_invalid:
        raise Invalid(
            "vut, repeat_invalid: for simulation only; on the field the VUT is the one driving "
            "there, and a run is repeated by scheduling it again"
        )
    if body.runs > MAX_RUNS:
        raise Invalid(
            f"runs: on the field, less than or equal to {MAX_RUNS}, got {body.runs} "
            f"(a simulation takes up to {MAX_SIMULATED_RUNS})"
        )
    campaign, _ = create_campaign(
        session,
        field_id=field_id,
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
        actor=actor,
    )
    return detail(session, campaign.id)


def _schedule_simulation(session: Session, body: CampaignCreate, *, actor: str) -> Campaign:
    """A lockstep campaign for ``body``: Invalid, naming the field, for a spec it cannot be."""
    scenario = catalog.scenarios().get(body.scenario_key)
    if scenario is None:
        raise Invalid(
            f"scenario_key: no scenario {body.scenario_key!r}; "
            f"choose one of: {', '.join(catalog.scenarios())}"
        )
    if body.method not in scenario.methods:
        raise Invalid(
            f"method: {body.method!r} is not available for {body.scenario_key}; "
            f"choose one of: {', '.join(scenario.methods)}"
        )
    vut = body.vut or "nominal"
    if vut not in VUT_PROFILES:
        raise Invalid(f"vut: no simulated VUT {vut!r}; choose one of: {', '.join(VUT_PROFILES)}")
    if body.sampling != "proposal" and (body.proposal_mean_s, body.proposal_std_s) != (
        None,
        None,
    ):
        raise Invalid(
            "proposal_mean_s, proposal_std_s: only used with sampling 'proposal', "
            f"not {body.sampling!r}"
        )
    try:
        spec = EngineSpec(
            method=body.method,
            sampling=body.sampling,
            runs=body.runs,
            scenario=body.scenario_key,
            pet_s=body.pet_s,
            vut=vut,
            seed=body.seed,
            proposal_mean_s=_DEFAULT_PROPOSAL.centre_s
            if body.proposal_mean_s is None
            else body.proposal_mean_s,
            proposal_std_s=_DEFAULT_PROPOSAL.std_s
            if body.proposal_std_s is None
            else body.proposal_std_s,
            repeat_invalid=body.repeat_invalid,
            calibrate=body.calibrate,
            start_spread_m=body.start_spread_m,
            round_size=body.round_size,
        )
    except ValueError as exc:
        raise Invalid(str(exc)) from None
    return lockstep.create(session, spec=spec, actor=actor)


def pause(session: Session, campaign_id: int) -> CampaignOut:
    """Hold a simulated campaign (``lockstep.pause``)."""
    campaign = lockstep.pause(session, campaign_id)
    return overview(campaign, progress_of(session, [campaign.id])[campaign.id], session=session)


def resume(session: Session, campaign_id: int) -> CampaignOut:
    """Run a paused simulated campaign on (``lockstep.resume``)."""
    campaign = lockstep.resume(session, campaign_id)
    return overview(campaign, progress_of(session, [campaign.id])[campaign.id], session=session)


def cancel(session: Session, campaign_id: int, *, actor: str) -> CampaignCancelled:
    """``cancel_campaign``; the live clients hear of it once it is committed (the run changes'
    own events, backend/runs/events.py).  A simulated campaign: ``lockstep.cancel``."""
    if get_campaign(session, campaign_id).kind == lockstep.KIND:
        campaign = lockstep.cancel(session, campaign_id)
        progress = progress_of(session, [campaign.id])[campaign.id]
        return CampaignCancelled(
            campaign=overview(campaign, progress, session=session),
            cancelled_run_ids=[],
            still_running_run_ids=[],
        )
    campaign, cancelled, running = cancel_campaign(session, campaign_id, actor=actor)
    progress = progress_of(session, [campaign.id])[campaign.id]
    return CampaignCancelled(
        campaign=overview(campaign, progress),
        cancelled_run_ids=cancelled,
        still_running_run_ids=running,
    )


# -- measuring the completed runs --------------------------------------------------------------

SETTLE_S = 10.0
"""A completed run's telemetry counts as complete this long after its end (the bridge writes
every 0.1 s); a summary over a run that ended more recently is not kept."""


@dataclass(frozen=True)
class Measured:
    """The completed runs with telemetry, measured as one campaign (solver.metrics)."""

    entries: list[CampaignRun]
    """The runs as the campaign file has them, without their metrics (``campaign_file``)."""
    run_metrics: dict[int, RunMetrics]
    """By run id."""
    unmeasured_run_ids: list[int]
    metrics: CampaignMetrics | None
    """The measured runs together (``solver.metrics.campaign_metrics``); None without one."""
    summary: dict[str, Any] | None
    """``campaign_summary`` plus ``unmeasured_run_ids``; None without a measured run."""


def psi_command(session: Session, run: Run) -> float | None:
    """The ψ to command the planner in ``run``: its ψ* corrected by what the campaign's other
    completed runs realised (solver.calibration), as the lockstep runner does; None
    outside a calibrating campaign or for a method that aims at no ψ*.  A completed run counts
    when its result is valid and says what it was commanded and what it measured."""
    if run.campaign_id is None or not aims_at_psi(catalog.get(run.scenario_key), run.method):
        return None
    campaign = session.get(Campaign, run.campaign_id)
    if campaign is None or not campaign.calibrate:
        return None
    calibration = PetCalibration()
    for done in runs_of(session, campaign.id):
        result = RunResult.from_json(done.result or {})
        command, realised = result.psi_command_s, result.signed_pet_s
        if done.id == run.id or done.state != "completed" or not result.valid:
            continue
        if command is not None and realised is not None:
            calibration = calibration.observe(float(command), float(realised))
    return calibration.command_s(float(run.params[TARGET_PET_PARAMETER]))


def _draw(campaign: Campaign, index: int) -> dict[str, Any] | None:
    return campaign.draws[index] if index < len(campaign.draws) else None


def _first_target(run: Run) -> str:
    return catalog.get(run.scenario_key).targets[0].id


def measure(session: Session, campaign: Campaign, campaign_runs: list[Run]) -> Measured:
    """Build each completed run's record from its persisted telemetry and measure them
    together.  A completed run whose telemetry lacks a participant is left out and listed,
    never dropped silently."""
    records, entries, ids, unmeasured = [], [], [], []
    for index, run in enumerate(campaign_runs):
        if run.state != "completed":
            continue
        try:
            record, entry = measure_run(
                f"#{run.id}",
                scenario_key=run.scenario_key,
                samples=samples_of(session, run),
                result=run.result or {},
                psi_target_s=run.psi_target_s,
                weight=run.weight,
                sample=_draw(campaign, index),
                predicted_pets=predicted_pets(session, run, _first_target(run)),
            )
        except MissingTelemetry:
            unmeasured.append(run.id)
            continue
        records.append(record)
        entries.append(entry.model_copy(update={"params": run.params, "verdict": _verdict(run)}))
        ids.append(run.id)
    if not records:
        return Measured([], {}, unmeasured, None, None)
    metrics = campaign_metrics(records)
    summary = {**campaign_summary(metrics), "unmeasured_run_ids": unmeasured}
    by_id = dict(zip(ids, metrics.runs, strict=True))
    return Measured(entries, by_id, unmeasured, metrics, summary)


def _verdict(run: Run) -> RunVerdict | None:
    """The operator's verdict on ``run`` for the campaign file (None: never set)."""
    if run.verdict_at is None:
        return None
    return RunVerdict(
        verdict=run.verdict,  # type: ignore[arg-type]  # the column's check constraint
        comment=run.verdict_comment,
        by=run.verdict_by,
        at=run.verdict_at,
    )


class _Summaries:
    """Measured campaigns (without their entries), kept while their completed runs are the
    same: the velocity Hausdorff distance compares every pair of runs, so a 200-run campaign
    takes seconds to measure, and its page is polled.  One computation at a time."""

    def __init__(self, size: int = 32) -> None:
        self._size = size
        self._items: OrderedDict[tuple[str, int], tuple[tuple[Any, ...], Measured]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, session: Session, campaign: Campaign, campaign_runs: list[Run]) -> Measured:
        done = [r for r in campaign_runs if r.state == "completed"]
        fingerprint = tuple((r.id, r.ended_at) for r in done)
        bind = session.get_bind()
        key = (str(bind.engine.url), campaign.id)
        with self._lock:
            cached = self._items.get(key)
            if cached is not None and cached[0] == fingerprint:
                self._items.move_to_end(key)
                return cached[1]
            measured = dataclasses.replace(measure(session, campaign, campaign_runs), entries=[])
            settled = all((r.ended_at or 0.0) < time.time() - SETTLE_S for r in done)
            if settled:
                self._items[key] = (fingerprint, measured)
                self._items.move_to_end(key)
                while len(self._items) > self._size:
                    self._items.popitem(last=False)
            return measured


_summaries = _Summaries()


def summarise(session: Session, campaign: Campaign, campaign_runs: list[Run]) -> Measured:
    """``measure`` without the entries, reused until another run completes."""
    return _summaries.get(session, campaign, campaign_runs)


def run_rows(
    campaign: Campaign, campaign_runs: list[Run], measured: Measured
) -> list[dict[str, Any]]:
    """Per run: state, ψ*, weight, the measured ψ and, once measured, its metrics."""
    rows = []
    for index, run in enumerate(campaign_runs):
        m = measured.run_metrics.get(run.id)
        error = None if m is None else m.pet_error
        draw = _draw(campaign, index)
        result = RunResult.from_json(run.result or {})
        rows.append(
            {
                "id": run.id,
                "index": index + 1,
                "state": run.state,
                "queue_position": run.queue_position,
                "started_at": run.started_at,
                "ended_at": run.ended_at,
                "abort_reason": run.abort_reason,
                "psi_target_s": run.psi_target_s,
                "psi_command_s": result.psi_command_s,
                "weight": run.weight,
                "clipped": None if draw is None else draw.get("clipped"),
                "start_offset_m": None if draw is None else draw.get("start_offset_m", 0.0),
                "signed_pet_s": result.signed_pet_s,
                "pet_error_s": None if error is None else error.abs_error_s,
                "risk": None if m is None else m.risk,
                "severe": None if m is None else m.severe,
                "vut_max_jerk_mps3": None if m is None else m.max_abs_jerk_mps3,
                "collision": None if m is None else m.collided,
                "valid": None if m is None else m.valid,
                "invalid_reasons": [] if m is None else [text for _, text in m.validity.reasons],
                "measured": m is not None,
                "verdict": run.verdict,
                "verdict_comment": run.verdict_comment,
            }
        )
    return rows


def openscenario_zip(session: Session, campaign_id: int) -> bytes:
    """Every executed run of the campaign as OpenSCENARIO with its map, and an index with
    each run's parameters, ψ* and weight (docs/exports.md), zipped; a run that cannot be
    exported is in the index with why.  Conflict while no run has ended."""
    campaign = get_campaign(session, campaign_id)
    bundle = Bundle(f"campaign-{campaign.id}")
    for run in runs_of(session, campaign.id):
        if run.started_at is not None:  # queued, armed or cancelled runs were not executed
            add_to(bundle, session, run)
    if not bundle.index.runs:
        raise Conflict(
            f"campaign {campaign.id} has no ended run with telemetry yet: nothing to export"
        )
    return bundle.zip()


def report_html(session: Session, campaign_id: int) -> str:
    """The campaign's self-contained HTML report (engine/report.py) over its completed runs
    with telemetry; Conflict while there is none."""
    # matplotlib is needed here only: the API process starts without it.
    from engine.report import render_campaign_report

    file, metrics = _campaign_file(session, campaign_id)
    # The metrics as measured, not again from the file's rounded tracks: the page shows these.
    return render_campaign_report(file, metrics=metrics)


def campaign_file(session: Session, campaign_id: int) -> CampaignFile:
    """The campaign file, as the lockstep CLI writes it (every measured run with its metrics,
    its operator's verdict, and the summary), over the completed runs with telemetry; Conflict
    while there is none."""
    return _campaign_file(session, campaign_id)[0]


def _campaign_file(
    session: Session, campaign_id: int
) -> tuple[CampaignFile, CampaignMetrics | None]:
    """The file and, for a field campaign, the metrics its page shows (a simulated campaign's
    are measured from its file, as the CLI's are: None)."""
    campaign = get_campaign(session, campaign_id)
    if campaign.kind == lockstep.KIND:
        return lockstep.file_of(session, campaign_id), None
    measured = measure(session, campaign, runs_of(session, campaign.id))
    if measured.metrics is None:
        raise Conflict(
            f"campaign {campaign.id} has no completed run with telemetry yet: nothing to measure"
        )
    proposal = (
        TwoSidedNormalProposal(campaign.proposal_mean_s, campaign.proposal_std_s)
        if campaign.proposal_mean_s is not None and campaign.proposal_std_s is not None
        else None
    )
    file = build_campaign_file(
        campaign_id=f"#{campaign.id}",
        method=campaign.method,
        mode=campaign.sampling,
        scenario=campaign.scenario_key,
        seed=campaign.seed,
        created=time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(campaign.created_at)),
        clock="real time",
        exposure=exposure_record(
            load_pet_csv(DATA), source=campaign.data_source, proposal=proposal
        ),
        calibration=PetCalibration().describe() if campaign.calibrate else None,
        start_spread_m=campaign.start_spread_m,
        runs=measured.entries,
        metrics=measured.metrics,
        summary={"unmeasured_run_ids": measured.unmeasured_run_ids},
    )
    return file, measured.metrics


# -- simulated campaigns ----------------------------------------------------------------------


class _SimulatedSummaries:
    """A simulated campaign's summary and per-run metrics, kept while its recorded draws are
    the same (measuring 200 runs together takes seconds, and the page is polled)."""

    def __init__(self, size: int = 16) -> None:
        self._size = size
        self._items: OrderedDict[
            tuple[str, int], tuple[int, dict[str, Any], dict[str, dict[str, Any]]]
        ] = OrderedDict()
        self._lock = threading.Lock()

    def get(
        self, session: Session, campaign: Campaign, done: int
    ) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
        key = (str(session.get_bind().engine.url), campaign.id)
        with self._lock:
            cached = self._items.get(key)
            if cached is not None and cached[0] == done:
                self._items.move_to_end(key)
                return cached[1], cached[2]
            file = lockstep.file_of(session, campaign.id)
            metrics = {r.run_id: r.metrics or {} for r in file.runs}
            self._items[key] = (done, file.summary or {}, metrics)
            while len(self._items) > self._size:
                self._items.popitem(last=False)
            return file.summary or {}, metrics


_simulated_summaries = _SimulatedSummaries()


def _simulated(
    session: Session, campaign: Campaign
) -> tuple[CampaignSummary | None, list[DrawOut]]:
    """A simulated campaign's summary over its recorded draws and one row per draw."""
    draws = lockstep.draw_rows(session, campaign.id)
    done = sum(1 for d in draws if d.status == "done")
    summary: dict[str, Any] | None = None
    metrics: dict[str, dict[str, Any]] = {}
    if done:
        summary, metrics = _simulated_summaries.get(session, campaign, done)
    rows = []
    for d in draws:
        sample = _draw(campaign, d.index) or {}
        result = None if d.result is None else DrawResult.model_validate(d.result)
        last = None if result is None or not result.attempts else result.attempts[-1]
        m = {} if last is None else metrics.get(last.run_id, {})
        error = m.get("pet_error") or {}
        rows.append(
            DrawOut(
                index=d.index + 1,
                status=cast(Any, d.status),
                round=d.round + 1,
                psi_target_s=sample.get("psi_target_s"),
                psi_command_s=d.psi_command_s,
                weight=sample.get("weight"),
                signed_pet_s=None if last is None else last.result.get("signed_pet_s"),
                pet_error_s=error.get("abs_error_s"),
                risk=m.get("risk"),
                severe=m.get("severe"),
                valid=m.get("valid"),
                attempts=0 if result is None else len(result.attempts),
                tries=d.tries,
            )
        )
    out = None
    if summary is not None:
        out = CampaignSummary(
            **{k: v for k, v in summary.items() if k in CampaignSummary.model_fields},
            unmeasured_run_ids=[],
        )
    return out, rows


# -- cancelling --------------------------------------------------------------------------------


def cancel_campaign(
    session: Session, campaign_id: int, *, actor: str
) -> tuple[Campaign, list[int], list[int]]:
    """Cancel every queued or armed run of the campaign.  Returns the campaign, the runs
    cancelled and those still running (a running run is stopped by an instructor)."""
    campaign = get_campaign(session, campaign_id)
    cancelled, running = [], []
    # Ids and states only: each run is re-read under its row lock by ``transition``.
    rows = session.execute(
        select(Run.id, Run.state).where(Run.campaign_id == campaign_id).order_by(Run.id)
    )
    for run_id, state in rows.all():
        if state == "running":
            running.append(run_id)
        if state not in ("queued", "armed"):
            continue
        try:
            runs.transition(
                session,
                run_id,
                "cancelled",
                actor=actor,
                reason=f"campaign {campaign_id} cancelled by {actor}",
                expect=("queued", "armed"),
            )
        except Conflict:  # started meanwhile
            running.append(run_id)
            continue
        cancelled.append(run_id)
    return campaign, cancelled, running
