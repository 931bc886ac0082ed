"""Argon2 password hashes, computed off the event loop in a small executor of their own.

One argon2 hash takes ~0.1-0.25 s of CPU and 64 MiB.  On the request path it starved the event
loop (16 concurrent logins pushed the e-stop's reply to 3.2 s) and, in a worker thread, it held
a database connection and a thread of the pool every other route needs.  Here every hash and
verification runs on one dedicated thread with a bounded queue: logins wait their turn there,
and beyond ``MAX_PENDING`` they are told to come back (429) instead of piling up.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import secrets
import threading
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError, VerifyMismatchError

from backend.errors import DomainError

T = TypeVar("T")
MIN_LENGTH = 8
MAX_LENGTH = 256
# One thread: argon2 itself runs 4 lanes, and the machine the API shares with the worker and
# the bridge may have 2 cores; more hashing threads would only take CPU from the loop.
WORKERS = 1
MAX_PENDING = 32
# The hashing thread, and the lanes argon2 starts from it (Linux threads inherit their
# creator's scheduling), run only on CPU time nothing else wants: Linux's SCHED_IDLE policy, where
# any ordinary thread that wakes preempts them at once.  At equal priority, 16 concurrent logins
# pushed the e-stop's p99 to 44 ms; at nice 10 to 21 ms (each of the e-stop's five thread
# wake-ups on its way to a participant queued behind an argon2 lane); see docs/safety.md.
# Where SCHED_IDLE is not available, the lowest nice value is the next best thing.
HASHING_NICE = 19


def _lower_priority() -> None:
    # Lowering one's own priority needs no privilege.
    tid = threading.get_native_id()
    try:
        os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0))
    except (AttributeError, OSError):
        with contextlib.suppress(AttributeError, OSError):
            os.setpriority(os.PRIO_PROCESS, tid, HASHING_NICE)


_hasher = PasswordHasher()
_executor = ThreadPoolExecutor(
    max_workers=WORKERS, thread_name_prefix="argon2", initializer=_lower_priority
)
_pending = threading.BoundedSemaphore(MAX_PENDING)


class HashingBusy(DomainError):
    """Too many password checks queued at once (a login flood): try again shortly."""

    status_code = 429

    def __init__(self) -> None:
        super().__init__("too many logins at once: try again in a second")
        self.headers = {"Retry-After": "1"}


def check_policy(password: str) -> None:
    """Refuse a new password that is too short or too long (ValueError, a readable reason)."""
    if len(password) < MIN_LENGTH:
        raise ValueError(f"a password needs at least {MIN_LENGTH} characters")
    if len(password) > MAX_LENGTH:
        raise ValueError(f"a password has at most {MAX_LENGTH} characters")


def _verify(password_hash: str, password: str) -> bool:
    try:
        return _hasher.verify(password_hash, password)
    except (VerifyMismatchError, VerificationError, InvalidHashError):
        return False


# Verified against when the user does not exist, so an unknown name costs as long as a known one
# (otherwise the answer's timing tells which accounts exist).
DUMMY_HASH = _hasher.hash(secrets.token_urlsafe(16))


def _submit(fn: Callable[..., T], *args: str) -> Future[T]:
    if not _pending.acquire(blocking=False):
        raise HashingBusy()
    future = _executor.submit(fn, *args)
    future.add_done_callback(lambda _: _pending.release())
    return future


async def verify(password_hash: str | None, password: str) -> bool:
    """Whether ``password`` matches; against a dummy hash when ``password_hash`` is None."""
    # Awaited whatever the hash: the time it takes is the point.
    matches = bool(
        await asyncio.wrap_future(_submit(_verify, password_hash or DUMMY_HASH, password))
    )
    return password_hash is not None and matches


async def hash_password(password: str) -> str:
    return str(await asyncio.wrap_future(_submit(_hasher.hash, password)))


def verify_blocking(password_hash: str | None, password: str) -> bool:
    """:func:`verify` for synchronous callers (the CLI, the bootstrap, sync routes)."""
    ok = bool(_submit(_verify, password_hash or DUMMY_HASH, password).result())
    return password_hash is not None and ok


def hash_blocking(password: str) -> str:
    """:func:`hash_password` for synchronous callers."""
    return str(_submit(_hasher.hash, password).result())
