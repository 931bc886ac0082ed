"""A run's persisted telemetry: the field's samples between its start and end."""

from __future__ import annotations

import io
import time
from typing import Any

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
from pydantic import BaseModel, Field
from sqlalchemy import select
from sqlalchemy.orm import Session

from db.models import CommandRecord, Run, TelemetrySample
from recorder.recorder import TELEMETRY_COLUMNS


class Series(BaseModel):
    t: list[float]
    x: list[float]
    y: list[float]
    yaw_rad: list[float]
    speed_mps: list[float]
    accel_mps2: list[float]
    t_recv: list[float]


class PlannerSeries(BaseModel):
    """One target's planner output over the run, a frame per cycle (t: the worker's clock)."""

    t: list[float]
    predicted_pet_s: list[float | None]
    strategy: list[str | None]
    cycle_ms: list[float | None]
    plan_xy: list[list[tuple[float, float]]] = Field(
        description="The target's planned path at each frame, map frame (m)."
    )


class RunTelemetry(BaseModel):
    run_id: int
    t_start: float | None
    t_end: float | None
    participants: dict[str, Series]
    planner: dict[str, PlannerSeries] = Field(
        default_factory=dict, description="Per target; empty for a method without a planner."
    )


EXPORT_COLUMNS = tuple(c for c in TELEMETRY_COLUMNS if c != "field_id")
"""The recorder's telemetry columns but the field (a run is on one field)."""


def _samples(session: Session, run: Run) -> list[TelemetrySample]:
    if run.started_at is None:
        return []
    t_end = run.ended_at or time.time()
    return list(
        session.scalars(
            select(TelemetrySample)
            .where(
                TelemetrySample.field_id == run.field_id,
                TelemetrySample.t_sent >= run.started_at,
                TelemetrySample.t_sent <= t_end,
            )
            .order_by(TelemetrySample.participant, TelemetrySample.t_sent)
        )
    )


def planner_frames(session: Session, run: Run) -> list[dict[str, Any]]:
    """The planner messages the bridge persisted for the run, in the order they were sent."""
    return list(
        session.scalars(
            select(CommandRecord.payload)
            .where(CommandRecord.kind == "planner", CommandRecord.run_id == run.id)
            .order_by(CommandRecord.t_sent)
        )
    )


def _planner_series(frames: list[dict[str, Any]]) -> dict[str, PlannerSeries]:
    out: dict[str, PlannerSeries] = {}
    for f in frames:
        s = out.setdefault(
            f["participant"],
            PlannerSeries(t=[], predicted_pet_s=[], strategy=[], cycle_ms=[], plan_xy=[]),
        )
        s.t.append(f["t"])
        s.predicted_pet_s.append(f.get("predicted_pet_s"))
        s.strategy.append(f.get("strategy"))
        s.cycle_ms.append(f.get("cycle_ms"))
        s.plan_xy.append([(x, y) for x, y in f.get("plan_xy") or []])
    return out


def export_table(session: Session, run: Run) -> pa.Table:
    """The run's telemetry as one table (columns EXPORT_COLUMNS), for CSV and Parquet."""
    rows = _samples(session, run)
    return pa.table({c: [getattr(r, c) for r in rows] for c in EXPORT_COLUMNS})


def as_csv(table: pa.Table) -> bytes:
    sink = io.BytesIO()
    pa_csv.write_csv(table, sink)
    return sink.getvalue()


def as_parquet(table: pa.Table) -> bytes:
    sink = io.BytesIO()
    pq.write_table(table, sink)
    return sink.getvalue()


def telemetry_of(session: Session, run: Run) -> RunTelemetry:
    series: dict[str, Series] = {}
    for r in _samples(session, run):
        s = series.setdefault(
            r.participant,
            Series(t=[], x=[], y=[], yaw_rad=[], speed_mps=[], accel_mps2=[], t_recv=[]),
        )
        s.t.append(r.t_sent)
        s.x.append(r.x_m)
        s.y.append(r.y_m)
        s.yaw_rad.append(r.yaw_rad)
        s.speed_mps.append(r.speed_mps)
        s.accel_mps2.append(r.accel_mps2)
        s.t_recv.append(r.t_recv)
    return RunTelemetry(
        run_id=run.id,
        t_start=run.started_at,
        t_end=run.ended_at,
        participants=series,
        planner=_planner_series(planner_frames(session, run)),
    )
