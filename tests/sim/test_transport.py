"""The in-memory bus and link impairments (latency, jitter, loss), on a simulated clock."""

from __future__ import annotations

import numpy as np
import pytest

from mqtt_bridge.protocol import StatusMsg
from sim.transport import ImpairedLink, Impairment, ManualScheduler, MemoryBus, topic_matches

T0 = 1_700_000_000.0


def status(seq: int, t: float) -> StatusMsg:
    return StatusMsg(participant="t1", seq=seq, t=t, online=True, mode="ready", ready=True)


def test_topic_filters():
    assert topic_matches("tm/v1/f/+/state", "tm/v1/f/t1/state")
    assert topic_matches("tm/v1/f/#", "tm/v1/f/t1/ack")
    assert not topic_matches("tm/v1/f/+/state", "tm/v1/f/t1/status")
    assert not topic_matches("tm/v1/f/+", "tm/v1/f/t1/state")


def test_bus_delivers_on_the_next_advance_and_replays_retained():
    sched = ManualScheduler(T0)
    bus = MemoryBus(sched)
    a, b = bus.link("a"), bus.link("b")
    got = []
    b.subscribe("tm/v1/f/+/status", lambda t, m, tr: got.append((m.seq, tr)))
    a.publish("tm/v1/f/t1/status", status(1, T0), retain=True)
    assert got == []
    sched.advance(T0 + 0.01)
    assert got == [(1, T0)]  # received at its due time, i.e. at once
    late = []
    bus.link("c").subscribe("tm/v1/f/#", lambda t, m, tr: late.append(m.seq))
    sched.advance(T0 + 0.02)
    assert late == [1]


def test_injected_latency_loss_and_order():
    sched = ManualScheduler(T0)
    bus = MemoryBus(sched)
    imp = Impairment(mean_latency_s=0.05, jitter_s=0.02, loss=0.1)
    sender = ImpairedLink(bus.link("s"), imp, sched, seed=3)
    got = []
    bus.link("r").subscribe("tm/v1/f/+/status", lambda t, m, tr: got.append((m.seq, tr - m.t)))
    t = T0
    for k in range(2000):
        t += 0.01
        sched.advance(t)
        sender.publish("tm/v1/f/t1/status", status(k, t), qos=0)
    sched.advance(t + 1.0)
    seqs = [s for s, _ in got]
    assert seqs == sorted(seqs), "in order, as over one TCP connection"
    assert len(got) / 2000 == pytest.approx(0.9, abs=0.03)
    latency = np.array([lat for _, lat in got])
    # Order-keeping adds to the Gamma mean: at 100 Hz a late message often holds up the next.
    assert 0.05 <= latency.mean() <= 0.05 + 0.02
    assert latency.min() > 0.0


def test_qos1_is_never_lost_but_retransmitted_late():
    sched = ManualScheduler(T0)
    bus = MemoryBus(sched)
    sender = ImpairedLink(bus.link("s"), Impairment(loss=0.5, retransmit_s=0.2), sched, seed=1)
    got = []
    bus.link("r").subscribe("tm/v1/f/+/status", lambda t, m, tr: got.append(tr - m.t))
    for k in range(200):
        sender.publish("tm/v1/f/t1/status", status(k, T0), qos=1)
    sched.advance(T0 + 1.0)
    assert len(got) == 200
    assert max(got) == pytest.approx(0.2)


def test_bad_impairments_are_refused():
    with pytest.raises(ValueError):
        Impairment(loss=1.0)
    with pytest.raises(ValueError):
        Impairment(jitter_s=0.1)


def test_a_skewed_clock_stamps_what_it_sends_and_reads_what_it_receives() -> None:
    from mqtt_bridge.protocol import TrajectoryMsg, TrajectoryPoint

    sched = ManualScheduler(T0)
    bus = MemoryBus(sched)
    imp = Impairment(clock_offsets_s={"t1": 3.0})
    t1 = ImpairedLink(bus.link("t1"), imp, sched, participant="t1")
    cloud = bus.link("cloud")
    heard, got = [], []
    cloud.subscribe("tm/v1/f/+/status", lambda t, m, tr: heard.append((m.t, tr)))
    t1.subscribe("tm/v1/f/t1/cmd", lambda t, m, tr: got.append(m))
    t1.publish("tm/v1/f/t1/status", status(1, T0), qos=1)
    point = TrajectoryPoint(x_m=0.0, y_m=0.0, yaw_rad=0.0, speed_mps=1.0, accel_mps2=0.0)
    cloud.publish(
        "tm/v1/f/t1/cmd",
        TrajectoryMsg(
            participant="t1", seq=0, t=T0 + 3.0, cmd_id="c", t0=T0 + 3.1, dt_s=0.1, points=[point]
        ),
    )
    sched.advance(T0 + 0.01)
    # On the wire the participant's clock; arrival is not delayed by a skew alone.
    assert heard == [(T0 + 3.0, T0)]
    # What it receives is read on its clock: on the true time, 3 s earlier.
    assert len(got) == 1 and got[0].t == T0 and got[0].t0 == pytest.approx(T0 + 0.1)


def test_an_outage_holds_both_directions_and_loses_nothing() -> None:
    from mqtt_bridge.protocol import ControlMsg
    from sim.transport import LinkOutage

    sched = ManualScheduler(T0)
    bus = MemoryBus(sched)
    outage = LinkOutage()
    t1 = ImpairedLink(bus.link("t1"), Impairment(), sched, outage=outage)
    cloud = bus.link("cloud")
    up, down = [], []
    cloud.subscribe("tm/v1/f/+/status", lambda t, m, tr: up.append((m.seq, tr)))
    t1.subscribe("tm/v1/f/t1/cmd", lambda t, m, tr: down.append(tr))
    outage.cut(T0 + 1.0, 2.0)
    t = T0
    for k in range(400):  # 4 s at 100 Hz, QoS 0 like a state
        t = T0 + k * 0.01
        sched.advance(t)
        assert outage.down(t) == (T0 + 1.0 <= t < T0 + 3.0)
        t1.publish("tm/v1/f/t1/status", status(k, t), qos=0)
        if k == 150:
            stop = ControlMsg(participant="t1", seq=0, t=t, cmd_id="s", action="stop")
            cloud.publish("tm/v1/f/t1/cmd", stop, qos=1)
    sched.advance(t + 0.1)
    assert [s for s, _ in up] == list(range(400)), "in order, none lost"
    arrivals = dict(up)
    assert arrivals[99] < T0 + 1.0 + 1e-9
    assert all(arrivals[k] == pytest.approx(T0 + 3.0) for k in range(100, 300)), "one burst"
    assert arrivals[300] == pytest.approx(T0 + 3.0)
    with pytest.raises(ValueError):
        outage.cut(T0, 0.0)
    assert down == [pytest.approx(T0 + 3.0)], "a command sent meanwhile arrives when it is back"


def test_clock_offsets_from_the_command_line() -> None:
    from sim.transport import parse_clock_offsets

    assert parse_clock_offsets(["vut=2.5", "t1=-0.3"], ["vut", "t1"]) == {"vut": 2.5, "t1": -0.3}
    assert parse_clock_offsets([], ["vut"]) == {}
    for spec, message in [
        ("vut", "expected PARTICIPANT=SECONDS"),
        ("t9=1", "no participant 't9'; choose one of: vut, t1"),
        ("vut=soon", "'soon' is not a finite number"),
        ("vut=inf", "'inf' is not a finite number"),
    ]:
        with pytest.raises(ValueError, match=message):
            parse_clock_offsets([spec], ["vut", "t1"])
