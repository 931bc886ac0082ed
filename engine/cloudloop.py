"""One run's cloud side on any link and any clock: the code path both clocks share.

It starts the participants, feeds their states into ``solver.closedloop.RunLoop``, sends the
targets' trajectories every cycle, watches for stale links and for stop / e-stop from the
backend, and stops everyone at the end.  The real-time worker calls ``cycle(time.time())`` at
10 Hz; a lockstep campaign calls it from the simulated clock's tick.

Every participant stamps its states with its own clock.  The loop moves those times onto its
own clock with a per-link offset estimate (``solver.clocksync``) before the closed loop
sees them, and sends each target its trajectory's ``t0`` on the target's clock, so a VBOX or
chassis PC that is seconds off neither shifts the measured PET nor looks fresh or stale
wrongly.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass

from mqtt_bridge.commands import Commander
from mqtt_bridge.link import Link
from mqtt_bridge.protocol import Message, RunControlMsg, StateMsg, StatusMsg, TrajectoryPoint
from mqtt_bridge.topics import Topic, all_participants, field_topic
from solver.clocksync import ClockBook
from solver.closedloop import RunLoop
from solver.geometry import ReferencePath
from solver.site import Site
from solver.trajectory import Trajectory

log = logging.getLogger(__name__)

CYCLE_S = 0.1
STALE_S = 0.5
# Participants need a moment to act on "start" before their silence means anything.
START_GRACE_S = 1.0
RTK_LOSS_S = 1.0
"""A participant without an RTK fix for longer than this while running e-stops the run (s):
its position is then off by decimetres or more, too much to keep a conflict within a lane."""


@dataclass(frozen=True)
class Outcome:
    state: str
    """"completed" or "aborted"."""
    reason: str | None
    emergency: bool = False


def trajectory_points(trajectory: Trajectory, path: ReferencePath) -> list[TrajectoryPoint]:
    """A trajectory as wire points on ``path``: (x, y, yaw) with its lateral offset applied,
    the offset itself, speed and acceleration."""
    xs, ys, yaws = trajectory.cartesian(path)
    return [
        TrajectoryPoint(
            x_m=float(x),
            y_m=float(y),
            yaw_rad=float(h),
            speed_mps=float(v),
            accel_mps2=float(a),
            l_m=float(l),
        )
        for x, y, h, v, a, l in zip(
            xs, ys, yaws, trajectory.v, trajectory.a, trajectory.l, strict=True
        )
    ]


class CloudLoop:
    def __init__(
        self,
        *,
        loop: RunLoop,
        link: Link,
        field_id: str,
        run_id: int,
        clock: Callable[[], float],
        cycle_ms: Callable[[], float] | None = None,
        site: Site | None = None,
        rtk_loss_s: float = RTK_LOSS_S,
    ) -> None:
        self.loop = loop
        self.link = link
        self.field_id = field_id
        self.run_id = run_id
        self.clock = clock
        self.commander = Commander(link, field_id, clock)
        self.participants = [p.id for p in loop.scenario.participants]
        self._lock = threading.Lock()
        self.clocks = ClockBook()
        self._last_seen: dict[str, float] = {}
        """When each participant's latest state was sent, on our clock (s)."""
        self._stop: Outcome | None = None
        self._t_start: float | None = None
        self._cycle_ms = cycle_ms
        self.site = site
        self.rtk_loss_s = rtk_loss_s
        self._where: dict[str, tuple[float, float]] = {}
        self._rtk_since: dict[str, float] = {}
        """When each participant's states stopped being RTK-fixed (our clock, s)."""
        self._fenced: set[str] = set()
        """Targets stopped because a plan would have left their area."""
        self.alarms: list[tuple[float, str]] = []
        """Each distinct alarm the run raised, with when it first appeared (our clock, s): for
        the run's record after the run (no database write inside the 10 Hz loop)."""

    # -- wiring ----------------------------------------------------------------------------
    def attach(self) -> None:
        self.link.subscribe(all_participants(self.field_id, "state"), self._on_state)
        self.link.subscribe(all_participants(self.field_id, "status"), self._on_status, qos=1)
        self.link.subscribe(field_topic(self.field_id, "run_control"), self._on_run_control, qos=1)

    def _on_state(self, topic: Topic, message: Message, received: float) -> None:
        assert isinstance(message, StateMsg)
        pid = message.participant
        self.clocks.observe(pid, message.t, received)
        t_s = self.clocks.to_local(pid, message.t)
        with self._lock:
            self.loop.observe(
                pid, t_s=t_s, x_m=message.x_m, y_m=message.y_m, speed_mps=message.speed_mps
            )
            # The send time, not the receive time: a state held up in a queue or a burst after
            # an outage is as old as it is, not as fresh as its arrival.
            self._last_seen[pid] = max(t_s, self._last_seen.get(pid, t_s))
            self._where[pid] = (message.x_m, message.y_m)
            if message.fix == "rtk_fixed":
                self._rtk_since.pop(pid, None)
            else:
                self._rtk_since.setdefault(pid, t_s)

    def _on_status(self, topic: Topic, message: Message, received: float) -> None:
        """A participant of this run that reports an e-stop ends the run, whoever stopped it
        (the API's e-stop, a hand-held remote at the track, the chassis itself): the loop does
        not plan on for a field that has stopped, even if the backend's word never came."""
        assert isinstance(message, StatusMsg)
        if message.participant in self.participants and message.mode == "estopped":
            with self._lock:
                if self._stop is None:
                    self._stop = Outcome(
                        "aborted", f"{message.participant} reports an emergency stop", True
                    )

    def _on_run_control(self, topic: Topic, message: Message, received: float) -> None:
        assert isinstance(message, RunControlMsg)
        if message.run_id == self.run_id:
            with self._lock:
                self._stop = Outcome(
                    "aborted",
                    message.reason or f"{message.action} requested",
                    emergency=message.action == "estop",
                )

    # -- the run ---------------------------------------------------------------------------
    def start(self, *, cruise_speed_mps: float | None) -> None:
        self._t_start = self.clock()
        for p in self.loop.scenario.participants:
            self.commander.control(
                p.id,
                "start",
                run_id=self.run_id,
                cruise_speed_mps=cruise_speed_mps if p.role == "vut" else None,
            )

    def cycle(self, now: float) -> Outcome | None:
        """One planning cycle at ``now``; the outcome once the run is over."""
        assert self._t_start is not None, "start() first"
        with self._lock:
            if self._stop is not None:
                return self._stop
            if now - self._t_start > START_GRACE_S:
                for pid in self.participants:
                    age = now - self._last_seen.get(pid, self._t_start)
                    if age > STALE_S:
                        return Outcome(
                            "aborted", f"{pid}: no state for {age * 1000:.0f} ms, run aborted"
                        )
            fenced = self._geofence_breach(now)
            if fenced is not None:
                return fenced
            out = self.loop.step(now)
        if out.alarm is not None and (not self.alarms or self.alarms[-1][1] != out.alarm):
            self.alarms.append((now, out.alarm))
            log.warning("run %s: %s", self.run_id, out.alarm)
        scenario = self.loop.scenario
        for pid, trajectory in out.trajectories.items():
            if pid in self._fenced:
                continue
            points = trajectory_points(trajectory, scenario.path(pid))
            if self.site is not None and not self.site.path_inside(
                pid, [p.x_m for p in points], [p.y_m for p in points]
            ):
                # Never sent: the target stops instead, and stays stopped for this run.
                self._fenced.add(pid)
                self.commander.control(pid, "stop", run_id=self.run_id)
                alarm = f"{pid}: its plan would leave its area; stopped instead"
                self.alarms.append((now, alarm))
                log.warning("run %s: %s", self.run_id, alarm)
                continue
            self.commander.trajectory(
                pid,
                run_id=self.run_id,
                t0=self.clocks.to_sender(pid, trajectory.t0_s),
                dt_s=trajectory.dt_s,
                points=points,
            )
            self.commander.planner(
                pid,
                run_id=self.run_id,
                predicted_pet_s=out.predicted_pet_s,
                predicted_psi_s=out.predicted_signed_pet_s,
                strategy=out.strategy,
                plan_xy=[(p.x_m, p.y_m) for p in points],
                cycle_ms=self._cycle_ms() if self._cycle_ms else None,
                alarm=out.alarm,
            )
        return Outcome("completed", out.done_reason) if out.done else None

    def _geofence_breach(self, now: float) -> Outcome | None:
        """An emergency when a participant is outside its area (the site's geofences) or has
        been without an RTK fix for longer than ``rtk_loss_s``."""
        if self.site is not None:
            for pid, (x, y) in self._where.items():
                if pid in self.participants and not self.site.inside(pid, x, y):
                    return Outcome(
                        "aborted", f"{pid} is outside its area at ({x:.1f}, {y:.1f}) m", True
                    )
        for pid, since in self._rtk_since.items():
            if pid in self.participants and now - since > self.rtk_loss_s:
                return Outcome(
                    "aborted", f"{pid}: no RTK fix for {now - since:.1f} s while running", True
                )
        return None

    def finish(self, outcome: Outcome) -> None:
        """Stop every participant: e-stop after an emergency, a controlled stop otherwise."""
        action = "estop" if outcome.emergency else "stop"
        for pid in self.participants:
            self.commander.control(pid, action, run_id=self.run_id)  # type: ignore[arg-type]
