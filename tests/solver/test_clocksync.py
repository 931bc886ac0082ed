"""The per-link clock-offset estimate: skew seen through latency, steps of the sender's clock."""

from __future__ import annotations

import random
import threading

import pytest

from solver.clocksync import ClockBook, ClockOffset

T0 = 1_700_000_000.0


def feed(
    clock: ClockOffset,
    *,
    skew_s: float,
    start_s: float,
    duration_s: float,
    rng: random.Random,
    floor_s: float = 0.004,
    rate_hz: float = 20.0,
) -> None:
    """States at ``rate_hz`` from a sender whose clock is ``skew_s`` ahead; latency = floor +
    exponential jitter (mean 20 ms), as over a loaded cellular link."""
    n = round(duration_s * rate_hz)
    for k in range(n):
        t_true = start_s + k / rate_hz
        latency = floor_s + rng.expovariate(1 / 0.02)
        clock.observe(t_sent=t_true + skew_s, t_recv=t_true + latency)


@pytest.mark.parametrize("skew_s", [-3.0, 0.0, 3.0, 1e4])
def test_offset_cancels_the_skew_up_to_the_minimum_latency(skew_s: float) -> None:
    clock = ClockOffset()
    feed(clock, skew_s=skew_s, start_s=T0, duration_s=12.0, rng=random.Random(1))
    est = clock.estimate()
    assert est is not None
    # t_sent + offset is late by the smallest latency seen: at least the 4 ms floor, and with
    # 200 samples of 20 ms mean jitter the smallest is within a few ms of it.
    error = est.offset_s - (-skew_s)
    assert 0.004 <= error < 0.004 + 0.005, error
    assert est.uncertainty_s is not None and 0.0 <= est.uncertainty_s < 0.01
    assert 150 <= est.samples <= 210  # the window is 10 s of 20 Hz


def test_a_step_forward_of_the_sender_clock_is_taken_at_once() -> None:
    clock = ClockOffset()
    rng = random.Random(2)
    feed(clock, skew_s=0.0, start_s=T0, duration_s=10.0, rng=rng)
    feed(clock, skew_s=2.0, start_s=T0 + 10.0, duration_s=0.5, rng=rng)
    est = clock.estimate()
    assert est is not None
    assert est.offset_s == pytest.approx(-2.0, abs=0.03)


def test_a_step_back_looks_stale_until_the_window_forgets_it() -> None:
    """The sender's clock jumps 2 s back: for one window its states look 2 s older than they
    are (the safe side), never fresher; then the estimate follows."""
    clock = ClockOffset(window_s=10.0, buckets=5)
    rng = random.Random(3)
    feed(clock, skew_s=0.0, start_s=T0, duration_s=10.0, rng=rng)
    feed(clock, skew_s=-2.0, start_s=T0 + 10.0, duration_s=5.0, rng=rng)
    during = clock.estimate()
    assert during is not None
    assert during.offset_s == pytest.approx(0.0, abs=0.03)  # still the old clock
    assert during.uncertainty_s is not None and during.uncertainty_s > 1.9  # says so
    feed(clock, skew_s=-2.0, start_s=T0 + 15.0, duration_s=8.0, rng=rng)
    after = clock.estimate()
    assert after is not None
    assert after.offset_s == pytest.approx(2.0, abs=0.03)
    assert after.uncertainty_s is not None and after.uncertainty_s < 0.03


def test_no_estimate_before_the_first_message_and_no_spread_from_one_bucket() -> None:
    clock = ClockOffset()
    assert clock.estimate() is None
    clock.observe(t_sent=T0 + 3.0, t_recv=T0 + 0.01)
    est = clock.estimate()
    assert est is not None
    assert est.offset_s == pytest.approx(-2.99)
    assert est.uncertainty_s is None and est.samples == 1


def test_a_bad_window_is_refused() -> None:
    with pytest.raises(ValueError):
        ClockOffset(window_s=0.0)
    with pytest.raises(ValueError):
        ClockOffset(buckets=1)


def test_book_converts_both_ways_and_takes_an_unknown_clock_as_ours() -> None:
    book = ClockBook()
    assert book.to_local("vut", T0) == T0 and book.estimate("vut") is None
    book.observe("vut", T0 + 3.0, T0 + 0.002)
    assert book.to_local("vut", T0 + 5.0) == pytest.approx(T0 + 2.002)
    assert book.to_sender("vut", T0 + 2.002) == pytest.approx(T0 + 5.0)
    assert book.to_local("t1", T0) == T0


def test_book_is_safe_to_feed_from_threads() -> None:
    book = ClockBook()

    def sender(pid: str, skew_s: float) -> None:
        for k in range(2000):
            t = T0 + k * 0.01
            book.observe(pid, t + skew_s, t + 0.001)

    threads = [threading.Thread(target=sender, args=(f"p{i}", i - 2.0)) for i in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for i in range(4):
        assert book.offset_s(f"p{i}") == pytest.approx(-(i - 2.0) + 0.001, abs=1e-6)
