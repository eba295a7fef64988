"""One clock for the whole system.

Wall time by default. When the simulator runs scaled (slower than real time on a loaded machine),
the launcher gives every process the same epoch and scale (``SA_CLOCK_EPOCH_NS``,
``SA_CLOCK_SCALE``): system time = epoch + scale * (wall time since epoch), so every process reads
the same time without exchanging messages.

Across machines (a deployment file, runtime/deployment.py) the system time is the router host's:
each process estimates its clock's offset to it (runtime/timesync.py) and sets ``correction_ns``,
which ``now_ns`` adds. ``SA_CLOCK_TEST_OFFSET_MS`` shifts this host's clock by a constant, for tests
only (two network namespaces share one kernel clock; the test puts one host 250 ms ahead).
"""

from __future__ import annotations

import math
import time

from shared_attention.interfaces import knobs

TEST_OFFSET_ENV = "SA_CLOCK_TEST_OFFSET_MS"


def clock_test_offset_ns(env: dict[str, str] | None = None) -> int:
    """This host's test-only clock offset (``SA_CLOCK_TEST_OFFSET_MS``), ns; 0 when unset."""
    text = knobs.value(TEST_OFFSET_ENV, env) or "0"
    try:
        ms = float(text)
    except ValueError:
        raise ValueError(f"{TEST_OFFSET_ENV} must be a number of milliseconds, got {text!r}") from None
    if not math.isfinite(ms) or abs(ms) > 86_400_000:
        raise ValueError(f"{TEST_OFFSET_ENV} must be finite and within a day, got {text!r}")
    return int(ms * 1e6)


class Clock:
    """``now_ns()``: this host's clock (plus the test offset), scaled, plus the correction to the
    router host's time base."""

    __slots__ = ("epoch_ns", "scale", "skew_ns", "correction_ns", "_adjust_ns")

    def __init__(self, epoch_ns: int, scale: float = 1.0, skew_ns: int = 0):
        self.epoch_ns, self.scale, self.skew_ns = int(epoch_ns), float(scale), int(skew_ns)
        self.correction_ns = 0
        self._adjust_ns = self.skew_ns

    @classmethod
    def from_env(cls) -> Clock:
        epoch = int(knobs.value("SA_CLOCK_EPOCH_NS") or 0)
        scale = float(knobs.value("SA_CLOCK_SCALE") or 1)
        if scale <= 0:
            raise ValueError(f"SA_CLOCK_SCALE must be positive, got {scale}")
        return cls(epoch or time.time_ns(), scale, clock_test_offset_ns())

    def __repr__(self) -> str:
        return f"Clock(epoch_ns={self.epoch_ns}, scale={self.scale!r}, skew_ns={self.skew_ns})"

    def env(self) -> dict[str, str]:
        return {"SA_CLOCK_EPOCH_NS": str(self.epoch_ns), "SA_CLOCK_SCALE": repr(self.scale)}

    def set_correction(self, correction_ns: int) -> None:
        """Add ``correction_ns`` to every reading from now on (the offset to the router host)."""
        self.correction_ns = int(correction_ns)
        self._adjust_ns = self.skew_ns + self.correction_ns

    def raw_ns(self) -> int:
        """This host's own clock (with the test offset), uncorrected: the time exchange's t1, t4."""
        return time.time_ns() + self.skew_ns

    def now_ns(self) -> int:
        if self.scale == 1.0:
            return time.time_ns() + self._adjust_ns
        return self.epoch_ns + int((time.time_ns() - self.epoch_ns) * self.scale) + self._adjust_ns

    def elapsed_s(self) -> float:
        """System seconds since the epoch (the session's start)."""
        return (self.now_ns() - self.epoch_ns) * 1e-9

    def wall_s(self, system_s: float) -> float:
        """Wall seconds that ``system_s`` of system time take."""
        return system_s / self.scale

    def sleep(self, system_s: float) -> None:
        if system_s > 0:
            time.sleep(system_s / self.scale)
