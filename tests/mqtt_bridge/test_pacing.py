import logging
import threading

import pytest

from mqtt_bridge.pacing import FixedRate


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_ticks_keep_their_rate_whatever_the_work_took() -> None:
    clock = FakeClock()
    rate = FixedRate(0.1, what="loop", clock=clock)
    clock.now += 0.03  # the tick's work
    assert rate.delay() == pytest.approx(0.07)
    clock.now += 0.07 + 0.05
    assert rate.delay() == pytest.approx(0.05)
    assert rate.overruns == 0


def test_an_overrun_is_counted_logged_once_and_the_schedule_starts_again(
    caplog: pytest.LogCaptureFixture,
) -> None:
    clock = FakeClock()
    rate = FixedRate(0.1, what="the loop", clock=clock)
    clock.now += 0.35
    with caplog.at_level(logging.WARNING):
        assert rate.delay() == 0.0
        clock.now += 0.3
        assert rate.delay() == 0.0
    assert rate.overruns == 2 and rate.worst_overrun_s == pytest.approx(0.25)
    # Throttled: one warning for the two overruns.
    assert [r.getMessage() for r in caplog.records] == [
        "the loop missed its 100 ms deadline by 250 ms"
    ]
    # Back on the rate, counted from the late tick.
    assert rate.delay() == pytest.approx(0.1)


def test_lateness_within_the_allowance_is_caught_up_on_the_grid() -> None:
    clock = FakeClock()
    rate = FixedRate(0.1, what="loop", overrun_s=0.5, clock=clock)
    clock.now += 0.25
    assert rate.delay() == 0.0
    assert rate.delay() == 0.0
    assert rate.delay() == pytest.approx(0.05)
    assert rate.overruns == 0


def test_wait_returns_when_stopped() -> None:
    stop = threading.Event()
    rate = FixedRate(60.0, what="loop")
    stop.set()
    assert rate.wait(stop) is True
    assert FixedRate(0.001, what="loop").wait() is False


def test_a_period_must_be_positive() -> None:
    with pytest.raises(ValueError):
        FixedRate(0.0, what="loop")
