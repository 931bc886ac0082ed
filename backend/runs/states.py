"""The run's state machine (queued -> armed -> running -> completed / aborted), as data.

Every transition is checked here and recorded as a RunEvent with who and why; nothing else
assigns ``Run.state``.
"""

from __future__ import annotations

from typing import Literal

RunState = Literal["queued", "armed", "running", "completed", "aborted", "cancelled"]

TRANSITIONS: dict[str, frozenset[str]] = {
    "queued": frozenset({"armed", "cancelled"}),
    "armed": frozenset({"running", "queued", "cancelled"}),
    "running": frozenset({"completed", "aborted"}),
    "completed": frozenset(),
    "aborted": frozenset(),
    "cancelled": frozenset(),
}
ACTIVE: tuple[str, ...] = ("queued", "armed", "running")
TERMINAL: tuple[str, ...] = ("completed", "aborted", "cancelled")
# The timestamp column each state stamps when entered.
STAMPS: dict[str, str] = {
    "armed": "armed_at",
    "running": "started_at",
    "completed": "ended_at",
    "aborted": "ended_at",
    "cancelled": "ended_at",
}


def allowed(from_state: str, to_state: str) -> bool:
    return to_state in TRANSITIONS.get(from_state, frozenset())
