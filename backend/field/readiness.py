"""Is every participant present, fresh, healthy and at its start pose?  Pure checks."""

from __future__ import annotations

import math
from dataclasses import dataclass

from backend.live.hub import ParticipantLink
from solver.geometry import wrap_angle
from solver.scenario import Pose


@dataclass(frozen=True)
class Tolerances:
    fresh_state_s: float
    position_m: float
    yaw_rad: float
    speed_mps: float = 0.1


def presence_problem(
    pid: str,
    link: ParticipantLink | None,
    now: float,
    tol: Tolerances,
    *,
    clock_offset_s: float = 0.0,
) -> str | None:
    """Why a participant cannot take part at all right now (None when it can).

    A state must have arrived recently (our clock only) *and* be recent: its send time, moved
    onto our clock with the link's ``clock_offset_s`` (``solver.clocksync``; 0 takes the
    participant's clock as ours), is no older than ``tol.fresh_state_s``.  The second check
    catches states that arrive steadily but late (a queue, a burst after an outage) without
    mistaking a skewed clock for either.
    """
    if link is None or link.state is None or link.state_received_at is None:
        return f"{pid}: no state received yet"
    if link.status is None or not link.status.online:
        return f"{pid}: offline"
    age = now - link.state_received_at
    if age > tol.fresh_state_s:
        return f"{pid}: no state for {age * 1000:.0f} ms"
    state_age = now - (link.state.t + clock_offset_s)
    if state_age > tol.fresh_state_s:
        held = link.state_received_at - (link.state.t + clock_offset_s)
        return (
            f"{pid}: its latest state is {state_age * 1000:.0f} ms old (it arrived "
            f"{held * 1000:.0f} ms later than its link's fastest)"
        )
    if link.state.fix in ("none", "gps", "dead_reckoning"):
        return f"{pid}: positioning fix is {link.state.fix}"
    return None


def pose_problem(pid: str, link: ParticipantLink, pose: Pose, tol: Tolerances) -> str | None:
    """Why a present participant is not ready at ``pose`` (None when it is); a reset cures these."""
    state, status = link.state, link.status
    assert state is not None and status is not None
    if status.watchdog == "tripped":
        return f"{pid}: watchdog tripped ({status.detail or 'no detail'})"
    distance = math.hypot(state.x_m - pose.x_m, state.y_m - pose.y_m)
    if distance > tol.position_m:
        return f"{pid}: {distance:.1f} m from its start pose"
    yaw_error = abs(float(wrap_angle(state.yaw_rad - pose.yaw_rad)))
    if yaw_error > tol.yaw_rad:
        return f"{pid}: heading {math.degrees(yaw_error):.0f} deg off its start pose"
    if abs(state.speed_mps) > tol.speed_mps:
        return f"{pid}: still moving ({state.speed_mps:.1f} m/s)"
    if not status.ready or status.mode != "ready":
        return f"{pid}: not ready (mode {status.mode})"
    return None
