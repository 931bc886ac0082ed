"""A run as OpenSCENARIO 1.2 with its OpenDRIVE map (exchange/, docs/exports.md), built from
what the bridge persisted: the run's telemetry, parameters, site and outcome."""

from __future__ import annotations

from datetime import UTC, datetime

from sqlalchemy.orm import Session

from backend.errors import Conflict
from backend.runs.telemetry import samples_of
from backend.scenarios.service import get_scenario
from db.models import Run
from exchange.bundle import Bundle
from exchange.errors import ExportError
from exchange.recording import RecordedRun, RunOutcome, recorded_run
from solver.site import Site, SiteError


def recorded(session: Session, run: Run) -> RecordedRun:
    """The run as the exporters take it; ExportError says why it cannot be (it has not
    ended, a participant has no telemetry, its recorded site is unreadable)."""
    if run.started_at is None or run.ended_at is None:
        raise ExportError(f"run {run.id} is {run.state}: it is exported once it has ended")
    try:
        site = None if run.site is None else Site.from_dict(run.site)
    except SiteError as exc:
        raise ExportError(f"run {run.id}: its recorded site cannot be read: {exc}") from None
    result = run.result or {}
    return recorded_run(
        name=f"run-{run.id}",
        scenario=get_scenario(run.scenario_key),
        method=run.method,
        params=run.params,
        samples=samples_of(session, run),
        t0_s=run.started_at,
        site=site,
        started_at=datetime.fromtimestamp(run.started_at, UTC),
        outcome=RunOutcome(
            state=run.state,
            reason=run.abort_reason,
            psi_target_s=run.psi_target_s,
            weight=run.weight,
            signed_pet_s=result.get("signed_pet_s"),
        ),
    )


def add_to(bundle: Bundle, session: Session, run: Run) -> None:
    """Export ``run`` into ``bundle``, or note in its index why it is not."""
    try:
        bundle.add(recorded(session, run))
    except ExportError as exc:
        bundle.skip(f"run-{run.id}", str(exc))


def openscenario_zip(session: Session, run: Run) -> bytes:
    """The run's ``.xosc``, its ``.xodr`` and the index, zipped; Conflict while it cannot be
    exported (the reason says why)."""
    bundle = Bundle()
    try:
        bundle.add(recorded(session, run))
    except ExportError as exc:
        raise Conflict(str(exc)) from None
    return bundle.zip()
