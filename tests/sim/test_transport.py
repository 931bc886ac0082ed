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
