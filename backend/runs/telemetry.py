"""A run's persisted telemetry: the field's samples between its start and end."""

from __future__ import annotations

import time

from pydantic import BaseModel
from sqlalchemy import select
from sqlalchemy.orm import Session

from db.models import Run, TelemetrySample


class Series(BaseModel):
    t: list[float]
    x: list[float]
    y: list[float]
    yaw_rad: list[float]
    speed_mps: list[float]
    accel_mps2: list[float]
    t_recv: list[float]


class RunTelemetry(BaseModel):
    run_id: int
    t_start: float | None
    t_end: float | None
    participants: dict[str, Series]


def telemetry_of(session: Session, run: Run) -> RunTelemetry:
    if run.started_at is None:
        return RunTelemetry(run_id=run.id, t_start=None, t_end=None, participants={})
    t_end = run.ended_at or time.time()
    rows = session.execute(
        select(TelemetrySample)
        .where(
            TelemetrySample.field_id == run.field_id,
            TelemetrySample.t_sent >= run.started_at,
            TelemetrySample.t_sent <= t_end,
        )
        .order_by(TelemetrySample.participant, TelemetrySample.t_sent)
    ).scalars()
    series: dict[str, Series] = {}
    for r in rows:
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
        run_id=run.id, t_start=run.started_at, t_end=run.ended_at, participants=series
    )
