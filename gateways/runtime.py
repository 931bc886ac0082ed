"""A device on the field: its solutions become the participant's states, its status says how
the device is doing, and commands get an honest answer.

A gateway only *observes* its vehicle: a VBOX in the VUT, a GNSS receiver on a chassis whose
own controller drives it.  So it follows the field's commands in its status, as the simulated
participants do, without pretending to act on them:

- ``reset``: acknowledged, mode ``ready``: someone drives the vehicle to its start pose, and
  the field checks the pose before it arms;
- ``start``: from ``ready``, mode ``running`` (the vehicle's own driver or ADS drives);
- ``stop``, ``estop``: **refused** with the reason (nothing here can brake the vehicle), so the
  operator's e-stop shows an alarm naming this participant and its safety driver must act;
  the mode still becomes ``stopping`` / ``estopped``, and ``stopped`` once at rest, so the field
  knows the run is over for it;
- trajectories: refused (a VBOX cannot follow one; a chassis takes them on its own link).

Status: ``ready`` only while the fix is RTK (fixed or float), with the last rejection in
``detail``; it goes out on change and every second, with the device's health: ``gnss_age_s``
(the status's time minus the newest solution's GNSS time) and ``link_age_s`` (since the device
last sent the gateway anything, a rejected record included); a GNSS receiver reports no
battery.  With ``out`` (replay to a file) nothing is
published: each state is written as one protocol-v1 JSON object per line.
"""

from __future__ import annotations

import collections
import logging
import threading
from collections.abc import Callable
from typing import TextIO

from gateways.fix import FixQuality as DeviceFix
from gateways.fix import GnssFix, Rejected
from gateways.states import GatewayState, StateEstimator
from mqtt_bridge.client import ThrottledLog
from mqtt_bridge.link import Link
from mqtt_bridge.participant import Health, ParticipantWire, Status
from mqtt_bridge.protocol import (
    ControlMsg,
    FixQuality,
    Message,
    Mode,
    StateMsg,
    TrajectoryMsg,
    encode,
)
from mqtt_bridge.topics import Topic
from solver.site import Site

log = logging.getLogger(__name__)
AT_REST_MPS = 0.1
RTK = ("rtk_fixed", "rtk_float")
NO_ACTUATOR = "{pid} has no actuator here: its safety driver must {what}"


class Gateway:
    """One participant fed by a device; see the module docstring."""

    def __init__(
        self,
        *,
        field_id: str,
        participant: str,
        site: Site,
        link: Link | None = None,
        out: TextIO | None = None,
        rate_hz: float = 20.0,
        clock: Callable[[], float] | None = None,
    ) -> None:
        if (link is None) == (out is None):
            raise ValueError("a gateway either publishes on a link or writes to a file")
        self.pid = participant
        self.estimator = StateEstimator(site, rate_hz=rate_hz)
        self.out = out
        self.wire = None if link is None else ParticipantWire(field_id, participant, link)
        self.clock = clock
        self.published = 0
        self.rejected: collections.Counter[str] = collections.Counter()
        self.last_rejection: str | None = None
        self._mode: Mode = "idle"
        self._fix: DeviceFix | None = None
        self._speed = 0.0
        self._t = 0.0
        self._record_at: float | None = None
        """When the device last sent a record (the gateway's clock)."""
        self._lock = threading.Lock()  # commands arrive on the link's thread
        self._throttled = ThrottledLog(log)
        if self.wire is not None:
            self.wire.on_commands(self._on_command)

    # -- the device's side -----------------------------------------------------------------
    def feed(self, item: GnssFix | Rejected) -> GatewayState | None:
        """One record from the device; the state it published, if any."""
        if self.clock is not None:
            self._record_at = self.clock()
        if isinstance(item, Rejected):
            self._reject(item.where, item.reason)
            return None
        answer = self.estimator.push(item)
        if isinstance(answer, str):
            self._reject(item.where, answer)
            return None
        if answer is None:
            return None
        with self._lock:
            self._fix, self._speed, self._t = answer.fix, answer.speed_mps, answer.t
            if self._mode in ("stopping", "estopped") and abs(answer.speed_mps) < AT_REST_MPS:
                self._mode = "stopped" if self._mode == "stopping" else self._mode
        fix: FixQuality = answer.fix
        if self.out is not None:
            message = StateMsg(
                participant=self.pid,
                seq=self.published,
                t=answer.t,
                x_m=answer.x_m,
                y_m=answer.y_m,
                yaw_rad=answer.yaw_rad,
                speed_mps=answer.speed_mps,
                accel_mps2=answer.accel_mps2,
                fix=fix,
            )
            self.out.write(encode(message).decode() + "\n")
        else:
            assert self.wire is not None
            self.wire.state(
                answer.t,
                x_m=answer.x_m,
                y_m=answer.y_m,
                yaw_rad=answer.yaw_rad,
                speed_mps=answer.speed_mps,
                accel_mps2=answer.accel_mps2,
                fix=fix,
            )
            self.publish_status()
        self.published += 1
        return answer

    def _reject(self, where: str, reason: str) -> None:
        kind = reason.split(":")[0]
        self.rejected[kind] += 1
        self.last_rejection = f"{where}: {reason}"
        self._throttled.warning(kind, "%s: skipped %s", self.pid, self.last_rejection)

    # -- the field's side ------------------------------------------------------------------
    def status(self) -> Status:
        with self._lock:
            fix, mode = self._fix, self._mode
        if fix is None:
            detail = "no solution from the device yet"
        elif fix not in RTK:
            detail = f"positioning fix is {fix}"
        else:
            detail = None
        if self.last_rejection is not None:
            skipped = sum(self.rejected.values())
            detail = (detail + "; " if detail else "") + (
                f"{skipped} record(s) skipped, last {self.last_rejection}"
            )
        ready = fix in RTK and mode == "ready"
        return Status(mode=mode, ready=ready, detail=detail)

    def health(self) -> Health:
        """The ages the gateway can measure (None until the device has sent anything)."""
        now = self._now()
        with self._lock:
            fix_t, record_at = (self._t if self._fix is not None else None), self._record_at
        if record_at is None and fix_t is not None:
            record_at = fix_t  # no clock (tests, replay): the solution's time is the receipt
        return Health(
            gnss_age_s=None if fix_t is None else round(now - fix_t, 3),
            link_age_s=None if record_at is None else round(now - record_at, 3),
        )

    def publish_status(self, *, online: bool = True) -> None:
        if self.wire is not None:
            self.wire.status(self._now(), self.status(), online=online, health=self.health())

    def _now(self) -> float:
        return self.clock() if self.clock is not None else self._t

    def _on_command(self, topic: Topic, message: Message, t_recv: float) -> None:
        if not isinstance(message, ControlMsg | TrajectoryMsg):
            return
        ok, detail = self._answer(message)
        assert self.wire is not None
        self.wire.ack(self._now(), message.cmd_id, ok=ok, detail=detail)
        self.publish_status()

    def _answer(self, message: ControlMsg | TrajectoryMsg) -> tuple[bool, str | None]:
        if isinstance(message, TrajectoryMsg):
            return False, f"{self.pid} is observed by a gateway: it cannot follow a trajectory"
        with self._lock:
            if message.action == "reset":
                if abs(self._speed) >= AT_REST_MPS or self._mode in ("running", "stopping"):
                    return False, f"{self.pid} cannot reset while moving or running"
                self._mode = "ready"
                return True, f"{self.pid}'s driver takes it to its start pose; the field checks"
            if message.action == "start":
                if self._mode != "ready":
                    return False, f"{self.pid} cannot start while {self._mode}: reset it first"
                self._mode = "running"
                return True, f"{self.pid} drives itself: nothing to actuate"
            at_rest = abs(self._speed) < AT_REST_MPS
            if message.action == "estop":
                self._mode = "estopped"
                return False, NO_ACTUATOR.format(pid=self.pid, what="stop it now")
            if self._mode in ("running", "ready"):
                self._mode = "stopped" if at_rest else "stopping"
            return False, NO_ACTUATOR.format(pid=self.pid, what="stop it")
