"""A campaign file (engine.campaign_file, as ``troublemaker campaign --json`` writes it) as
exported runs: what ``troublemaker campaign --xosc DIR`` writes.

The file holds each run's tracks on the run's clock (every participant put on the VUT's sample
times, poses to the millimetre), its parameters and its draw; it holds no site, so these runs
are written in the map frame.  A run the file cannot give (no parameters: a file written before
they were recorded) is listed in the index as skipped, with why.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from engine.campaign_file import CampaignFile, CampaignRun, VehicleTrack, load_campaign_file
from exchange.bundle import Bundle
from exchange.errors import ExportError
from exchange.recording import RecordedRun, RunOutcome, Samples, recorded_run
from solver import catalog
from solver.scenario import Scenario, ScenarioError


def run_name(run_id: str) -> str:
    """A campaign file's run id as a file name: ``r003-2`` stays, ``#12`` becomes ``run-12``."""
    if run_id.startswith("#"):
        run_id = f"run-{run_id[1:]}"
    return re.sub(r"[^A-Za-z0-9_-]+", "-", run_id).strip("-") or "run"


def _samples(t_s: list[float], track: VehicleTrack) -> dict[str, list[float]]:
    pose = np.asarray(track.pose, dtype=float).reshape(-1, 3)
    return {
        "t": t_s,
        "x": pose[:, 0].tolist(),
        "y": pose[:, 1].tolist(),
        "yaw_rad": pose[:, 2].tolist(),
    }


def recorded_from_file(entry: CampaignRun, *, scenario: Scenario, method: str) -> RecordedRun:
    """One run of a campaign file (ExportError names what it lacks)."""
    name = run_name(entry.run_id)
    if entry.params is None:
        raise ExportError(f"run {entry.run_id}: the campaign file has no parameters for it")
    samples: Samples = {
        scenario.vut.id: _samples(entry.t_s, entry.vut),
        **{tid: _samples(entry.t_s, track) for tid, track in entry.targets.items()},
    }
    return recorded_run(
        name=name,
        scenario=scenario,
        method=method,
        params=entry.params,
        samples=samples,
        t0_s=0.0,  # the file's clock starts at the run's first sample
        outcome=RunOutcome(
            state=None if entry.outcome is None else entry.outcome.state,
            reason=None if entry.outcome is None else entry.outcome.reason,
            psi_target_s=entry.psi_target_s,
            weight=entry.weight,
            signed_pet_s=entry.signed_pet_s,
        ),
    )


def campaign_bundle(data: CampaignFile | Mapping[str, Any]) -> Bundle:
    """Every run of a campaign file, exported; the runs that cannot be are in the index."""
    campaign = data if isinstance(data, CampaignFile) else load_campaign_file(data)
    try:
        scenario = catalog.get(campaign.scenario or "")
    except ScenarioError as exc:
        raise ExportError(f"campaign {campaign.campaign_id}: {exc}") from None
    bundle = Bundle(campaign.campaign_id)
    for entry in campaign.runs:
        try:
            bundle.add(recorded_from_file(entry, scenario=scenario, method=campaign.method or "?"))
        except ExportError as exc:
            bundle.skip(run_name(entry.run_id), str(exc))
    return bundle


def write_campaign(data: CampaignFile | Mapping[str, Any], directory: Path) -> Path:
    """A campaign file's runs as OpenSCENARIO files in ``directory``; the index's path."""
    return campaign_bundle(data).write(directory)
