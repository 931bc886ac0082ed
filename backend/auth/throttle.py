"""Login throttling: exponential back-off per account and per client address.

The ``free``-th failure in a row closes the key for ``base_s``, each further one for twice as
long as the last, up to ``max_s``; while closed, a login is answered 429 with Retry-After before any
password is checked.  Unknown account names are throttled exactly like known ones (anything
else tells an attacker which names exist).  A success clears the account's count, not the
address's: an attacker holding one valid account must not be able to reset the address's count
between guesses at others.  Counts are forgotten ``forget_after_s`` after the last failure.

In memory, per API process: there is one API process per field, and a restart gives an
attacker a few more guesses at most.  Bounded: beyond ``max_keys`` the stalest key goes.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

from backend.errors import DomainError


class TooManyAttempts(DomainError):
    status_code = 429

    def __init__(self, retry_after_s: float) -> None:
        wait = max(1, math.ceil(retry_after_s))
        super().__init__(f"too many failed logins: try again in {wait} s")
        self.headers = {"Retry-After": str(wait)}


@dataclass
class _Count:
    failures: int = 0
    last_failure: float = 0.0
    closed_until: float = 0.0


@dataclass(frozen=True)
class Policy:
    free: int
    """Failures after which the back-off starts."""
    base_s: float = 1.0
    max_s: float = 300.0


class _Keys:
    def __init__(self, policy: Policy, *, forget_after_s: float, max_keys: int) -> None:
        self.policy = policy
        self.forget_after_s = forget_after_s
        self.max_keys = max_keys
        self.counts: OrderedDict[str, _Count] = OrderedDict()

    def _live(self, key: str, now: float) -> _Count | None:
        count = self.counts.get(key)
        if count is not None and now - count.last_failure > self.forget_after_s:
            del self.counts[key]
            return None
        return count

    def wait_s(self, key: str, now: float) -> float:
        count = self._live(key, now)
        return 0.0 if count is None else max(0.0, count.closed_until - now)

    def failed(self, key: str, now: float) -> None:
        count = self._live(key, now) or _Count()
        count.failures += 1
        count.last_failure = now
        beyond = count.failures - self.policy.free
        if beyond >= 0:
            delay = min(self.policy.max_s, self.policy.base_s * 2.0**beyond)
            count.closed_until = now + delay
        self.counts[key] = count
        self.counts.move_to_end(key)
        while len(self.counts) > self.max_keys:
            self.counts.popitem(last=False)

    def clear(self, key: str) -> None:
        self.counts.pop(key, None)


class LoginThrottle:
    def __init__(
        self,
        *,
        account: Policy = Policy(free=5),
        address: Policy = Policy(free=20),
        forget_after_s: float = 900.0,
        max_keys: int = 10_000,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._accounts = _Keys(account, forget_after_s=forget_after_s, max_keys=max_keys)
        self._addresses = _Keys(address, forget_after_s=forget_after_s, max_keys=max_keys)
        self._clock = clock
        self._lock = threading.Lock()

    @staticmethod
    def _account_key(username: str) -> str:
        return username.casefold()

    def check(self, *, username: str, address: str | None) -> None:
        """Raise TooManyAttempts while the account or the address is closed."""
        now = self._clock()
        with self._lock:
            wait = self._accounts.wait_s(self._account_key(username), now)
            if address is not None:
                wait = max(wait, self._addresses.wait_s(address, now))
        if wait > 0:
            raise TooManyAttempts(wait)

    def failed(self, *, username: str, address: str | None) -> None:
        now = self._clock()
        with self._lock:
            self._accounts.failed(self._account_key(username), now)
            if address is not None:
                self._addresses.failed(address, now)

    def succeeded(self, *, username: str) -> None:
        with self._lock:
            self._accounts.clear(self._account_key(username))
