"""Clock offset to the router host: an NTP-style exchange, as plain functions and one small class.

One exchange gives four timestamps: ``t1`` the client sends (its clock), ``t2`` the server
receives and ``t3`` it replies (the router host's clock), ``t4`` the client receives (its clock).
Then (RFC 5905, section 8)::

    offset = ((t2 - t1) + (t3 - t4)) / 2      # router host's clock minus ours
    delay  = (t4 - t1) - (t3 - t2)            # the round trip, the server's time left out

An exchange's offset is exact when the two ways take the same time; its error is at most
``delay / 2`` whatever the asymmetry. ``OffsetEstimator`` keeps a window of the latest exchanges
and takes the offset of the one with the smallest delay (the minimum-delay filter: queueing only
adds delay, so the fastest exchange is the least disturbed). Its ``uncertainty_ns`` is the spread
of the best exchanges' offsets around the chosen one (a measured jitter, not the worst-case
``delay / 2`` bound, which a constant, symmetric link delay would otherwise dominate) plus the
drift since the last exchange (``DRIFT_PPM``). A step of the offset (a clock set by hand) is seen
when the newest exchanges all disagree with the estimate by more than their own error bound: the
window then restarts from them. No I/O here: runtime/timesync_zenoh.py asks and answers over Zenoh.
"""

from __future__ import annotations

import math
import struct
from collections import deque
from dataclasses import dataclass

#: a crystal oscillator's drift bound, used to age an estimate (parts per million)
DRIFT_PPM = 50.0
#: default bound on the uncertainty above which a component's outputs are flagged (ms)
DEFAULT_BOUND_MS = 2.0
#: how many exchanges the minimum-delay filter looks at
WINDOW = 16
#: how many of the lowest-delay exchanges give the jitter
BEST = 4
#: consecutive exchanges outside their error bound that make a step
STEP_AFTER = 3
#: the smallest uncertainty reported (the timestamps' own resolution and the reply's handling)
FLOOR_NS = 20_000

_PACK = struct.Struct("<qqq")  # t1, t2, t3


@dataclass(frozen=True)
class Exchange:
    """One request and its reply: the four timestamps (ns), and when it was taken (our clock)."""

    t1_ns: int
    t2_ns: int
    t3_ns: int
    t4_ns: int

    @property
    def offset_ns(self) -> float:
        return offset_ns(self.t1_ns, self.t2_ns, self.t3_ns, self.t4_ns)

    @property
    def delay_ns(self) -> int:
        return delay_ns(self.t1_ns, self.t2_ns, self.t3_ns, self.t4_ns)


def offset_ns(t1: int, t2: int, t3: int, t4: int) -> float:
    """The server's clock minus the client's, from one exchange."""
    return ((t2 - t1) + (t3 - t4)) / 2.0


def delay_ns(t1: int, t2: int, t3: int, t4: int) -> int:
    """The round trip without the server's handling time."""
    return (t4 - t1) - (t3 - t2)


def check_exchange(t1: int, t2: int, t3: int, t4: int) -> Exchange:
    """An ``Exchange``; ``ValueError`` saying which timestamps are inconsistent."""
    if t4 < t1:
        raise ValueError(f"time exchange: received (t4={t4}) before sent (t1={t1})")
    if t3 < t2:
        raise ValueError(f"time exchange: the server replied (t3={t3}) before it received (t2={t2})")
    if delay_ns(t1, t2, t3, t4) < 0:
        raise ValueError("time exchange: the server's handling took longer than the round trip")
    return Exchange(t1, t2, t3, t4)


def encode_request(t1_ns: int) -> bytes:
    return struct.pack("<q", t1_ns)


def decode_request(data: bytes) -> int:
    if len(data) != 8:
        raise ValueError(f"time request: expected 8 bytes, got {len(data)}")
    return struct.unpack("<q", data)[0]


def encode_reply(t1_ns: int, t2_ns: int, t3_ns: int) -> bytes:
    return _PACK.pack(t1_ns, t2_ns, t3_ns)


def decode_reply(data: bytes) -> tuple[int, int, int]:
    if len(data) != _PACK.size:
        raise ValueError(f"time reply: expected {_PACK.size} bytes, got {len(data)}")
    return _PACK.unpack(data)


@dataclass(frozen=True)
class Estimate:
    """The current estimate: offset to add to our clock, its uncertainty, the best delay (ns)."""

    offset_ns: float
    uncertainty_ns: float
    delay_ns: int
    samples: int

    def ok(self, bound_ns: float) -> bool:
        return self.samples > 0 and math.isfinite(self.uncertainty_ns) and self.uncertainty_ns <= bound_ns


UNKNOWN = Estimate(0.0, math.inf, 0, 0)


class OffsetEstimator:
    """The minimum-delay filter over the last ``window`` exchanges, with step detection."""

    def __init__(self, window: int = WINDOW, best: int = BEST, step_after: int = STEP_AFTER):
        if window < 1 or best < 1 or step_after < 1:
            raise ValueError("window, best and step_after must be >= 1")
        self.window, self.best, self.step_after = window, best, step_after
        self._x: deque[Exchange] = deque(maxlen=window)
        self._outliers: list[Exchange] = []
        self.steps = 0

    def add(self, x: Exchange) -> None:
        est = self.estimate(x.t4_ns)
        if est.samples >= self.step_after:
            # outside both errors bounds (ours and the new exchange's): a step, if it persists
            if abs(x.offset_ns - est.offset_ns) > x.delay_ns / 2 + est.delay_ns / 2 + 4 * est.uncertainty_ns:
                self._outliers.append(x)
                if len(self._outliers) >= self.step_after:
                    self._x.clear()
                    self._x.extend(self._outliers)
                    self._outliers = []
                    self.steps += 1
                return
        self._outliers = []
        self._x.append(x)

    def estimate(self, now_ns: int | None = None) -> Estimate:
        """The estimate at ``now_ns`` (our clock; None: at the last exchange)."""
        if not self._x:
            return UNKNOWN
        ranked = sorted(self._x, key=lambda e: e.delay_ns)
        chosen = ranked[0]
        top = ranked[: self.best]
        spread = math.sqrt(sum((e.offset_ns - chosen.offset_ns) ** 2 for e in top) / len(top))
        if len(top) < min(self.best, 2):
            spread = chosen.delay_ns / 2.0  # one exchange: only the worst-case bound is known
        last = max(e.t4_ns for e in self._x)
        age_ns = max(0, (now_ns if now_ns is not None else last) - last)
        unc = max(float(FLOOR_NS), spread) + age_ns * DRIFT_PPM * 1e-6
        return Estimate(chosen.offset_ns, unc, chosen.delay_ns, len(self._x))
