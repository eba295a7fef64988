"""Admission at an in port, before anything is decoded: per-source token buckets.

Every out port attaches the publishing component's name to each sample (a Zenoh attachment, a few
bytes). An in port gives the source it is wired to (``sim`` for ``sim/markers``) a bucket of its
own at several times that source's declared rate; every other publisher on the key (another name,
or none: a test tool, a flood) shares one small bucket. A sample without a token is dropped and
counted (``rate_limited``) without being copied or decoded, so a flood costs the component one
dictionary-free check per sample and cannot starve its loop of the wired source's messages. The
name is not authenticated: local isolation (runtime/live_launches.py) keeps other users off the
bus, and a process of the same user that claims a component's name shares that component's bucket.
"""

from __future__ import annotations

from time import monotonic as _monotonic

#: the wired source may publish this many times its declared rate (bursts after a stall)
RATE_FACTOR = 4.0
#: when a source declares no rate
DEFAULT_RATE_HZ = 250.0
#: everyone else on the key, together
OTHER_RATE_HZ = 200.0


class TokenBucket:
    """``rate_hz`` tokens a second, at most ``burst`` saved up."""

    __slots__ = ("rate_hz", "burst", "tokens", "last")

    def __init__(self, rate_hz: float, burst: float):
        self.rate_hz, self.burst = rate_hz, burst
        self.tokens, self.last = burst, _monotonic()

    def take(self) -> bool:
        now = _monotonic()
        tokens = self.tokens + (now - self.last) * self.rate_hz
        self.last = now
        if tokens >= 1.0:
            self.tokens = min(self.burst, tokens) - 1.0
            return True
        self.tokens = tokens
        return False


class Admission:
    """Buckets for one in port: the wired source's, and one shared by all others."""

    def __init__(self, source_rate_hz: float | None, other_rate_hz: float = OTHER_RATE_HZ):
        rate = max(RATE_FACTOR * (source_rate_hz or DEFAULT_RATE_HZ / RATE_FACTOR), 100.0)
        self.wired = TokenBucket(rate, max(rate / 2.0, 50.0))
        self.others = TokenBucket(other_rate_hz, other_rate_hz)

    def admit(self, publisher: bytes, wired: bytes) -> bool:
        return (self.wired if publisher == wired else self.others).take()
