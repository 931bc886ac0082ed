"""A simulated test field: every participant of a scenario, speaking protocol v1 (docs/protocol.md).

``SimField`` holds the participants and their links and is advanced by whoever owns the clock:
``run()`` calls ``advance(time.time())`` at 100 Hz over MQTT (real time); ``sim.lockstep`` calls
it with a simulated clock over a ``MemoryBus``.  Same object, same code path.

Per participant ``pid``, on its own link (one MQTT connection each: a connection has one last
will, and a real field has one modem per vehicle):

- ``.../<pid>/state``: StateMsg at ``rate_hz`` (QoS 0), geometric centre, ``seq`` +1 per state;
- ``.../<pid>/status``: StatusMsg, retained, QoS 1, on every change and at 1 Hz; last will
  ``online=false``;
- ``.../<pid>/cmd`` (subscribed, QoS 1): ControlMsg and TrajectoryMsg;
- ``.../<pid>/ack``: AckMsg(cmd_id, ok, detail) for every ControlMsg *and* every TrajectoryMsg.

Commands arrive on network threads and are queued; ``advance`` applies them on the caller's
thread before stepping physics, so the participants' state is only ever touched by one thread.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from itertools import count

from mqtt_bridge.pacing import FixedRate
from mqtt_bridge.protocol import (
    AckMsg,
    ControlMsg,
    Message,
    StateMsg,
    StatusMsg,
    TrajectoryMsg,
)
from mqtt_bridge.topics import Topic, participant_topic
from sim.chassis import ObjectTarget
from sim.errors import CommandRejected
from sim.participant import Participant, StatusView
from sim.transport import ImpairedLink, Impairment, Link, LinkOutage, ThreadScheduler
from sim.vut import DriverModel, SimulatedVut, load_driver, vut_plant
from sim.world import SharedZone, World
from solver import catalog
from solver.scenario import Scenario

log = logging.getLogger(__name__)

PHYSICS_HZ = 100.0
STATUS_PERIOD_S = 1.0
_MAX_CATCH_UP_S = 0.5


def build_participants(scenario: Scenario, driver: DriverModel) -> dict[str, Participant]:
    """Every participant of the scenario at its start pose (``concrete({})``), ready."""
    concrete = scenario.concrete({})
    built: dict[str, Participant] = {}
    for spec in scenario.participants:
        pose = concrete.start_pose(spec.id)
        route = scenario.path(spec.id)
        if spec.role == "vut":
            built[spec.id] = SimulatedVut(
                pid=spec.id,
                params=vut_plant(
                    length_m=spec.size.length_m,
                    width_m=spec.size.width_m,
                    wheelbase_m=spec.wheelbase_m,
                ),
                route=route,
                start_pose=pose,
                map=scenario.map,
                driver=driver,
            )
        else:
            built[spec.id] = ObjectTarget(pid=spec.id, route=route, start_pose=pose)
    return built


class _Channel:
    """One participant's link and sequence counters (one counter per message type, so a gap
    in state ``seq`` means a lost state)."""

    def __init__(self, field_id: str, pid: str, link: Link) -> None:
        self.link = link
        self.topics = {c: participant_topic(field_id, pid, c) for c in ("state", "status", "ack")}
        self.seq = {"state": count(), "status": count(1), "ack": count()}
        self.last_status: StatusView | None = None
        self.last_status_t = -1e18


class SimField:
    """All participants of one scenario on one field; see the module docstring."""

    def __init__(
        self,
        *,
        scenario: Scenario,
        field_id: str,
        links: Mapping[str, Link],
        driver: DriverModel,
        t_start_s: float,
        rate_hz: float = 20.0,
        place_on_reset: bool = True,
        physics_hz: float = PHYSICS_HZ,
    ) -> None:
        if rate_hz <= 0.0 or physics_hz < rate_hz:
            raise ValueError(f"need 0 < rate_hz ({rate_hz}) <= physics_hz ({physics_hz})")
        self.scenario = scenario
        self.field_id = field_id
        self.participants = build_participants(scenario, driver)
        missing = set(self.participants) - set(links)
        if missing:
            raise ValueError(f"no link for participant(s) {', '.join(sorted(missing))}")
        vut = scenario.vut.id
        zones = tuple(
            SharedZone(vut, scenario.conflict(t.id).a, t.id, scenario.conflict(t.id).b)
            for t in scenario.targets
        )
        self.world = World(self.participants, zones)
        self.place_on_reset = place_on_reset
        self.rate_hz = rate_hz
        self.dt_s = 1.0 / physics_hz
        self._t = t_start_s
        self._next_state_t = t_start_s
        self._inbox: deque[tuple[str, Message]] = deque()
        self._channels = {pid: _Channel(field_id, pid, links[pid]) for pid in self.participants}
        for pid, ch in self._channels.items():
            ch.link.subscribe(participant_topic(field_id, pid, "cmd"), self._receive, qos=1)
        self.missed_deadlines = 0

    @property
    def t_s(self) -> float:
        return self._t

    # -- inputs (any thread) ---------------------------------------------------------------
    def _receive(self, topic: Topic, message: Message, t_recv: float) -> None:
        if topic.participant in self._channels:
            self._inbox.append((topic.participant, message))

    # -- the step (owner's thread) ---------------------------------------------------------
    def advance(self, now_s: float) -> None:
        """Apply queued commands, step physics up to ``now_s``, publish what is due."""
        if now_s - self._t > _MAX_CATCH_UP_S:
            # A stalled process must not replay seconds of physics in one burst.
            self.missed_deadlines += 1
            log.warning("field fell %.2f s behind; skipping ahead", now_s - self._t)
            self._t = now_s - self.dt_s
            self._next_state_t = self._t
        while self._inbox:
            pid, message = self._inbox.popleft()
            self._apply(pid, message)
        while self._t + self.dt_s <= now_s + 1e-9:
            for p in self.participants.values():
                p.step(self._t, self.dt_s, self.world)
            self._t += self.dt_s
            # States on a fixed grid of physics time: after a stall of the process they are
            # sent late, in a burst, but none is missing and each carries its own time.
            if self._t >= self._next_state_t - 1e-9:
                for pid in self.participants:
                    self._publish_state(pid)
                self._next_state_t = max(self._next_state_t + 1.0 / self.rate_hz, self._t)
        for pid in self.participants:
            self._publish_status(pid)

    def _apply(self, pid: str, message: Message) -> None:
        p = self.participants[pid]
        if isinstance(message, ControlMsg):
            handle: Callable[[], str | None] = lambda: p.on_control(  # noqa: E731
                message, self._t, place_default=self.place_on_reset
            )
        elif isinstance(message, TrajectoryMsg):
            handle = lambda: p.on_trajectory(message, self._t)  # noqa: E731
        else:
            return  # decode_for_topic only lets commands onto cmd topics
        try:
            ok, detail = True, handle()
        except CommandRejected as exc:
            ok, detail = False, str(exc)
        if not ok:
            log.info("%s rejected %s %s: %s", pid, message.type, message.cmd_id, detail)
        ch = self._channels[pid]
        ch.link.publish(
            ch.topics["ack"],
            AckMsg(
                participant=pid,
                seq=next(ch.seq["ack"]),
                t=self._t,
                cmd_id=message.cmd_id,
                ok=ok,
                detail=detail,
            ),
            qos=1,
        )
        self._publish_status(pid)

    def _publish_state(self, pid: str) -> None:
        st = self.participants[pid].state
        ch = self._channels[pid]
        ch.link.publish(
            ch.topics["state"],
            StateMsg(
                participant=pid,
                seq=next(ch.seq["state"]),
                t=self._t,
                x_m=st.x_m,
                y_m=st.y_m,
                yaw_rad=st.yaw_rad,
                speed_mps=st.speed_mps,
                accel_mps2=st.accel_mps2,
                fix="rtk_fixed",
            ),
            # QoS 1: the broker acknowledges each state, keeps it for the bridge's persistent
            # session, and paho sends again what was not acknowledged when a link drops.
            qos=1,
        )

    def _publish_status(self, pid: str, *, online: bool = True) -> None:
        view = self.participants[pid].status()
        ch = self._channels[pid]
        due = self._t - ch.last_status_t >= STATUS_PERIOD_S - 1e-9
        if online and view == ch.last_status and not due:
            return
        ch.last_status, ch.last_status_t = view, self._t
        ch.link.publish(
            ch.topics["status"],
            StatusMsg(
                participant=pid,
                seq=next(ch.seq["status"]),
                t=self._t,
                online=online,
                mode=view.mode if online else None,
                ready=view.ready and online,
                watchdog=view.watchdog,  # type: ignore[arg-type]
                detail=view.detail if online else "simulated field shut down",
            ),
            qos=1,
            retain=True,
        )

    def close(self) -> None:
        """Say goodbye (retained ``online=false``) and close every link."""
        for pid in self.participants:
            self._publish_status(pid, online=False)
        for ch in self._channels.values():
            ch.link.close()


def offline_will(field_id: str, pid: str) -> tuple[str, StatusMsg]:
    return (
        participant_topic(field_id, pid, "status"),
        StatusMsg(
            participant=pid,
            seq=0,
            t=time.time(),
            online=False,
            detail=f"{pid}: the simulated field lost its connection",
        ),
    )


def run(
    *,
    mqtt_url: str,
    field_id: str,
    scenario_key: str,
    vut: str,
    stop: threading.Event,
    rate_hz: float = 20.0,
    place_on_reset: bool = True,
    impairment: Impairment | None = None,
    seed: int = 0,
    credentials: Mapping[str, tuple[str | None, str | None]] | None = None,
    outages: Mapping[str, LinkOutage] | None = None,
) -> None:
    """Simulate every participant of ``scenario_key`` over MQTT in real time until ``stop``.

    ``credentials``: each participant's MQTT (username, password), as a real chassis or VBOX
    has its own account on an authenticated broker.

    ``vut``: the VUT's driver model, ``cautious | nominal | assertive | PATH.py:Class |
    module:Class``.  ``impairment``: latency and loss on every participant's link, skewed
    clocks.  ``outages``: per participant, a switch that cuts its link (on the wall clock).
    Raises LinkError if the broker cannot be reached, DriverModelError for a bad ``vut``.
    """
    from mqtt_bridge.client import MqttLink

    scenario = catalog.get(scenario_key)
    scenario.concrete({})  # computes the conflict areas (~1 s) before the clock starts
    driver = load_driver(vut)
    raw: dict[str, MqttLink] = {}
    impaired = impairment is not None and impairment.active
    scheduler = ThreadScheduler() if impaired or outages else None
    try:
        for spec in scenario.participants:
            username, password = (credentials or {}).get(spec.id, (None, None))
            raw[spec.id] = MqttLink(
                mqtt_url,
                client_id=f"sim-{field_id}-{spec.id}",
                will=offline_will(field_id, spec.id),
                username=username,
                password=password,
            ).connect()
        links: dict[str, Link] = dict(raw)
        for i, (pid, link) in enumerate(raw.items()):
            outage = (outages or {}).get(pid)
            if scheduler is not None and (impaired or outage is not None):
                links[pid] = ImpairedLink(
                    link,
                    impairment or Impairment(),
                    scheduler,
                    seed=seed + i,
                    participant=pid,
                    outage=outage,
                )
        field = SimField(
            scenario=scenario,
            field_id=field_id,
            links=links,
            driver=driver,
            t_start_s=time.time(),
            rate_hz=rate_hz,
            place_on_reset=place_on_reset,
        )
        log.info("simulated field %s up: %s", field_id, ", ".join(field.participants))
        _real_time_loop(field, stop)
        field.close()
        time.sleep(0.2)  # let the offline statuses leave before the sockets close
    finally:
        if scheduler is not None:
            scheduler.close()
        for link in raw.values():
            link.close()


def _real_time_loop(field: SimField, stop: threading.Event) -> None:
    # A few physics steps late is caught up on the grid; more is worth a warning.
    rate = FixedRate(field.dt_s, what="simulated field", overrun_s=5 * field.dt_s, logger=log)
    while not stop.is_set():
        field.advance(time.time())
        rate.wait(stop)
