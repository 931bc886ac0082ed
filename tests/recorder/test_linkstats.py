import numpy as np
import pytest

from recorder.linkstats import ACK_TIMEOUT_S, LagHistogram, LinkStats, quantile


def test_gaps_duplicates_and_restarts() -> None:
    stats = LinkStats()
    for seq in [0, 1, 2, 5, 5, 6, 0, 1]:
        stats.on_state("t1", seq, 100.0 + seq * 0.05, 100.01 + seq * 0.05)
    (link,) = stats.snapshot(now=100.5)
    assert link["lost"] == 2 and link["duplicates"] == 1 and link["restarts"] == 1
    assert link["states"] == 7 and link["last_seq"] == 1
    assert link["latency_ms_p50"] == pytest.approx(10.0)


def test_rate_over_the_window() -> None:
    stats = LinkStats()
    for k in range(100):
        stats.on_state("vut", k, 10 + k * 0.05, 10 + k * 0.05)
    (link,) = stats.snapshot(now=10 + 99 * 0.05)
    assert link["rate_hz"] == pytest.approx(20.0, abs=0.6)
    (stale,) = stats.snapshot(now=30.0)
    assert stale["rate_hz"] == 0.0 and stale["age_s"] == pytest.approx(30 - 14.95)


def test_round_trip_and_unacknowledged_controls() -> None:
    stats = LinkStats()
    stats.on_control("t1", "c1", t_sent=50.0, received=50.002)
    stats.on_ack("t1", "c1", ok=True, received=50.030)
    stats.on_control("t1", "c2", t_sent=51.0, received=51.0)
    stats.on_ack("t1", "unknown", ok=False, received=51.1)
    (link,) = stats.snapshot(now=51.0 + ACK_TIMEOUT_S + 1)
    assert link["rtt_ms_last"] == pytest.approx(30.0)
    assert link["commands"] == 2 and link["acks"] == 1 and link["nacks"] == 1
    assert link["unacked"] == 1


def test_lag_histogram_quantiles_are_upper_bin_edges() -> None:
    hist = LagHistogram(resolution_ms=1.0, max_ms=1000.0)
    assert hist.summary()["p50"] is None
    hist.add(np.arange(1, 101) / 1000.0)  # 1 ms ... 100 ms
    hist.add([5.0])  # above the range: counted at the top
    assert hist.count == 101
    assert hist.quantile_ms(0.5) == pytest.approx(52.0)
    assert hist.quantile_ms(1.0) == pytest.approx(1001.0)
    assert hist.summary()["max"] == pytest.approx(5000.0)


def test_quantile_nearest_rank() -> None:
    assert quantile([], 0.5) is None
    assert quantile([3.0, 1.0, 2.0], 0.5) == 2.0
    assert quantile(list(range(1, 101)), 0.99) == 99
