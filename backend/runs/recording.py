"""A run's Rerun recording (``.rrd``), built from what the bridge persisted, then cached."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy.orm import Session

from backend.errors import Conflict
from backend.runs.telemetry import planner_frames, telemetry_of
from backend.scenarios.service import get_scenario
from db.models import Run


def recording_of(session: Session, run: Run, *, directory: Path) -> Path:
    if run.ended_at is None or run.started_at is None:
        raise Conflict(f"run {run.id} is {run.state}: its recording exists once it has ended")
    path = directory / f"run-{run.id}.rrd"
    if path.exists():
        return path
    from viewers.rerun_log import write_run_recording  # rerun is heavy: import on demand

    directory.mkdir(parents=True, exist_ok=True)
    return write_run_recording(
        telemetry_of(session, run),
        get_scenario(run.scenario_key),
        path,
        planner=planner_frames(session, run),
    )
