"""A standoff at the conflict area: both vehicles waiting for each other, and how the target
ends it.

The game has the target wait for the VUT (yield) or the VUT wait for the target (rush); a VUT
that behaves otherwise than the planner's model can wait too, and then both stand before the
conflict area for good (issue 13, item 10: 28 s at rest until the run's time limit, the
planner still showing "rush").  This module sees that and decides, deterministically, what the
target does.  Pure: states in, a decision out, time is an argument.

**Detection.**  A standoff begins when both the target and the VUT are *at rest* (speed below
``REST_SPEED_MPS``) *near* the conflict area (within ``NEAR_M`` of their entry, or inside it)
and *neither has passed* it; it is declared once that has lasted ``DWELL_S``.

**Resolution**, decided the cycle it is declared (``DWELL_S`` + one 0.1 s cycle after both came
to rest, inside the 3 s the issue asks for, ``RESOLVE_WITHIN_S``):

- *yield* — the target is not in the area: it holds at rest where it stands, before its entry,
  and gives the VUT the way.  It does not back off: the chassis's trajectories carry speeds
  >= 0 only (solver/motion/trajectory.py ``validate``), and a target reversing in its lane
  towards whatever is behind it is a manoeuvre nobody on the track expects.  A target at rest
  cannot hit anything, and a VUT that was waiting for it now sees a target that is not coming
  (the built-in driver takes a standing target as not coming, sim/generic_driver.py).  The hold
  lasts until the VUT has left the area; then the game plans the target's crossing again.  If
  the VUT stays at rest for ``GIVE_WAY_S`` after that without entering the area, nothing the
  target can do safely will resolve it: the standoff is *unresolved* and the run ends (a
  controlled stop, the instructor takes over).
- *clear* — the target is already in the area and the VUT is at rest outside it: the target
  drives out at a creep (``CLEAR_SPEED_MPS``, ``CLEAR_ACCEL_MPS2``).  The VUT's footprint
  touches the target's corridor exactly when its arc length is inside its own occupancy interval
  (solver/conflict.py), so a VUT at least ``CLEAR_MARGIN_M`` before its entry is outside every
  part of the target's path, ahead included; a crawl through the area cannot reach it.  The
  condition is checked every cycle: if the VUT moves into that margin, the run ends
  (*unresolved*); the safety shield (solver.shield), which every trajectory passes, then has
  the target clear the area at full acceleration rather than stand in the VUT's path.
- *hold* — the target is in the area and the VUT is in or at its edge: driving on could hit it
  and the target cannot back out, so the target holds and the run ends at once (*unresolved*).

A standoff is *resolved* when the deadlock is broken: the VUT has entered the area (yield) or
the target has left it (clear).  Either way the run's PET is not a realisation of the requested
ψ*, so the run is not valid (docs/method.md §10).

The operator's alarm (``Standoff.alarm``) is shown while the standoff lasts and for
``ALARM_LINGER_S`` after it is over, so that a standoff resolved in a second is still seen.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

REST_SPEED_MPS = 0.3
"""Below this a vehicle is at rest (m/s): above a VBOX's speed noise (~0.03 m/s) and a
chassis's station-keeping drift, below any deliberate creep (the target's approach launches at
1.5 m/s², a car's creep is ~1-2 m/s); the built-in driver uses the same figure for "moving"."""
DWELL_S = 1.5
"""How long both must be at rest before it is a standoff (s).  Long enough that a vehicle
restarting after the other has stopped is not one: a driver's perception-reaction time to an
expected event is ~0.7-1 s (Green, Transp. Hum. Factors 2(3), 2000) and a car then needs
~0.3 s to pass ``REST_SPEED_MPS``; short enough that with a 0.1 s cycle and the 0.5 s stale-
state bound the target's decision is out well inside ``RESOLVE_WITHIN_S``."""
RESOLVE_WITHIN_S = 3.0
"""The target decides within this long after both came to rest (s; issue 13, item 10)."""
NEAR_M = 20.0
"""A vehicle at rest within this arc length of its entry of the area is waiting at it (m).  A
stop line is set back from the conflict area by a crosswalk (~3-4 m) and a stopping margin
(1-2 m), a cautious driver or an ADS that sees an object near its path holds a car length or
two (5-10 m) further back, and the target's own standoff is 3 m before its entry
(GameConfig.leader_approach_m).  It must reach at least as far as the game's δ guard goes
blind: with the VUT standing 15 m before its entry the VUT model's crossing never comes inside
the game's horizon, the interaction never starts and δ never fires; both stood for the rest
of the run (measured in lockstep).  20 m is 4.5 s from rest at 2 m/s²: a vehicle that could
still be through the area within seconds."""
CLEAR_MARGIN_M = 0.5
"""The VUT must be at least this far before its entry for the target to drive through (m):
covers the VUT's lateral offset from its path and its heading error at rest, which the
occupancy interval (computed on the path) does not see."""
CLEAR_SPEED_MPS = 1.0
"""The target's speed while clearing the area (m/s): it stops within 0.17 m at 3 m/s²."""
CLEAR_ACCEL_MPS2 = 0.5
"""The target's acceleration to that speed (m/s²), gentle so that the VUT's driver sees it."""
GIVE_WAY_S = 5.0
"""How long a yielding target waits for a VUT that stays at rest without entering the area
before the run ends (s): a driver who is given the way takes it within a few seconds; a VUT
that does not will not be moved by waiting longer."""
ALARM_LINGER_S = 5.0
"""The operator's alarm stays this long after the standoff is over (s)."""

Action = Literal["yield", "clear", "hold"]


@dataclass(frozen=True)
class Approach:
    """One vehicle relative to its occupancy of the conflict area (its own path, m and m/s)."""

    s_m: float
    """Arc length of the vehicle's reference point."""
    speed_mps: float
    s_in_m: float
    """Arc length at which its footprint enters the area."""
    s_out_m: float
    """Arc length at which its footprint has left the area."""

    @property
    def at_rest(self) -> bool:
        return self.speed_mps < REST_SPEED_MPS

    @property
    def inside(self) -> bool:
        return self.s_in_m <= self.s_m < self.s_out_m

    @property
    def passed(self) -> bool:
        return self.s_m >= self.s_out_m

    @property
    def near(self) -> bool:
        """Within ``NEAR_M`` of its entry or inside the area, and not past it."""
        return not self.passed and self.s_in_m - self.s_m <= NEAR_M


@dataclass(frozen=True)
class Standoff:
    """A standoff and what the target does about it; times on the caller's clock (s)."""

    target: str
    began_at_s: float
    """Since when both were at rest near the area."""
    decided_at_s: float
    """When it was declared and the target's action decided (``began_at_s`` + ``DWELL_S``)."""
    action: Action
    """What the target was told to do (a clearing target that has to stop keeps "clear", with
    ``unresolved_at_s``: it then stands)."""
    resolved_at_s: float | None = None
    """When the deadlock was broken: the VUT entered the area (yield) or the target left it
    (clear); None while it lasts or when it was not."""
    unresolved_at_s: float | None = None
    """When it was found that the target cannot resolve it safely: the run ends."""
    released_at_s: float | None = None
    """When the target was handed back to its planner (the standoff is over)."""

    @property
    def over_at_s(self) -> float | None:
        """When the standoff ended, one way or the other (None while it lasts)."""
        ends = [t for t in (self.released_at_s, self.unresolved_at_s) if t is not None]
        return min(ends) if ends else None

    @property
    def ends_run(self) -> bool:
        return self.unresolved_at_s is not None

    @property
    def controls_target(self) -> bool:
        """Whether the target follows this standoff's action rather than its planner."""
        return self.released_at_s is None

    def alarm(self, t_s: float) -> str | None:
        """The text for the operator at ``t_s``, or None once it has lingered long enough."""
        over = self.over_at_s
        if over is not None and t_s - over > ALARM_LINGER_S:
            return None
        head = f"standoff at the conflict area: target {self.target}"
        if self.unresolved_at_s is not None:
            why = {
                "yield": "yielded, the VUT did not take the way",
                "clear": "stopped clearing, the VUT moved towards its path",
                "hold": "holds in the area, the VUT is in its path",
            }[self.action]
            return f"{head} {why}; run stopped"
        if self.resolved_at_s is not None:
            done = {"yield": "yielded, the VUT has the way", "clear": "has cleared the area"}
            return f"{head} {done.get(self.action, self.action)}"
        return f"{head} {'clears the area' if self.action == 'clear' else 'yields'}"


class StandoffMonitor:
    """Watches one target and the VUT; ``update`` every cycle with their current states."""

    def __init__(self, target: str) -> None:
        self.target = target
        self._rest_since: float | None = None
        self._vut_moving_at: float | None = None
        self.standoff: Standoff | None = None

    def update(self, t_s: float, target: Approach, vut: Approach) -> Standoff | None:
        """The standoff after this cycle (None if there is none and has been none)."""
        s = self.standoff
        if s is None:
            waiting = target.near and vut.near and target.at_rest and vut.at_rest
            if not waiting:
                self._rest_since = None
                return None
            if self._rest_since is None:
                self._rest_since = t_s
            if t_s - self._rest_since < DWELL_S:
                return None
            self.standoff = s = Standoff(
                target=self.target,
                began_at_s=self._rest_since,
                decided_at_s=t_s,
                action=self._decide(target, vut),
            )
            self._vut_moving_at = None
            if s.action == "hold":
                self.standoff = s = replace(s, unresolved_at_s=t_s)
            return s
        if s.over_at_s is not None:
            return s
        if not vut.at_rest:
            self._vut_moving_at = t_s
        if s.action == "yield":
            if s.resolved_at_s is None and vut.s_m >= vut.s_in_m:
                s = replace(s, resolved_at_s=t_s)
            if vut.passed:
                s = replace(s, released_at_s=t_s)
            elif s.resolved_at_s is None and vut.at_rest:
                since = max(s.decided_at_s, self._vut_moving_at or s.decided_at_s)
                if t_s - since >= GIVE_WAY_S:
                    s = replace(s, unresolved_at_s=t_s)
        elif s.action == "clear":
            if target.passed:
                s = replace(s, resolved_at_s=t_s, released_at_s=t_s)
            elif not _outside_path(vut):
                s = replace(s, unresolved_at_s=t_s)
        self.standoff = s
        return s

    @staticmethod
    def _decide(target: Approach, vut: Approach) -> Action:
        if not target.inside:
            return "yield"
        return "clear" if _outside_path(vut) else "hold"


def _outside_path(vut: Approach) -> bool:
    """Whether the VUT's footprint is clear of the whole of the target's corridor, with margin
    (solver/conflict.py: it touches the corridor exactly while inside its occupancy)."""
    return vut.s_m < vut.s_in_m - CLEAR_MARGIN_M
