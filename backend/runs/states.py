"""The run's state machine (queued -> armed -> running -> completed / aborted), as data.

Every transition is checked here and recorded as a RunEvent with who and why; nothing else
assigns ``Run.state``.
"""

from __future__ import annotations

from enum import StrEnum


class RunState(StrEnum):
    """A run's state.  A ``str``: it is stored, compared and sent as its value, and the API's
    schema publishes it as a string enum (the frontend's type is generated from it)."""

    queued = "queued"
    armed = "armed"
    running = "running"
    completed = "completed"
    aborted = "aborted"
    cancelled = "cancelled"


# Keyed by str: a state read from the database is a plain str, and a StrEnum hashes and
# compares as its value.
TRANSITIONS: dict[str, frozenset[RunState]] = {
    RunState.queued: frozenset({RunState.armed, RunState.cancelled}),
    RunState.armed: frozenset({RunState.running, RunState.queued, RunState.cancelled}),
    RunState.running: frozenset({RunState.completed, RunState.aborted}),
    RunState.completed: frozenset(),
    RunState.aborted: frozenset(),
    RunState.cancelled: frozenset(),
}
ACTIVE: tuple[RunState, ...] = (RunState.queued, RunState.armed, RunState.running)
TERMINAL: tuple[RunState, ...] = (RunState.completed, RunState.aborted, RunState.cancelled)
# The timestamp column each state stamps when entered.
STAMPS: dict[str, str] = {
    RunState.armed: "armed_at",
    RunState.running: "started_at",
    RunState.completed: "ended_at",
    RunState.aborted: "ended_at",
    RunState.cancelled: "ended_at",
}


def allowed(from_state: str, to_state: str) -> bool:
    return to_state in TRANSITIONS.get(from_state, frozenset())
