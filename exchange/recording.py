"""What an exported run is made of: each participant's recorded track on the run's clock, its
size and role, the run's concrete parameters and (if it has one) its site.

A run is built from its scenario (the map, who takes part, their sizes) and its telemetry (the
poses every participant published, as the lockstep capture and ``backend.runs.telemetry``
give them), so a scenario with more participants or another map needs nothing new here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from exchange.errors import ExportError
from solver.scenario import Role, Scenario
from solver.site import Site

FloatArray = NDArray[np.float64]
Category = Literal["car", "pedestrian"]
Samples = Mapping[str, Mapping[str, Sequence[float]]]
"""Per participant: ``t`` (s), ``x``, ``y`` (m), ``yaw_rad`` as the field published them."""

HEIGHT_M: dict[Category, float] = {"car": 1.5, "pedestrian": 1.8}
"""Bounding-box heights: the scenario files give lengths and widths only."""


@dataclass(frozen=True, eq=False)
class Track:
    """One participant's recorded poses: the vehicle's geometric centre in the map frame (m),
    its yaw (rad, counter-clockwise from +x) and the time of each (s since the run's start)."""

    t_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    yaw_rad: FloatArray

    def __post_init__(self) -> None:
        n = len(self.t_s)
        arrays = (self.t_s, self.x_m, self.y_m, self.yaw_rad)
        if any(a.shape != (n,) for a in arrays):
            raise ExportError("a track needs t, x, y and yaw of the same length")
        if n < 2:
            raise ExportError(f"a trajectory needs at least two poses, the track has {n}")
        if not all(np.isfinite(a).all() for a in arrays):
            raise ExportError("a track's times and poses must be finite numbers")
        if not (np.diff(self.t_s) > 0).all():
            raise ExportError("a track's times must increase")

    @classmethod
    def from_samples(cls, samples: Mapping[str, Sequence[float]], *, t0_s: float) -> Track:
        """A track from published states (``t`` on any clock, shifted by ``t0_s``); a state
        whose time does not advance (a duplicate, a step back) is left out, as the metrics
        do (engine.runner.measure_run)."""
        try:
            t = np.asarray(samples["t"], dtype=float)
            columns = [np.asarray(samples[k], dtype=float) for k in ("x", "y", "yaw_rad")]
        except KeyError as missing:
            raise ExportError(f"telemetry without {missing.args[0]!r}") from None
        if any(c.shape != t.shape for c in columns):
            raise ExportError("telemetry columns of different lengths")
        keep = t > np.maximum.accumulate(np.r_[-np.inf, t[:-1]])
        return cls(t[keep] - t0_s, *(c[keep] for c in columns))


@dataclass(frozen=True)
class RecordedParticipant:
    id: str
    role: Role
    category: Category
    length_m: float
    width_m: float
    height_m: float
    wheelbase_m: float | None
    track: Track


@dataclass(frozen=True)
class RunOutcome:
    """How a run ended and what it measured; None where unknown."""

    state: str | None = None
    """``completed`` or ``aborted``."""
    reason: str | None = None
    psi_target_s: float | None = None
    """ψ*, the requested signed PET (s)."""
    weight: float | None = None
    """The run's importance weight p/q in its campaign."""
    signed_pet_s: float | None = None
    """The measured signed PET ψ (s; > 0: the VUT passed first)."""

    def properties(self) -> dict[str, str]:
        """The known values as text, for the OpenSCENARIO file header."""
        return {
            name: value if isinstance(value, str) else repr(float(value))
            for name, value in dataclasses.asdict(self).items()
            if value is not None
        }


@dataclass(frozen=True)
class RecordedRun:
    """One executed concrete run, as the writers take it."""

    name: str
    """The run's name in files (``run-12``, ``r003``): letters, digits, ``-`` and ``_``."""
    scenario: Scenario
    method: str
    params: Mapping[str, float]
    """The concrete parameter values (solver.scenario.Scenario.validate_params)."""
    participants: tuple[RecordedParticipant, ...]
    site: Site | None = None
    started_at: datetime | None = None
    """The run's start on the wall clock (timezone-aware); None for a lockstep run."""
    outcome: RunOutcome = field(default_factory=lambda: RunOutcome())
    """How the run ended and what it measured (the file header's properties, the index)."""

    def __post_init__(self) -> None:
        if not self.name or not all(c.isalnum() or c in "-_" for c in self.name):
            raise ExportError(f"run name {self.name!r}: letters, digits, '-' and '_' only")
        ids = [p.id for p in self.participants]
        if not ids or len(set(ids)) != len(ids):
            raise ExportError(f"run {self.name}: participants must be distinct and present")


def recorded_run(
    *,
    name: str,
    scenario: Scenario,
    method: str,
    params: Mapping[str, float],
    samples: Samples,
    t0_s: float,
    site: Site | None = None,
    started_at: datetime | None = None,
    outcome: RunOutcome | None = None,
) -> RecordedRun:
    """The run of ``scenario`` whose telemetry is ``samples`` (times shifted by ``t0_s``, the
    run's start on the same clock).  Every participant of the scenario must have at least two
    states; samples of anything else on the field are not part of the run.  ExportError names
    the participant that is missing."""
    participants = []
    for spec in scenario.participants:
        if spec.id not in samples:
            raise ExportError(f"run {name}: no telemetry of {spec.id}")
        try:
            track = Track.from_samples(samples[spec.id], t0_s=t0_s)
        except ExportError as exc:
            raise ExportError(f"run {name}, {spec.id}: {exc}") from None
        participants.append(
            RecordedParticipant(
                id=spec.id,
                role=spec.role,
                # The scenario files describe cars only so far (solver.scenario.ParticipantSpec
                # has no category); a pedestrian target is exported once it says so.
                category="car",
                length_m=spec.size.length_m,
                width_m=spec.size.width_m,
                height_m=HEIGHT_M["car"],
                wheelbase_m=spec.wheelbase_m,
                track=track,
            )
        )
    return RecordedRun(
        name=name,
        scenario=scenario,
        method=method,
        params=dict(params),
        participants=tuple(participants),
        site=site,
        started_at=started_at,
        outcome=outcome or RunOutcome(),
    )
