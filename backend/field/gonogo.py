"""The go/no-go before arming: per participant, every check green or red with its reason, and the
instructor's confirmation of exactly this go/no-go (docs/safety.md, "Go/no-go").

The checks are pure (a link, a pose, a site, a clock estimate and ``now`` in, a verdict out);
``GoNoGoBook`` keeps the generation and the confirmation.  A confirmation names the run and the
generation it saw; the generation moves on whenever the basis run changes or any check turns
red, so a confirmation given before something went wrong never arms anything afterwards.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import get_args

from shapely.geometry import Point

from backend.field.readiness import Tolerances, pose_problem
from backend.field.schemas import CheckName
from backend.live.hub import ParticipantLink
from solver.clocksync import OffsetEstimate
from solver.scenario import Pose
from solver.site import Site

CHECKS: tuple[CheckName, ...] = get_args(CheckName)
# A 20 Hz participant whose states arrive at under 15/s over the hub's 2 s window has lost a
# quarter of them: the link is not healthy enough to start on.
MIN_RATE_HZ = 15.0
# Receive minus send time of the latest state, after the clock offset: the e-stop's budget.
MAX_LATENCY_S = 0.25
# How far the offset estimate moved over its window: beyond this the participant's times cannot
# be put on our clock to within a tick or two.
MAX_CLOCK_UNCERTAINTY_S = 0.1


@dataclass(frozen=True)
class Check:
    name: CheckName
    ok: bool
    reason: str | None = None
    """Why it is red, in words a field engineer acts on (None when green)."""


@dataclass(frozen=True)
class ParticipantGo:
    id: str
    checks: tuple[Check, ...]

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)

    @property
    def reason(self) -> str | None:
        return next((c.reason for c in self.checks if not c.ok), None)


@dataclass(frozen=True)
class GoNoGo:
    """The go/no-go of one run's participants, at one moment."""

    run_id: int | None
    generation: int
    participants: tuple[ParticipantGo, ...]
    confirmed_by: str | None = None
    confirmed_at: float | None = None

    @property
    def go(self) -> bool:
        return (
            self.run_id is not None
            and bool(self.participants)
            and all(p.ok for p in self.participants)
        )

    @property
    def reason(self) -> str | None:
        """The first red check, or None on a go."""
        if self.run_id is None:
            return "no run to arm"
        return next((p.reason for p in self.participants if not p.ok), None)

    @property
    def confirmed(self) -> bool:
        return self.confirmed_by is not None


def assess(
    pid: str,
    link: ParticipantLink | None,
    pose: Pose,
    *,
    now: float,
    tol: Tolerances,
    clock: OffsetEstimate | None,
    site: Site | None,
) -> ParticipantGo:
    """Every check of one participant, each with its reason when red.  A check that depends on
    a missing state is red with "no state" rather than skipped, so the panel never shows green
    for what nobody has seen."""
    state = link.state if link is not None else None
    status = link.status if link is not None else None
    checks: list[Check] = []

    def check(name: CheckName, problem: str | None) -> None:
        checks.append(
            Check(name, problem is None, None if problem is None else f"{pid}: {problem}")
        )

    check(
        "online",
        "no status received yet"
        if status is None
        else (None if status.online else f"offline ({status.detail or 'no detail'})"),
    )
    if state is None or link is None or link.state_received_at is None:
        for name in CHECKS[1:]:
            check(name, "no state received yet")
        return ParticipantGo(pid, tuple(checks))
    check("rtk_fixed", None if state.fix == "rtk_fixed" else f"positioning fix is {state.fix}")
    offset = clock.offset_s if clock is not None else 0.0
    received_age = now - link.state_received_at
    state_age = now - (state.t + offset)
    check(
        "fresh",
        f"no state for {received_age * 1000:.0f} ms"
        if received_age > tol.fresh_state_s
        else (
            f"its latest state is {state_age * 1000:.0f} ms old"
            if state_age > tol.fresh_state_s
            else None
        ),
    )
    placement = pose_problem(pid, link, pose, tol) if status is not None else "no status"
    check("start_pose", None if placement is None else placement.removeprefix(f"{pid}: "))
    rate = link.rate_hz(now)
    latency = link.state_received_at - (state.t + offset)
    check(
        "link",
        f"states arrive at {rate:.0f} Hz (needs {MIN_RATE_HZ:.0f})"
        if rate < MIN_RATE_HZ
        else (
            f"latency {latency * 1000:.0f} ms (at most {MAX_LATENCY_S * 1000:.0f})"
            if latency > MAX_LATENCY_S
            else None
        ),
    )
    check(
        "clock",
        "clock offset not estimated yet"
        if clock is None
        else (
            "clock offset still settling"
            if clock.uncertainty_s is None
            else (
                f"clock offset moves by {clock.uncertainty_s * 1000:.0f} ms"
                if clock.uncertainty_s > MAX_CLOCK_UNCERTAINTY_S
                else None
            )
        ),
    )
    check("geofence", geofence_problem(pid, state.x_m, state.y_m, site))
    return ParticipantGo(pid, tuple(checks))


def geofence_problem(pid: str, x_m: float, y_m: float, site: Site | None) -> str | None:
    """Why a participant at (x, y) (map frame, m) is not inside its geofence, or None (also
    where the site sets none)."""
    if site is None or site.inside(pid, x_m, y_m):
        return None
    area = site.allowed_area(pid)
    assert area is not None  # inside() is true where none is set
    outside_m = area.exterior.distance(Point(x_m, y_m))
    if math.isfinite(outside_m):
        return f"{outside_m:.1f} m outside its geofence"
    return "outside its geofence"


@dataclass(frozen=True)
class Confirmation:
    run_id: int
    generation: int
    actor: str
    at: float


class StaleGoNoGo(Exception):
    """A confirmation of a go/no-go that is no longer the current one, or not a go."""


class GoNoGoBook:
    """The current go/no-go and its confirmation; updated by the supervisor's tick, confirmed
    from the API's threads (hence the lock)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._generation = 0
        self._current = GoNoGo(run_id=None, generation=0, participants=())
        self._confirmation: Confirmation | None = None

    def update(self, run_id: int | None, participants: tuple[ParticipantGo, ...]) -> GoNoGo:
        """The go/no-go as the tick sees it now; a new generation if the run changed or
        something turned red since the last one."""
        with self._lock:
            before = self._current
            candidate = GoNoGo(run_id, before.generation, participants)
            if run_id != before.run_id or (before.go and not candidate.go):
                self._generation += 1
                candidate = GoNoGo(run_id, self._generation, participants)
            c = self._confirmation
            if c is not None and (c.run_id, c.generation) == (run_id, candidate.generation):
                candidate = GoNoGo(run_id, candidate.generation, participants, c.actor, c.at)
            self._current = candidate
            return candidate

    def clear(self) -> None:
        """No go/no-go now (a run is running, the field is latched or on hold)."""
        self.update(None, ())

    @property
    def current(self) -> GoNoGo:
        with self._lock:
            return self._current

    def confirm(self, *, run_id: int, generation: int, actor: str, at: float) -> GoNoGo:
        """The instructor's confirmation of the go/no-go they saw; ``StaleGoNoGo`` unless it is
        the current one and a go."""
        with self._lock:
            now = self._current
            if now.run_id != run_id:
                raise StaleGoNoGo(
                    f"the go/no-go is for run {now.run_id}, not run {run_id}"
                    if now.run_id is not None
                    else "there is no go/no-go to confirm (no run waits to arm)"
                )
            if now.generation != generation:
                raise StaleGoNoGo(
                    f"the go/no-go changed since you looked (now {now.generation}, you saw "
                    f"{generation}): look at it again"
                )
            if not now.go:
                raise StaleGoNoGo(f"no-go: {now.reason}")
            self._confirmation = Confirmation(run_id, generation, actor, at)
            self._current = GoNoGo(run_id, generation, now.participants, actor, at)
            return self._current

    def confirmed_for(self, run_id: int) -> bool:
        """Whether the current go/no-go is a go for ``run_id`` and confirmed."""
        with self._lock:
            now = self._current
            return now.run_id == run_id and now.go and now.confirmed
