"""A run's persisted telemetry: the field's samples between its start and end, and the
planner's messages; the one read of them for exports, recordings and campaigns."""

from __future__ import annotations

import io
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
from pydantic import BaseModel, Field
from sqlalchemy import Row, select
from sqlalchemy.orm import Session

from backend.errors import Conflict
from backend.scenarios.service import get_scenario
from db.models import CommandRecord, Run, TelemetrySample
from recorder.recorder import TELEMETRY_COLUMNS
from solver.site import Site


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
    predicted_psi_s: list[float | None] = Field(
        default_factory=list,
        description="The predicted signed PET ψ (s; > 0: the VUT first) at each frame.",
    )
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


def _rows(session: Session, run: Run, columns: Sequence[str]) -> list[Row[Any]]:
    """The run's samples (its field's, between its start and its end or now) as plain rows of
    ``columns``, by participant and time: plain rows, as a campaign measures many runs."""
    if run.started_at is None:
        return []
    s = TelemetrySample
    t_end = run.ended_at or time.time()
    return list(
        session.execute(
            select(*(getattr(s, c) for c in columns))
            .where(s.field_id == run.field_id, s.t_sent >= run.started_at, s.t_sent <= t_end)
            .order_by(s.participant, s.t_sent)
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
            PlannerSeries(
                t=[], predicted_pet_s=[], predicted_psi_s=[], strategy=[], cycle_ms=[], plan_xy=[]
            ),
        )
        s.t.append(f["t"])
        s.predicted_pet_s.append(f.get("predicted_pet_s"))
        s.predicted_psi_s.append(f.get("predicted_psi_s"))
        s.strategy.append(f.get("strategy"))
        s.cycle_ms.append(f.get("cycle_ms"))
        s.plan_xy.append([(x, y) for x, y in f.get("plan_xy") or []])
    return out


def export_table(session: Session, run: Run) -> pa.Table:
    """The run's telemetry as one table (columns EXPORT_COLUMNS), for CSV and Parquet; a run
    on a site (``runs.site``) also gets every sample's WGS84 position and its UTM easting and
    northing in the site's zone (``utm_epsg`` in the table's metadata), as track surveys use."""
    rows = _rows(session, run, EXPORT_COLUMNS)
    columns = {c: [r[i] for r in rows] for i, c in enumerate(EXPORT_COLUMNS)}
    if run.site is None:
        return pa.table(columns)
    site = Site.from_dict(run.site)
    x, y = np.asarray(columns["x_m"], dtype=float), np.asarray(columns["y_m"], dtype=float)
    lat, lon, _ = site.to_wgs84(x, y)
    easting, northing = site.to_utm(x, y)
    columns |= {
        "lat_deg": lat.tolist(),
        "lon_deg": lon.tolist(),
        "utm_easting_m": easting.tolist(),
        "utm_northing_m": northing.tolist(),
    }
    epsg = str(site.utm_crs().to_epsg())
    return pa.table(columns, metadata={"utm_epsg": epsg, "site": site.name})


def as_csv(table: pa.Table) -> bytes:
    sink = io.BytesIO()
    pa_csv.write_csv(table, sink)
    return sink.getvalue()


def as_parquet(table: pa.Table) -> bytes:
    sink = io.BytesIO()
    pq.write_table(table, sink)
    return sink.getvalue()


_SERIES = {
    "t": "t_sent",
    "x": "x_m",
    "y": "y_m",
    "yaw_rad": "yaw_rad",
    "speed_mps": "speed_mps",
    "accel_mps2": "accel_mps2",
    "t_recv": "t_recv",
}
"""Series field: telemetry column."""


def samples_of(session: Session, run: Run) -> dict[str, dict[str, list[float]]]:
    """The run's telemetry per participant as columns named as ``Series`` names them."""
    out: dict[str, dict[str, list[float]]] = {}
    for row in _rows(session, run, ("participant", *_SERIES.values())):
        series = out.setdefault(row[0], {k: [] for k in _SERIES})
        values: tuple[float, ...] = tuple(row[1:])
        for key, value in zip(_SERIES, values, strict=True):
            series[key].append(value)
    return out


def predicted_pets(session: Session, run: Run, participant: str) -> list[tuple[float, float]]:
    """The live predicted PET of ``participant`` (a target) as the planner published it during
    the run (the bridge records planner messages in ``commands``): [(t_sent, s)]."""
    c = CommandRecord
    rows = session.execute(
        select(c.t_sent, c.payload["predicted_pet_s"].as_float())
        .where(
            c.field_id == run.field_id,
            c.t_sent >= run.started_at,
            c.t_sent <= run.ended_at,
            c.run_id == run.id,
            c.kind == "planner",
            c.participant == participant,
        )
        .order_by(c.t_sent)
    )
    return [(t, p) for t, p in rows if p is not None]


def telemetry_of(session: Session, run: Run) -> RunTelemetry:
    return RunTelemetry(
        run_id=run.id,
        t_start=run.started_at,
        t_end=run.ended_at,
        participants={pid: Series(**s) for pid, s in samples_of(session, run).items()},
        planner=_planner_series(planner_frames(session, run)),
    )


def mcap_of(session: Session, run: Run, *, directory: Path) -> Path:
    """The run's MCAP file in Foxglove's schemas (``viewers/foxglove_mcap.py``): built once from
    the persisted telemetry and planner output when the run has ended, then cached."""
    if run.ended_at is None or run.started_at is None:
        raise Conflict(f"run {run.id} is {run.state}: its MCAP file exists once it has ended")
    path = directory / f"run-{run.id}.mcap"
    if path.exists():
        return path
    from viewers.foxglove_mcap import write_run_mcap  # protobuf schemas: import on demand

    return write_run_mcap(
        telemetry_of(session, run),
        get_scenario(run.scenario_key),
        path,
        planner=planner_frames(session, run),
        site=None if run.site is None else Site.from_dict(run.site),
    )
