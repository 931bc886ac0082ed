"""A simulated test field: every participant of a scenario, speaking protocol v1 (docs/protocol.md).

``SimField`` holds the participants and their links and is advanced by whoever owns the clock:
``run()`` calls ``advance(time.time())`` at 100 Hz over MQTT (real time); ``sim.lockstep`` calls
it with a simulated clock over a ``MemoryBus``.  Same object, same code path.

Each participant speaks through ``mqtt_bridge.participant.ParticipantWire`` on its own link, as
every gateway does: states (the geometric centre) at ``rate_hz``, status on change and at 1 Hz,
an ack for every ControlMsg *and* every TrajectoryMsg.  ``participants`` may name only some of
the scenario's participants: the others are real, on the same field through gateways or their
own software (a *mixed field*).  A simulated participant then sees only the simulated ones
(its world has no state of the real ones).

Every status also carries the device health a real chassis reports (``Health``): a simulated
battery that drains with the distance driven (``BATTERY_PCT_PER_M``), the age of the newest
state (its "GNSS" solution) and the time since the participant last heard from the cloud.

Commands arrive on network threads and are queued; ``advance`` applies them on the caller's
thread before stepping physics, so the participants' state is only ever touched by one thread.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Collection, Mapping

from mqtt_bridge.pacing import FixedRate
from mqtt_bridge.participant import Health, ParticipantWire, Status
from mqtt_bridge.participant import offline_will as participant_will
from mqtt_bridge.protocol import ControlMsg, Message, StatusMsg, TrajectoryMsg
from mqtt_bridge.topics import Topic
from sim.chassis import ObjectTarget
from sim.errors import CommandRejected
from sim.participant import Participant
from sim.transport import ImpairedLink, Impairment, Link, LinkOutage, ThreadScheduler
from sim.vut import (
    ConflictInterval,
    DriverModel,
    SimulatedVut,
    TargetRoute,
    load_driver,
    vut_plant,
)
from sim.world import SharedZone, World
from solver import catalog
from solver.scenario import Scenario

log = logging.getLogger(__name__)

PHYSICS_HZ = 100.0
_MAX_CATCH_UP_S = 0.5
# A simulated traction battery: full at start, 0.005 % per metre (20 km on a charge), so a day
# of runs shows it going down without it ever stopping a development field.
BATTERY_PCT_PER_M = 0.005


def target_routes(scenario: Scenario) -> dict[str, TargetRoute]:
    """Each target's route and its conflict area with the VUT, as a VUT's driver sees them."""
    out: dict[str, TargetRoute] = {}
    for t in scenario.targets:
        area = scenario.conflict(t.id)
        out[t.id] = TargetRoute(
            route=scenario.path(t.id),
            conflict=ConflictInterval(
                own_s_in_m=area.a.s_in_m,
                own_s_out_m=area.a.s_out_m,
                target_s_in_m=area.b.s_in_m,
                target_s_out_m=area.b.s_out_m,
                own_s_point_m=area.a.s_point_m,
                target_s_point_m=area.b.s_point_m,
            ),
        )
    return out


def build_participants(
    scenario: Scenario,
    driver: DriverModel,
    only: Collection[str] | None = None,
    *,
    seed: int = 0,
) -> dict[str, Participant]:
    """The scenario's participants (those in ``only``, if given) at their start poses
    (``concrete({})``), ready.  ``seed``: the field's, for the VUT's driver (``run_seed``)."""
    concrete = scenario.concrete({})
    built: dict[str, Participant] = {}
    for spec in scenario.participants:
        if only is not None and spec.id not in only:
            continue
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
                targets=target_routes(scenario),
                seed=seed,
            )
        else:
            built[spec.id] = ObjectTarget(pid=spec.id, route=route, start_pose=pose)
    return built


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
        participants: Collection[str] | None = None,
        seed: int = 0,
    ) -> None:
        if rate_hz <= 0.0 or physics_hz < rate_hz:
            raise ValueError(f"need 0 < rate_hz ({rate_hz}) <= physics_hz ({physics_hz})")
        self.scenario = scenario
        self.field_id = field_id
        self.participants = build_participants(scenario, driver, participants, seed=seed)
        if not self.participants:
            raise ValueError("no participant of the scenario is simulated")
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
        self._wires = {pid: ParticipantWire(field_id, pid, links[pid]) for pid in self.participants}
        for wire in self._wires.values():
            wire.on_commands(self._receive)
        self.missed_deadlines = 0
        self.battery_pct = dict.fromkeys(self.participants, 100.0)
        self._state_sent_at: dict[str, float] = {}
        self._heard_at: dict[str, float] = {}
        """When each participant last applied a command or trajectory from the cloud (field s)."""

    @property
    def t_s(self) -> float:
        return self._t

    # -- inputs (any thread) ---------------------------------------------------------------
    def _receive(self, topic: Topic, message: Message, t_recv: float) -> None:
        if topic.participant in self._wires:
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
            for pid, p in self.participants.items():
                p.step(self._t, self.dt_s, self.world)
                drained = abs(p.state.speed_mps) * self.dt_s * BATTERY_PCT_PER_M
                self.battery_pct[pid] = max(self.battery_pct[pid] - drained, 0.0)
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
        self._heard_at[pid] = self._t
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
        self._wires[pid].ack(self._t, message.cmd_id, ok=ok, detail=detail)
        self._publish_status(pid)

    def _publish_state(self, pid: str) -> None:
        st = self.participants[pid].state
        self._state_sent_at[pid] = self._t
        self._wires[pid].state(
            self._t,
            x_m=st.x_m,
            y_m=st.y_m,
            yaw_rad=st.yaw_rad,
            speed_mps=st.speed_mps,
            accel_mps2=st.accel_mps2,
        )

    def _publish_status(self, pid: str, *, online: bool = True) -> None:
        status = self.participants[pid].status()
        if not online:
            status = Status(mode=status.mode, ready=False, detail="simulated field shut down")
        self._wires[pid].status(self._t, status, online=online, health=self.health(pid))

    def health(self, pid: str) -> Health:
        """What ``pid``'s status reports of its device now (an age is None before its first)."""
        sent, heard = self._state_sent_at.get(pid), self._heard_at.get(pid)
        return Health(
            battery_pct=round(self.battery_pct[pid], 2),
            gnss_age_s=None if sent is None else round(self._t - sent, 3),
            link_age_s=None if heard is None else round(self._t - heard, 3),
        )

    def close(self) -> None:
        """Say goodbye (retained ``online=false``) and close every link."""
        for pid in self.participants:
            self._publish_status(pid, online=False)
        for wire in self._wires.values():
            wire.link.close()


def offline_will(field_id: str, pid: str) -> tuple[str, StatusMsg]:
    return participant_will(field_id, pid, f"{pid}: the simulated field lost its connection")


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
    participants: Collection[str] | None = None,
) -> None:
    """Simulate the participants of ``scenario_key`` (those in ``participants``, if given: the
    others are real) over MQTT in real time until ``stop``.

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
    simulated = [
        p.id for p in scenario.participants if participants is None or p.id in participants
    ]
    try:
        for pid in simulated:
            username, password = (credentials or {}).get(pid, (None, None))
            raw[pid] = MqttLink(
                mqtt_url,
                client_id=f"sim-{field_id}-{pid}",
                will=offline_will(field_id, pid),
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
            participants=simulated,
            seed=seed,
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
