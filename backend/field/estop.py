"""The emergency stop, confirmed end to end (docs/safety.md, "Emergency stop").

An e-stop goes to every participant as a QoS 1 ``control`` command on a connection of its own
(the API's other link carries resets and run control; nothing queued there can delay this
one), and every participant acknowledges it on its ``ack`` topic, echoing the ``cmd_id``.  The
dispatcher keeps each participant's e-stop *sent* until its ack arrives, re-sends it every
``RESEND_S`` (backing off to ``RESEND_MAX_S`` for one that stays silent: a radio outage, a dead
chassis PC) for as long as the latch holds, and raises an alarm when any participant has not
acknowledged within ``ALARM_AFTER_S``.  A participant that shows up while the latch holds is
e-stopped too.

Nothing here touches the database: the record of each e-stop (who, to whom, every ack) is handed
to ``on_record`` after the wire, for the caller to persist.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from mqtt_bridge.link import Link
from mqtt_bridge.protocol import AckMsg, ControlMsg, Message
from mqtt_bridge.topics import Topic, all_participants, participant_topic

log = logging.getLogger(__name__)

RESEND_S = 0.1
"""An unacknowledged e-stop is sent again this often at first (s)."""
RESEND_MAX_S = 1.0
"""…backing off to this for a participant that stays silent (s)."""
ALARM_AFTER_S = 0.2
"""An e-stop not acknowledged by every participant this long after it was sent is an alarm (s)."""
FLUSH_S = 0.02
"""The longest the e-stop's caller waits for the broker to take the e-stops (s)."""


@dataclass
class ParticipantEstop:
    participant: str
    cmd_id: str
    first_sent_at: float
    last_sent_at: float
    sends: int = 1
    acked_at: float | None = None
    refused: str | None = None
    """The participant's reason if it acknowledged with ``ok=false`` (it did not stop)."""

    @property
    def confirmed(self) -> bool:
        return self.acked_at is not None and self.refused is None


@dataclass
class Estop:
    """One emergency stop and what became of it on the wire."""

    key: str
    at: float
    actor: str
    role: str
    participants: dict[str, ParticipantEstop] = field(default_factory=dict)
    alarm: str | None = None
    confirmed_at: float | None = None
    active: bool = True
    """Still re-sent: until every participant confirmed, or the latch was reset."""

    @property
    def confirmed(self) -> bool:
        return bool(self.participants) and all(p.confirmed for p in self.participants.values())


Recorder = Callable[[Estop], None]


class EstopDispatcher:
    """Sends, re-sends and tracks e-stops on ``link`` (which no other component publishes on).

    Thread-safe: ``trigger`` is called from the API's event loop, acks arrive on the link's
    network thread, ``tick`` runs on a timer thread of its own (``start``).
    """

    def __init__(
        self,
        link: Link,
        field_id: str,
        *,
        clock: Callable[[], float] = time.time,
        on_record: Recorder | None = None,
    ) -> None:
        self.link = link
        self.field_id = field_id
        self.clock = clock
        self.on_record = on_record
        self._lock = threading.Lock()
        self._current: Estop | None = None
        self._by_cmd: dict[str, ParticipantEstop] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # -- lifecycle -------------------------------------------------------------------------
    def attach(self) -> None:
        """Listen for acknowledgements (call before the link connects, or at any time after)."""
        self.link.subscribe(all_participants(self.field_id, "ack"), self._on_ack, qos=1)

    def start(self) -> EstopDispatcher:
        self._thread = threading.Thread(target=self._run, name="estop-dispatcher", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)

    # -- commands --------------------------------------------------------------------------
    def trigger(self, participants: list[str], *, actor: str, role: str) -> Estop:
        """E-stop every participant now; returns a copy of the e-stop as sent (``snapshot()``
        shows its acknowledgements as they come)."""
        now = self.clock()
        estop = Estop(key=uuid.uuid4().hex, at=now, actor=actor, role=role)
        with self._lock:
            previous, self._current = self._current, estop
            if previous is not None:
                previous.active = False
            self._by_cmd.clear()
            for pid in dict.fromkeys(participants):
                self._send_new(estop, pid, now)
        # Before anything else runs on this thread: the e-stops leave now, not when the reply
        # and the record have been built (which took ~5 ms of the latency).  Bounded: a broker
        # that does not answer is the re-sends' and the alarm's business, not the reply's.
        self.link.flush(FLUSH_S)
        log.warning("EMERGENCY STOP by %s (%s): sent to %s", actor, role, ", ".join(participants))
        if previous is not None:
            self._record(previous)
        self._record(estop)
        with self._lock:
            return _copy(estop)

    def extend(self, participants: list[str]) -> list[str]:
        """While latched: e-stop participants that the current e-stop has not reached yet (one
        that came online after it).  Returns those newly sent to."""
        now = self.clock()
        with self._lock:
            estop = self._current
            if estop is None or not estop.active:
                return []
            new = [p for p in dict.fromkeys(participants) if p not in estop.participants]
            for pid in new:
                self._send_new(estop, pid, now)
            if new:
                estop.confirmed_at = None
        if new:
            log.warning("e-stop extended to %s (appeared while latched)", ", ".join(new))
            self._record(estop)
        return new

    def release(self) -> None:
        """The latch was reset: stop re-sending."""
        with self._lock:
            estop = self._current
            if estop is not None:
                estop.active = False
            self._by_cmd.clear()
        if estop is not None:
            self._record(estop)

    @property
    def current(self) -> Estop | None:
        return self._current

    def snapshot(self) -> Estop | None:
        """A copy of the current e-stop that later acks do not change."""
        with self._lock:
            return None if self._current is None else _copy(self._current)

    # -- the wire --------------------------------------------------------------------------
    def _send_new(self, estop: Estop, pid: str, now: float) -> None:
        sent = ParticipantEstop(
            participant=pid, cmd_id=uuid.uuid4().hex, first_sent_at=now, last_sent_at=now
        )
        estop.participants[pid] = sent
        self._by_cmd[sent.cmd_id] = sent
        self._publish(sent)

    def _publish(self, sent: ParticipantEstop) -> None:
        message = ControlMsg(
            participant=sent.participant,
            seq=self.link.next_seq(),
            t=self.clock(),
            cmd_id=sent.cmd_id,
            action="estop",
        )
        try:
            self.link.publish(
                participant_topic(self.field_id, sent.participant, "cmd"), message, qos=1
            )
        except Exception:  # a link that refuses now is retried at the next tick
            log.exception("e-stop to %s could not be published; retrying", sent.participant)

    def _on_ack(self, topic: Topic, message: Message, received: float) -> None:
        if not isinstance(message, AckMsg):
            return
        with self._lock:
            sent = self._by_cmd.get(message.cmd_id)
            if sent is None or sent.participant != message.participant or sent.acked_at:
                return
            sent.acked_at = received
            sent.refused = None if message.ok else (message.detail or "refused")
            estop = self._current
            newly_confirmed = estop is not None and estop.confirmed and estop.confirmed_at is None
            if newly_confirmed and estop is not None:
                estop.confirmed_at = received
                estop.alarm = None
        if sent.refused is not None:
            log.error("%s REFUSED the e-stop: %s", sent.participant, sent.refused)
        if newly_confirmed and estop is not None:
            log.warning(
                "e-stop confirmed by every participant in %.0f ms",
                (received - estop.at) * 1000.0,
            )
            self._record(estop)

    # -- re-sending and the alarm ----------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.wait(RESEND_S / 2):
            try:
                self.tick()
            except Exception:  # the re-sender must outlive whatever one tick does
                log.exception("e-stop re-send tick failed")

    def tick(self) -> None:
        now = self.clock()
        raise_alarm: Estop | None = None
        with self._lock:
            estop = self._current
            if estop is None or not estop.active:
                return
            pending = [p for p in estop.participants.values() if not p.confirmed]
            for sent in pending:
                if sent.acked_at is not None:
                    continue  # refused: re-sending the same command will not change its mind
                interval = min(RESEND_MAX_S, RESEND_S * 2 ** max(0, sent.sends - 3))
                if now - sent.last_sent_at >= interval:
                    sent.sends += 1
                    sent.last_sent_at = now
                    self._publish(sent)
            if pending and estop.alarm is None and now - estop.at >= ALARM_AFTER_S:
                estop.alarm = _alarm_text(pending, now)
                raise_alarm = estop
            elif pending and estop.alarm is not None:
                estop.alarm = _alarm_text(pending, now)
        if raise_alarm is not None:
            log.error("E-STOP NOT CONFIRMED: %s", raise_alarm.alarm)
            self._record(raise_alarm)

    def _record(self, estop: Estop) -> None:
        if self.on_record is None:
            return
        with self._lock:
            copy = _copy(estop)
        try:
            self.on_record(copy)
        except Exception:  # persisting is best effort here; the caller's sink retries
            log.exception("could not hand the e-stop record on")


def _copy(estop: Estop) -> Estop:
    return replace(estop, participants={k: replace(v) for k, v in estop.participants.items()})


def _alarm_text(pending: list[ParticipantEstop], now: float) -> str:
    parts = []
    for p in pending:
        if p.refused is not None:
            parts.append(f"{p.participant} refused it ({p.refused})")
        else:
            parts.append(
                f"{p.participant} silent for {(now - p.first_sent_at) * 1000:.0f} ms"
                f" ({p.sends} sent)"
            )
    return "e-stop not acknowledged: " + "; ".join(parts)
