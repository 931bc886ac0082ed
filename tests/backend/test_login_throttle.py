"""backend/auth/throttle.py on a fake clock: the back-off, its cap, forgetting, and who clears."""

from __future__ import annotations

import pytest

from backend.auth.throttle import LoginThrottle, Policy, TooManyAttempts


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def _wait(throttle: LoginThrottle, username: str, address: str | None = "10.0.0.1") -> float:
    try:
        throttle.check(username=username, address=address)
    except TooManyAttempts as exc:
        assert exc.headers is not None
        return float(exc.headers["Retry-After"])
    return 0.0


def test_the_back_off_doubles_after_five_failures_up_to_its_cap() -> None:
    clock = Clock()
    throttle = LoginThrottle(account=Policy(free=5, base_s=1.0, max_s=8.0), clock=clock)
    waits = []
    for _ in range(9):
        assert _wait(throttle, "admin") == 0.0
        throttle.failed(username="admin", address="10.0.0.1")
        waits.append(_wait(throttle, "admin"))
        clock.now += waits[-1]
    assert waits == [0, 0, 0, 0, 1, 2, 4, 8, 8]


def test_names_are_throttled_alike_and_case_blind() -> None:
    throttle = LoginThrottle(account=Policy(free=2), clock=Clock())
    for _ in range(2):
        throttle.failed(username="Nobody", address=None)
    assert _wait(throttle, "nobody", None) == 1.0


def test_a_success_clears_the_account_but_not_the_address() -> None:
    throttle = LoginThrottle(account=Policy(free=2), address=Policy(free=3), clock=Clock())
    throttle.failed(username="ivy", address="10.0.0.1")
    throttle.failed(username="ivy", address="10.0.0.1")
    assert _wait(throttle, "ivy") > 0
    throttle.succeeded(username="ivy")
    assert _wait(throttle, "ivy", None) == 0.0
    throttle.failed(username="otto", address="10.0.0.1")  # third from this address
    assert _wait(throttle, "someone-else") > 0
    assert _wait(throttle, "someone-else", "10.0.0.2") == 0.0


def test_failures_are_forgotten_and_memory_is_bounded() -> None:
    clock = Clock()
    throttle = LoginThrottle(account=Policy(free=2), forget_after_s=60, max_keys=3, clock=clock)
    throttle.failed(username="a", address=None)
    clock.now += 61
    throttle.failed(username="a", address=None)
    assert _wait(throttle, "a", None) == 0.0  # the first failure was forgotten
    for name in ("b", "c", "d", "e"):
        throttle.failed(username=name, address=None)
    assert len(throttle._accounts.counts) == 3


def test_retry_after_is_whole_seconds_at_least_one() -> None:
    assert TooManyAttempts(0.2).headers == {"Retry-After": "1"}
    assert TooManyAttempts(2.1).headers == {"Retry-After": "3"}
    with pytest.raises(TooManyAttempts, match="try again in 3 s"):
        raise TooManyAttempts(2.1)
