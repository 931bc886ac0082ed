"""A run's links: what the bridge measured of each participant's connection while the run
went (the ``link_stats`` snapshots it writes every second), summed up per participant."""

from __future__ import annotations

import statistics
import time
from collections.abc import Sequence
from itertools import groupby, pairwise

from fastapi import APIRouter
from pydantic import BaseModel, Field
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.deps import CallerDep, SessionDep
from backend.runs import service
from backend.runs.router import RunId
from db.models import LinkStat, Run

router = APIRouter(prefix="/api", tags=["runs"])


class LinkSummary(BaseModel):
    """One participant's link over the run.  Counts are what happened during the run (the
    bridge's counters, from its first snapshot in the run to its last)."""

    participant: str
    snapshots: int = Field(description="The bridge's snapshots of the link in the run.")
    rate_hz: float = Field(description="States per second, in the last snapshot.")
    latency_ms_p50: float | None = Field(
        description="One-way latency of states (field clock to bridge), median of the snapshots."
    )
    latency_ms_p99: float | None = Field(description="The worst snapshot's p99 latency.")
    states: int
    lost: int = Field(description="States missing from the sequence numbers.")
    duplicates: int
    restarts: int = Field(description="Times the participant's sequence started again.")
    commands: int
    unacked: int = Field(description="Commands without an acknowledgement, in the last snapshot.")
    rtt_ms_p50: float | None = Field(description="Command round trip, median of the snapshots.")
    rtt_ms_max: float | None = Field(description="The longest command round trip.")


class RunLinks(BaseModel):
    run_id: int
    links: list[LinkSummary]


def _increase(counts: Sequence[int]) -> int:
    """How much a cumulative counter grew over ``counts``; a counter that went down is a
    bridge that restarted (its counts began again from zero)."""
    return sum(b - a if b >= a else b for a, b in pairwise(counts))


def _median(values: Sequence[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return statistics.median(known) if known else None


def _max(values: Sequence[float | None]) -> float | None:
    return max((v for v in values if v is not None), default=None)


def summarise(participant: str, snapshots: Sequence[LinkStat]) -> LinkSummary:
    """``snapshots`` (one participant's, in time order, at least one) summed up."""
    last = snapshots[-1]
    return LinkSummary(
        participant=participant,
        snapshots=len(snapshots),
        rate_hz=last.rate_hz,
        latency_ms_p50=_median([s.latency_ms_p50 for s in snapshots]),
        latency_ms_p99=_max([s.latency_ms_p99 for s in snapshots]),
        states=_increase([s.states for s in snapshots]),
        lost=_increase([s.lost for s in snapshots]),
        duplicates=_increase([s.duplicates for s in snapshots]),
        restarts=_increase([s.restarts for s in snapshots]),
        commands=_increase([s.commands for s in snapshots]),
        unacked=last.unacked,
        rtt_ms_p50=_median([s.rtt_ms_p50 for s in snapshots]),
        rtt_ms_max=_max([s.rtt_ms_max for s in snapshots]),
    )


def links_of(session: Session, run: Run) -> RunLinks:
    """The run's links, by participant; none before the run started."""
    if run.started_at is None:
        return RunLinks(run_id=run.id, links=[])
    rows = session.scalars(
        select(LinkStat)
        .where(
            LinkStat.field_id == run.field_id,
            LinkStat.t >= run.started_at,
            LinkStat.t <= (run.ended_at or time.time()),
        )
        .order_by(LinkStat.participant, LinkStat.t)
    )
    links = [
        summarise(participant, list(snapshots))
        for participant, snapshots in groupby(rows, key=lambda s: s.participant)
    ]
    return RunLinks(run_id=run.id, links=links)


@router.get("/runs/{run_id}/links")
def get_links(run_id: RunId, session: SessionDep, caller: CallerDep) -> RunLinks:
    """What the bridge measured of each participant's link during the run."""
    return links_of(session, service.get_run(session, run_id))
