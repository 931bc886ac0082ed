"""A run's measured outcome, as ``solver.closedloop.RunLoop.result`` returns it.

Typed, so that what the loop writes and what the campaign runner, the report and the API read
is one field name: the rationality check's ``rationality_check_fired`` was once read as
``delta_reached`` (with a default of False), and the validity rule for it never fired.

The worker stores ``to_json()`` in Postgres (``runs.result``) with keys of its own
(``end_reason``, ``alarms``); ``from_json`` reads such a record back.  The JSON keys are those
the result has always had.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Spread:
    """Median, 99th percentile and maximum of a duration (ms); None without a sample."""

    median: float | None = None
    p99: float | None = None
    max: float | None = None


@dataclass(frozen=True)
class PlannerSummary:
    """How the troublemaker loop's planner did over the run."""

    cycles: int
    failed_solves: int
    fallbacks: int
    solve_ms: Spread
    cycle_ms: Spread
    strategies: dict[str, int]
    """Cycles per strategy."""
    final_strategy: str | None
    last_failure: str | None


@dataclass(frozen=True)
class StandoffSummary:
    """A standoff at the conflict area (solver.standoff): its action, and its times in s since
    the run's start (None: did not happen)."""

    action: str
    began_at_s: float | None
    decided_at_s: float | None
    resolved_at_s: float | None
    unresolved_at_s: float | None
    released_at_s: float | None


@dataclass(frozen=True)
class ShieldSummary:
    """What the safety shield (solver.shield) did to the targets' trajectories over the run."""

    stops: int = 0
    """Cycles in which a target was made to stop before the area (its trajectory departing
    from the plan within 0.5 s, solver.closedloop.SHIELD_COUNT_WITHIN_S)."""
    commits: int = 0
    """Cycles in which a target that could no longer stop was made to clear the area."""
    first_at_s: float | None = None
    """When it first replaced a trajectory (s since the run's start); None: never."""


@dataclass(frozen=True)
class RunResult:
    """The run's measured outcome (PET over the conflict area with the first target).

    The fields from ``target_pet_s`` on are the troublemaker method's; a baseline run has them
    None (``rationality_check_fired`` False)."""

    min_pet_s: float | None
    signed_pet_s: float | None
    """ψ (s; > 0: the VUT passed first); None when a vehicle never passed the area."""
    first: str | None
    min_predicted_pet_s: float | None
    valid: bool
    invalid_reason: str | None
    standoff: dict[str, StandoffSummary] | None
    """Per target that had a standoff; None when no target had one."""
    standoff_resolved_at_s: float | None
    trigger_t_s: float | None
    """When the baseline's trigger fired; None for the troublemaker or if it never did."""
    samples: dict[str, int]
    """State samples observed, per participant."""
    target_pet_s: float | None = None
    """ψ* (s)."""
    psi_command_s: float | None = None
    """The ψ the game aimed at (s): ψ* unless a campaign calibrated it."""
    pet_error_s: float | None = None
    """|ψ − ψ*| (s); None without a measured PET."""
    planner: PlannerSummary | None = None
    interaction_start_s: float | None = None
    rationality_check_fired: bool = False
    """Whether the game reached its rationality limit δ (then the metrics count the run
    invalid, solver.metrics.run_validity)."""
    rationality_check_t_s: float | None = None
    min_predicted_psi_s: float | None = None
    """The predicted ψ (s; > 0: the VUT first) of the cycle with the smallest predicted PET:
    ``min_predicted_pet_s`` with its sign."""
    shield: ShieldSummary = dataclasses.field(default_factory=ShieldSummary)

    def to_json(self) -> dict[str, Any]:
        """The result as stored (plain JSON)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> RunResult:
        """A stored result back; a key it lacks reads as None (False, empty), as an older or
        partial record has it; keys of others (``end_reason``, ``alarms``) are left out."""
        standoff, planner = data.get("standoff"), data.get("planner")
        shield = data.get("shield")
        return cls(
            min_pet_s=data.get("min_pet_s"),
            signed_pet_s=data.get("signed_pet_s"),
            first=data.get("first"),
            min_predicted_pet_s=data.get("min_predicted_pet_s"),
            min_predicted_psi_s=data.get("min_predicted_psi_s"),
            valid=bool(data.get("valid", False)),
            invalid_reason=data.get("invalid_reason"),
            standoff=None
            if standoff is None
            else {tid: StandoffSummary(**s) for tid, s in standoff.items()},
            standoff_resolved_at_s=data.get("standoff_resolved_at_s"),
            trigger_t_s=data.get("trigger_t_s"),
            samples=dict(data.get("samples") or {}),
            target_pet_s=data.get("target_pet_s"),
            psi_command_s=data.get("psi_command_s"),
            pet_error_s=data.get("pet_error_s"),
            planner=None
            if planner is None
            else PlannerSummary(
                **{
                    **planner,
                    "solve_ms": Spread(**planner["solve_ms"]),
                    "cycle_ms": Spread(**planner["cycle_ms"]),
                }
            ),
            interaction_start_s=data.get("interaction_start_s"),
            rationality_check_fired=bool(data.get("rationality_check_fired", False)),
            rationality_check_t_s=data.get("rationality_check_t_s"),
            shield=ShieldSummary() if shield is None else ShieldSummary(**shield),
        )
