"""A participant's side of protocol v1, whatever moves it: the simulated field and every gateway
(a VBOX, a GNSS receiver, an INS) speak through this, so none of them copies the wire.

Per participant ``pid``, on its own link (one connection each: a connection has one last will,
and a real field has one modem per vehicle):

- ``.../<pid>/state``: ``StateMsg`` at the caller's rate, QoS 1 (the broker keeps each for the
  bridge's persistent session), ``seq`` +1 per state;
- ``.../<pid>/status``: ``StatusMsg``, retained, QoS 1, on every change and at least every
  ``STATUS_PERIOD_S``; the last will (``offline_will``) says ``online=false``;
- ``.../<pid>/cmd`` (subscribed, QoS 1): commands, handed to the caller's handler;
- ``.../<pid>/ack``: ``AckMsg`` for every command the caller answers.

One sequence counter per message type, so a gap in state ``seq`` means a lost state.  Times are
the caller's clock (GNSS time for a gateway, simulated time for the field): the cloud estimates
each sender's clock offset from what arrives (solver/clocksync.py).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from itertools import count
from typing import Literal

from mqtt_bridge.client import Handler
from mqtt_bridge.link import Link
from mqtt_bridge.protocol import AckMsg, FixQuality, Mode, StateMsg, StatusMsg
from mqtt_bridge.topics import participant_topic

STATUS_PERIOD_S = 1.0


@dataclass(frozen=True)
class Status:
    """What a participant says about itself (``StatusMsg`` without the envelope)."""

    mode: Mode
    ready: bool
    watchdog: Literal["ok", "tripped"] = "ok"
    detail: str | None = None


@dataclass(frozen=True)
class Health:
    """A device's measured health, sent with its status where it measures it (None: it does
    not).  Kept apart from ``Status``: these change at every tick, and a status goes out on a
    change of mode, readiness or detail, and with these at its 1 Hz beat."""

    battery_pct: float | None = None
    gnss_age_s: float | None = None
    link_age_s: float | None = None


def offline_will(field_id: str, pid: str, detail: str) -> tuple[str, StatusMsg]:
    """The retained status the broker publishes for ``pid`` when its connection dies."""
    return (
        participant_topic(field_id, pid, "status"),
        StatusMsg(participant=pid, seq=0, t=time.time(), online=False, detail=detail),
    )


class ParticipantWire:
    """One participant's messages on its link; see the module docstring."""

    def __init__(self, field_id: str, pid: str, link: Link) -> None:
        self.field_id, self.pid, self.link = field_id, pid, link
        self._topics = {c: participant_topic(field_id, pid, c) for c in ("state", "status", "ack")}
        self._seq = {"state": count(), "status": count(1), "ack": count()}
        self._last_status: Status | None = None
        self._last_status_t = -1e18

    def on_commands(self, handler: Handler) -> None:
        self.link.subscribe(participant_topic(self.field_id, self.pid, "cmd"), handler, qos=1)

    def state(
        self,
        t: float,
        *,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        speed_mps: float,
        accel_mps2: float,
        fix: FixQuality = "rtk_fixed",
    ) -> None:
        self.link.publish(
            self._topics["state"],
            StateMsg(
                participant=self.pid,
                seq=next(self._seq["state"]),
                t=t,
                x_m=x_m,
                y_m=y_m,
                yaw_rad=yaw_rad,
                speed_mps=speed_mps,
                accel_mps2=accel_mps2,
                fix=fix,
            ),
            qos=1,
        )

    def status(
        self, t: float, status: Status, *, online: bool = True, health: Health | None = None
    ) -> bool:
        """Publish ``status`` if it changed, if the last one is ``STATUS_PERIOD_S`` old, or if
        going offline; whether it was published."""
        due = t - self._last_status_t >= STATUS_PERIOD_S - 1e-9
        if online and status == self._last_status and not due:
            return False
        self._last_status, self._last_status_t = status, t
        measured = health if health is not None and online else Health()
        self.link.publish(
            self._topics["status"],
            StatusMsg(
                participant=self.pid,
                seq=next(self._seq["status"]),
                t=t,
                online=online,
                mode=status.mode if online else None,
                ready=status.ready and online,
                watchdog=status.watchdog,
                detail=status.detail,
                battery_pct=_within(measured.battery_pct, 100.0),
                gnss_age_s=_within(measured.gnss_age_s, 86400.0),
                link_age_s=_within(measured.link_age_s, 86400.0),
            ),
            qos=1,
            retain=True,
        )
        return True

    def ack(self, t: float, cmd_id: str, *, ok: bool, detail: str | None = None) -> None:
        self.link.publish(
            self._topics["ack"],
            AckMsg(
                participant=self.pid,
                seq=next(self._seq["ack"]),
                t=t,
                cmd_id=cmd_id,
                ok=ok,
                detail=detail,
            ),
            qos=1,
        )


def _within(value: float | None, upper: float) -> float | None:
    """A measurement clamped to the protocol's bounds: a battery that reports 100.4 % is full,
    not an invalid message, and a clock step must not make an age negative."""
    return None if value is None else min(max(value, 0.0), upper)
