"""One clock for the whole system.

Wall time by default. When the simulator runs scaled (slower than real time on a loaded machine),
the launcher gives every process the same epoch and scale (``SA_CLOCK_EPOCH_NS``,
``SA_CLOCK_SCALE``): system time = epoch + scale * (wall time since epoch), so every process reads
the same time without exchanging messages.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass


@dataclass(frozen=True)
class Clock:
    epoch_ns: int
    scale: float = 1.0

    @classmethod
    def from_env(cls) -> Clock:
        epoch = int(os.environ.get("SA_CLOCK_EPOCH_NS", "0") or 0)
        scale = float(os.environ.get("SA_CLOCK_SCALE", "1") or 1)
        if scale <= 0:
            raise ValueError(f"SA_CLOCK_SCALE must be positive, got {scale}")
        return cls(epoch or time.time_ns(), scale)

    def env(self) -> dict[str, str]:
        return {"SA_CLOCK_EPOCH_NS": str(self.epoch_ns), "SA_CLOCK_SCALE": repr(self.scale)}

    def now_ns(self) -> int:
        if self.scale == 1.0:
            return time.time_ns()
        return self.epoch_ns + int((time.time_ns() - self.epoch_ns) * self.scale)

    def elapsed_s(self) -> float:
        """System seconds since the epoch (the session's start)."""
        return (self.now_ns() - self.epoch_ns) * 1e-9

    def wall_s(self, system_s: float) -> float:
        """Wall seconds that ``system_s`` of system time take."""
        return system_s / self.scale

    def sleep(self, system_s: float) -> None:
        if system_s > 0:
            time.sleep(system_s / self.scale)
