"""Logging that cannot flood: at most one line per key per interval, with a count of the rest."""

from __future__ import annotations

import logging
import threading
import time


class RateLimitedLog:
    def __init__(self, logger: logging.Logger, interval_s: float = 2.0):
        self.logger, self.interval_s = logger, interval_s
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}
        self._lock = threading.Lock()

    def _allow(self, key: str) -> int | None:
        now = time.monotonic()
        with self._lock:
            if now - self._last.get(key, -1e9) >= self.interval_s:
                self._last[key] = now
                return self._suppressed.pop(key, 0)
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return None

    def warning(self, key: str, message: str) -> None:
        n = self._allow(key)
        if n is not None:
            more = f" (+{n} similar)" if n else ""
            self.logger.warning("%s%s", message, more)

    def error(self, key: str, message: str) -> None:
        n = self._allow(key)
        if n is not None:
            more = f" (+{n} similar)" if n else ""
            self.logger.error("%s%s", message, more)

    def exception(self, key: str, exc: BaseException) -> None:
        n = self._allow(key)
        if n is not None:
            more = f" (+{n} similar)" if n else ""
            self.logger.error("%s: %s: %s%s", key, type(exc).__name__, exc, more, exc_info=exc)
