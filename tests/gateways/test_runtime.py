"""gateways/runtime.py: a replay to a file writes the protocol-v1 states it would publish; on a
link it publishes them, says how the fix is, and answers commands without pretending to act."""

from __future__ import annotations

import dataclasses
import io

import pytest

from gateways.fix import GnssFix, Rejected
from gateways.runtime import Gateway
from gateways.vbo import read_vbo
from mqtt_bridge.protocol import AckMsg, ControlMsg, Message, StateMsg, StatusMsg, decode
from mqtt_bridge.topics import Topic, participant_topic
from sim.transport import ManualScheduler, MemoryBus
from tests.gateways.trajectories import SITE, left_turn, vbo_text

FIELD = "track1"


def _fixes(duration_s: float = 2.0) -> list[GnssFix]:
    items = read_vbo(vbo_text(left_turn(duration_s=duration_s)).splitlines(), name="vut.vbo")
    return [f for f in items if isinstance(f, GnssFix)]


def test_a_replay_to_a_file_writes_the_states_it_would_publish() -> None:
    out = io.StringIO()
    gateway = Gateway(field_id=FIELD, participant="vut", site=SITE, out=out)
    fixes = _fixes()
    for fix in fixes:
        gateway.feed(fix)
    gateway.feed(Rejected("vut.vbo:99", "truncated: 3 fields"))
    lines = out.getvalue().splitlines()
    assert len(lines) == gateway.published == len(fixes) // 5
    states = [decode(line.encode()) for line in lines]
    assert all(isinstance(s, StateMsg) and s.participant == "vut" for s in states)
    assert [s.seq for s in states] == list(range(len(states)))
    assert states[0].t == pytest.approx(fixes[0].t)  # GNSS time, not the wall clock
    assert gateway.rejected == {"truncated": 1}


class Field:
    """The cloud's side of a memory bus: what the gateway publishes, and commands to send."""

    def __init__(self) -> None:
        self.scheduler = ManualScheduler(0.0)
        self.bus = MemoryBus(self.scheduler)
        self.cloud = self.bus.link("cloud")
        self.seen: list[Message] = []
        for channel in ("state", "status", "ack"):
            self.cloud.subscribe(participant_topic(FIELD, "vut", channel), self._seen)

    def _seen(self, topic: Topic, message: Message, t: float) -> None:
        self.seen.append(message)

    def send(self, action: str) -> AckMsg:
        command = ControlMsg(
            participant="vut",
            seq=0,
            t=1.0,
            cmd_id=f"c{len(self.seen)}-{action}",
            action=action,  # type: ignore[arg-type]
        )
        self.cloud.publish(participant_topic(FIELD, "vut", "cmd"), command, qos=1)
        self.scheduler.advance(self.scheduler.now())
        acks = [m for m in self.seen if isinstance(m, AckMsg) and m.cmd_id == command.cmd_id]
        assert len(acks) == 1
        return acks[0]

    def status(self) -> StatusMsg:
        return [m for m in self.seen if isinstance(m, StatusMsg)][-1]


def test_on_the_field_it_says_its_fix_and_answers_commands_honestly() -> None:
    field = Field()
    gateway = Gateway(field_id=FIELD, participant="vut", site=SITE, link=field.bus.link("gw-vut"))
    fixes = _fixes()
    # At rest at the start pose first (the log's first position), then driving off.
    rest = [dataclasses.replace(fixes[0], t=f.t) for f in fixes[:40]]
    fixes = rest + [dataclasses.replace(f, t=f.t + 0.4) for f in fixes]
    float_fix = [dataclasses.replace(f, quality="rtk_float") for f in rest[:10]]
    gps = [dataclasses.replace(f, quality="gps") for f in rest[10:20]]
    for fix in float_fix + gps:
        gateway.feed(fix)
    field.scheduler.advance(0.0)
    assert field.status().detail == "positioning fix is gps" and not field.status().ready
    # At rest: a reset is acknowledged.
    reset = field.send("reset")
    assert reset.ok and "start pose" in (reset.detail or "")
    assert field.status().mode == "ready" and not field.status().ready  # not on RTK
    for fix in fixes[20:40]:
        gateway.feed(fix)
    field.scheduler.advance(0.0)
    assert field.status().ready and field.status().detail is None
    start = field.send("start")
    assert start.ok and field.status().mode == "running"
    for fix in fixes[40:]:
        gateway.feed(fix)
    # Nothing here can brake the VUT: the e-stop is refused with who must act.
    estop = field.send("estop")
    assert not estop.ok and "safety driver must stop it now" in (estop.detail or "")
    assert field.status().mode == "estopped"
    assert not field.send("reset").ok  # still moving
    states = [m for m in field.seen if isinstance(m, StateMsg)]
    assert len(states) == gateway.published and states[-1].fix == "rtk_fixed"


def test_status_carries_the_gnss_and_link_age_and_dead_reckoning_goes_on_the_wire() -> None:
    field = Field()
    now = [0.0]
    gateway = Gateway(
        field_id=FIELD,
        participant="vut",
        site=SITE,
        link=field.bus.link("gw-vut"),
        clock=lambda: now[0],
    )
    fix = _fixes()[0]
    now[0] = fix.t + 0.3  # the solution arrives 0.3 s after its GNSS time
    gateway.feed(fix)
    field.scheduler.advance(0.0)
    first = field.status()
    assert first.gnss_age_s == pytest.approx(0.3) and first.link_age_s == 0.0
    assert first.battery_pct is None  # a GNSS receiver has none to report
    now[0] += 1.5  # the device falls silent
    gateway.publish_status()
    field.scheduler.advance(0.0)
    silent = field.status()
    assert silent.gnss_age_s == pytest.approx(1.8) and silent.link_age_s == pytest.approx(1.5)
    for k in range(1, 5):  # the estimator publishes at 20 Hz: a few solutions, 0.1 s apart
        coasting = dataclasses.replace(fix, t=fix.t + 0.1 * k, quality="dead_reckoning")
        now[0] = coasting.t + 0.01
        gateway.feed(coasting)
    field.scheduler.advance(0.0)
    states = [m for m in field.seen if isinstance(m, StateMsg)]
    assert states and states[-1].fix == "dead_reckoning"
    assert "dead_reckoning" in (field.status().detail or "") and not field.status().ready
