"""backend/auth/passwords.py: one bounded executor for argon2, its refusal when full, policy."""

from __future__ import annotations

import asyncio
import os
import threading

import pytest

from backend.auth import passwords


def test_hashing_runs_on_its_own_thread_off_the_loop() -> None:
    seen: list[str] = []

    async def main() -> bool:
        loop_thread = threading.current_thread().name
        future = passwords._submit(lambda: seen.append(threading.current_thread().name) or "")
        await asyncio.wrap_future(future)
        assert seen[0] != loop_thread and seen[0].startswith("argon2")
        return await passwords.verify(passwords.hash_blocking("a-password"), "a-password")

    assert asyncio.run(main()) is True


def test_hashing_runs_below_the_loops_priority() -> None:
    """A login flood must take only the CPU the loop (and the e-stop on it) leaves."""
    tid = threading.get_native_id
    assert os.sched_getscheduler(tid()) != os.SCHED_IDLE
    assert passwords._submit(lambda: os.sched_getscheduler(tid())).result() == os.SCHED_IDLE


def test_a_full_queue_is_refused_with_429_not_queued_without_bound() -> None:
    for _ in range(passwords.MAX_PENDING):
        assert passwords._pending.acquire(blocking=False)
    try:
        with pytest.raises(passwords.HashingBusy) as refused:
            passwords.verify_blocking(None, "x")
        assert refused.value.status_code == 429
        assert refused.value.headers == {"Retry-After": "1"}
    finally:
        for _ in range(passwords.MAX_PENDING):
            passwords._pending.release()
    assert passwords.verify_blocking(None, "x") is False  # usable again; unknown never matches


def test_the_policy_names_its_rule() -> None:
    with pytest.raises(ValueError, match="at least 8"):
        passwords.check_policy("1234567")
    with pytest.raises(ValueError, match="at most 256"):
        passwords.check_policy("x" * 257)
    passwords.check_policy("12345678")
