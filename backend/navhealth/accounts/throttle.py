"""Sign-in back-off per user name and per client address (in the API process's memory).

After ``max_failures`` failed sign-ins within ``window_s`` a key is locked for ``base_s``,
doubling with each further failure up to ``max_s``. A locked key is refused before any
password is checked, so a flood costs no argon2 work. A success clears the user's key (not
the address's: one good password must not reset an address that is guessing others).
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass


@dataclass
class _State:
    failures: int = 0
    last_failure: float = 0.0
    locked_until: float = 0.0
    pending: int = 0  # attempts being checked right now


class LoginThrottle:
    """Counts failed sign-ins per key and says how long a key must wait.

    Parameters
    ----------
    max_failures : int
        Failures allowed within ``window_s`` before the key is locked.
    base_s, max_s : float
        First lockout and the longest one [s].
    window_s : float
        Failures older than this are forgotten [s].
    max_keys : int
        Most keys remembered (the least recently failed are dropped first).
    clock : callable
        Monotonic clock [s] (tests pass their own).
    """

    def __init__(
        self,
        max_failures: int = 5,
        base_s: float = 1.0,
        max_s: float = 900.0,
        window_s: float = 900.0,
        max_keys: int = 100_000,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.max_failures, self.base_s, self.max_s = max_failures, base_s, max_s
        self.window_s, self.max_keys, self.clock = window_s, max_keys, clock
        self._keys: OrderedDict[str, _State] = OrderedDict()
        self._lock = threading.Lock()

    def retry_after(self, key: str) -> float:
        """Seconds ``key`` must still wait (0 when it may try now)."""
        with self._lock:
            st = self._keys.get(key)
            return max(0.0, st.locked_until - self.clock()) if st else 0.0

    def acquire(self, key: str) -> float:
        """Reserve one attempt for ``key``: 0 when it may proceed, else seconds to wait.

        Attempts in progress count against the limit, so a burst of parallel sign-ins cannot
        all pass the check before the first failure is recorded. Pair with :meth:`release`.
        """
        now = self.clock()
        with self._lock:
            st = self._keys.get(key)
            if st is None:
                st = self._keys[key] = _State()
            if st.locked_until > now:
                return st.locked_until - now
            recent = st.failures if now - st.last_failure <= self.window_s else 0
            if recent + st.pending >= self.max_failures:
                return self.base_s
            st.pending += 1
            return 0.0

    def release(self, key: str, *, ok: bool | None) -> None:
        """End an attempt reserved by :meth:`acquire`.

        ``ok`` True: a right password (clears the key), False: a failure, None: neither
        (the attempt was not made, or its success must not clear this key).
        """
        with self._lock:
            st = self._keys.get(key)
            if st is not None and st.pending:
                st.pending -= 1
            if st is not None and st == _State():  # nothing to remember: keep memory bounded
                del self._keys[key]
        if ok is True:
            self.succeeded(key)
        elif ok is False:
            self.failed(key)

    def failed(self, key: str) -> None:
        """Record a failed sign-in for ``key`` (locking it once over the limit)."""
        now = self.clock()
        with self._lock:
            st = self._keys.pop(key, None) or _State()  # re-inserted last: most recent
            if now - st.last_failure > self.window_s:
                st.failures = 0
            st.failures += 1
            st.last_failure = now
            over = st.failures - self.max_failures
            if over >= 0:
                st.locked_until = now + min(self.max_s, self.base_s * 2.0**over)
            self._keys[key] = st
            while len(self._keys) > self.max_keys:
                self._keys.popitem(last=False)

    def succeeded(self, key: str) -> None:
        with self._lock:
            st = self._keys.get(key)
            if st is not None:
                st.failures, st.locked_until = 0, 0.0
                if not st.pending:
                    del self._keys[key]
