"""A set of exported runs: each run's ``.xosc``, the ``.xodr`` of each map and site they were
driven on (written once, shared), and ``index.json`` saying which file is which run of the
campaign, with its parameters, ψ*, weight and what it measured.

One file per run with an index, rather than one OpenSCENARIO file with the campaign's
``ParameterValueDistribution``: a distribution file describes how concrete scenarios are to be
*drawn* from a parameterised template, whereas these are scenarios that were *executed*, each
with trajectories of its own that no parameter generates; and the campaign's draws come from a
kernel density or a proposal with importance weights, which OpenSCENARIO's distributions do not
express.  The index keeps the draws (ψ*, weight) beside the files (docs/exports.md).
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from collections.abc import Mapping
from pathlib import Path

from pydantic import BaseModel, ConfigDict

from exchange.errors import ExportError
from exchange.opendrive import Movement, road_network
from exchange.openscenario import scenario_file
from exchange.recording import RecordedRun

INDEX = "index.json"


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True)


class IndexRun(_Model):
    run: str
    scenario_file: str
    road_file: str
    scenario: str
    method: str
    params: dict[str, float]
    state: str | None = None
    reason: str | None = None
    psi_target_s: float | None = None
    weight: float | None = None
    signed_pet_s: float | None = None


class SkippedRun(_Model):
    run: str
    reason: str


class Index(_Model):
    """``index.json``: the runs exported and those that could not be, with why."""

    campaign: str | None
    runs: list[IndexRun]
    skipped: list[SkippedRun]


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower() or "site"


def _road_key(run: RecordedRun) -> tuple[str, str | None]:
    """What a road network depends on: the scenario's map and routes, and the site."""
    return run.scenario.key, None if run.site is None else json.dumps(run.site.to_dict())


class Bundle:
    """Exported runs, in memory until written to a directory or a zip."""

    def __init__(self, campaign: str | None = None) -> None:
        self.campaign = campaign
        self._files: dict[str, bytes] = {}
        self._runs: list[IndexRun] = []
        self._skipped: list[SkippedRun] = []
        self._roads: dict[tuple[str, str | None], str] = {}

    def _road_file(self, run: RecordedRun) -> tuple[str, bytes]:
        """The name and content of the run's road network: one file per scenario and site."""
        scenario = run.scenario
        if _road_key(run) in self._roads:
            name = self._roads[_road_key(run)]
            return name, self._files[name]
        content = road_network(
            scenario.map,
            name=scenario.key,
            site=run.site,
            routes=[Movement.of_route(p.route) for p in scenario.participants],
        )
        stem = scenario.key if run.site is None else f"{scenario.key}_{_slug(run.site.name)}"
        name, n = f"{stem}.xodr", 1
        while self._files.get(name, content) != content:
            n += 1
            name = f"{stem}_{n}.xodr"
        return name, content

    def add(self, run: RecordedRun) -> IndexRun:
        """Export ``run`` (ExportError says why it cannot be; then nothing is added)."""
        scenario_name = f"{run.name}.xosc"
        if scenario_name in self._files:
            raise ExportError(f"two runs are named {run.name}")
        road, road_content = self._road_file(run)
        scenario = scenario_file(run, road_file=road)
        self._files[road] = road_content
        self._roads[_road_key(run)] = road
        self._files[scenario_name] = scenario
        o = run.outcome
        entry = IndexRun(
            run=run.name,
            scenario_file=scenario_name,
            road_file=road,
            scenario=run.scenario.key,
            method=run.method,
            params=dict(run.params),
            state=o.state,
            reason=o.reason,
            psi_target_s=o.psi_target_s,
            weight=o.weight,
            signed_pet_s=o.signed_pet_s,
        )
        self._runs.append(entry)
        return entry

    def skip(self, run: str, reason: str) -> None:
        """Note a run that is not exported, and why (it goes into the index)."""
        self._skipped.append(SkippedRun(run=run, reason=reason))

    @property
    def index(self) -> Index:
        return Index(campaign=self.campaign, runs=list(self._runs), skipped=list(self._skipped))

    def files(self) -> Mapping[str, bytes]:
        """Every file by name, the index included."""
        index = json.dumps(self.index.model_dump(mode="json"), indent=2).encode() + b"\n"
        return {**self._files, INDEX: index}

    def write(self, directory: Path) -> Path:
        """The files into ``directory`` (made if missing); the index's path."""
        directory.mkdir(parents=True, exist_ok=True)
        for name, content in self.files().items():
            (directory / name).write_bytes(content)
        return directory / INDEX

    def zip(self) -> bytes:
        """The files as one zip archive (deflated)."""
        sink = io.BytesIO()
        with zipfile.ZipFile(sink, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            for name, content in self.files().items():
                archive.writestr(name, content)
        return sink.getvalue()
