"""Mapping a motion-capture server's tick clock onto our system clock (ns).

NatNet 3+ stamps every frame with three ticks of the server's high-resolution clock (camera
mid-exposure, data received, transmit) and gives that clock's frequency in the server info. Each
received frame gives one sample ``offset = received_ns - transmit_ticks / clock_hz`` which is the
true offset plus the network delay (never less than the true offset). The estimate is the lower
envelope of those samples: the minimum per ``chunk_s`` of server time over the last ``window_s``,
with a straight line fitted through the chunk minima to follow the drift between the two clocks.

The offset that stamps frames (``applied_ns``) follows the estimate at no more than
``max_slew_ppm`` of the elapsed server time, so consecutive stamps stay as far apart as the ticks
say (within ``max_slew_ppm``); it steps to the estimate when they differ by more than
``step_ns`` (the first frame, a server restart, our clock stepped). For the first ``warmup_s``
(frames that sat in a buffer while the client started make the first samples late) it converges
faster: ``warmup_slew_ppm`` and steps beyond ``warmup_step_ns``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass
class ClockMapConfig:
    window_s: float = 30.0
    chunk_s: float = 1.0
    max_slew_ppm: float = 1000.0
    step_ns: float = 20e6
    warmup_s: float = 5.0
    warmup_slew_ppm: float = 5000.0
    warmup_step_ns: float = 5e6
    settle_s: float = 0.25


class ClockMap:
    def __init__(self, clock_hz: float, config: ClockMapConfig | None = None):
        if not clock_hz > 0:
            raise ValueError(f"clock frequency must be positive, got {clock_hz}")
        self.clock_hz = int(round(clock_hz))
        self.config = config or ClockMapConfig()
        self._chunks: deque[tuple[float, float]] = deque()  # (server s at the chunk's minimum, min offset ns)
        self._chunk_start_s: float | None = None
        self._last_s: float | None = None
        self._first_s: float | None = None
        self._last_stamp_s: float | None = None
        self._first_rx: int | None = None
        self._last_rx: int = 0
        self.applied_ns: float | None = None  # relative to ``_ref_ns`` (floats keep 0.2 ns, not 256 ns)
        self._fit: tuple[float, float, float] | None = None  # (last chunk s, slope, envelope intercept)
        self._ref_ns: int | None = None
        self.steps = 0

    def seconds(self, ticks: int) -> float:
        return ticks / self.clock_hz

    def tick_ns(self, ticks: int) -> int:
        """Server ticks as integer ns of server time (exact integer arithmetic)."""
        return int(ticks) * 1_000_000_000 // self.clock_hz

    def observe(self, transmit_ticks: int, received_ns: int) -> None:
        """One sample of the offset: the frame left the server at ``transmit_ticks`` and arrived at
        ``received_ns``. Moves the estimate, not the applied offset (``advance``)."""
        t_s = self.seconds(transmit_ticks)
        if self._ref_ns is None:
            self._ref_ns = int(received_ns) - self.tick_ns(transmit_ticks)
        offset = float(int(received_ns) - self.tick_ns(transmit_ticks) - self._ref_ns)
        c = self.config
        if self._last_s is not None and t_s < self._last_s - 1.0:  # the server clock went back: restarted
            self._fit = None
            self._chunks.clear()
            self._chunk_start_s = None
            self._first_s = None
            self._last_stamp_s = None
            self._first_rx = None
        if self._first_s is None:
            self._first_s = t_s
        if self._first_rx is None:
            self._first_rx = int(received_ns)
        self._last_rx = int(received_ns)
        if self._chunk_start_s is None or t_s - self._chunk_start_s >= c.chunk_s:
            self._chunks.append((t_s, offset))
            self._chunk_start_s = t_s
            self._fit = None
        elif offset < self._chunks[-1][1]:
            self._chunks[-1] = (t_s, offset)
            self._fit = None
        while self._chunks and self._chunks[0][0] < t_s - c.window_s:
            self._chunks.popleft()
            self._fit = None
        self._last_s = t_s

    def settled(self) -> bool:
        """Whether ``settle_s`` of server time has been observed: before that the estimate rests on a
        few samples, which a client starting up may have received late (a backlog arrives all at once,
        so the time counted is ours, of arrival); hold the frames until then."""
        return self._first_rx is not None and self._last_rx - self._first_rx >= self.config.settle_s * 1e9

    def advance(self, stamp_ticks: int) -> None:
        """Move the applied offset toward the estimate for a frame stamped at ``stamp_ticks``: at most
        the slew rate times the time since the last stamp, so consecutive stamps stay as far apart as
        their ticks (a frame transmitted late, or frames that arrive together, cannot bunch them)."""
        if not self._chunks:
            raise ValueError("no clock sample yet")
        c = self.config
        s_s = self.seconds(stamp_ticks)
        warm = self._first_s is None or s_s - self._first_s < c.warmup_s
        target = self.estimate_ns(s_s)
        if self.applied_ns is None or abs(target - self.applied_ns) > (c.warmup_step_ns if warm else c.step_ns):
            self.applied_ns = target
            self.steps += 1
        else:
            dt = 0.0 if self._last_stamp_s is None else max(0.0, s_s - self._last_stamp_s)
            slew = (c.warmup_slew_ppm if warm else c.max_slew_ppm) * 1e-6 * dt * 1e9
            self.applied_ns += float(np.clip(target - self.applied_ns, -slew, slew))
        self._last_stamp_s = s_s

    def update(self, transmit_ticks: int, received_ns: int, stamp_ticks: int | None = None) -> None:
        """``observe`` then ``advance`` (to ``stamp_ticks``, default the transmit tick)."""
        self.observe(transmit_ticks, received_ns)
        self.advance(transmit_ticks if stamp_ticks is None else stamp_ticks)

    def _line(self) -> tuple[float, float, float]:
        """The drift line through the chunk minima, shifted down onto the lowest of them (the lower
        envelope): (the last chunk's server s, slope ns/s, intercept ns there). Fitted again only
        when a chunk changed, a few times a second, not for every frame."""
        if self._fit is None:
            ts = np.array([x[0] for x in self._chunks])
            off = np.array([x[1] for x in self._chunks])
            slope, icpt = np.polyfit(ts - ts[-1], off, 1)
            icpt += float(np.min(off - (slope * (ts - ts[-1]) + icpt)))
            self._fit = (float(ts[-1]), float(slope), float(icpt))
        return self._fit

    def estimate_ns(self, t_s: float) -> float:
        """The offset (ns) at server time ``t_s``: the lower envelope, with its drift."""
        if len(self._chunks) >= 3:
            t_last, slope, icpt = self._line()
            return icpt + slope * (t_s - t_last)
        return float(min(x[1] for x in self._chunks))

    @property
    def drift_ppm(self) -> float:
        if len(self._chunks) < 3:
            return 0.0
        return self._line()[1] * 1e-3  # ns per s -> ppm

    def to_system_ns(self, ticks: int) -> int:
        """A server tick as system time (ns) with the applied offset; ``update`` (or ``advance``) first."""
        if self.applied_ns is None:
            raise ValueError("no clock sample yet")
        return self.tick_ns(ticks) + self._ref_ns + int(round(self.applied_ns))

    @property
    def offset_ns(self) -> int | None:
        """System time at server tick 0, as applied."""
        return None if self.applied_ns is None else self._ref_ns + int(round(self.applied_ns))
