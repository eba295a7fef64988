"""The time exchange over Zenoh: the router host answers, every other process asks.

``serve_time`` declares the queryable ``<ns>/_time`` on the router host (its launcher): a request
carries ``t1``; the reply carries ``t1, t2, t3`` (runtime/timesync.py). ``TimeSync`` asks in a
burst at start and then every ``period_s``, feeds an ``OffsetEstimator``, sets the clock's
correction and keeps ``ok`` (the estimate is known and within the bound) and ``status()`` for
``ps``. ``SA_CLOCK_SYNC``: ``on`` (the launcher of a deployment sets it), ``off`` (the correction
turned off: the clock is trusted as it is, nothing is flagged), unset (one machine: nothing to do).
"""

from __future__ import annotations

import math
import threading
import time

import zenoh
from shared_attention.interfaces import keys, knobs
from shared_attention.runtime.clock import Clock
from shared_attention.runtime.timesync import (
    DEFAULT_BOUND_MS,
    UNKNOWN,
    Estimate,
    OffsetEstimator,
    check_exchange,
    decode_reply,
    decode_request,
    encode_reply,
    encode_request,
)

SYNC_ENV = "SA_CLOCK_SYNC"
BOUND_ENV = "SA_CLOCK_BOUND_MS"
#: seconds between refreshes, and exchanges per refresh
PERIOD_S = 2.0
BURST = 4


def sync_mode(env: dict[str, str] | None = None) -> str:
    mode = knobs.value(SYNC_ENV, env) or ""
    if mode not in ("", "on", "off"):
        raise ValueError(f"{SYNC_ENV} must be on or off, got {mode!r}")
    return mode


def bound_ms(env: dict[str, str] | None = None) -> float:
    text = knobs.value(BOUND_ENV, env) or str(DEFAULT_BOUND_MS)
    try:
        v = float(text)
    except ValueError:
        v = -1.0
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{BOUND_ENV} must be a positive number of milliseconds, got {text!r}")
    return v


def serve_time(session: zenoh.Session, clock: Clock):
    """The router host's time service; returns the queryable (undeclare it to stop)."""
    key = keys.time_key()

    def answer(q: zenoh.Query) -> None:
        t2 = clock.now_ns()
        try:
            t1 = decode_request(q.payload.to_bytes() if q.payload is not None else b"")
        except ValueError as e:
            q.reply_err(str(e).encode())
            return
        q.reply(key, encode_reply(t1, t2, clock.now_ns()))

    return session.declare_queryable(key, answer)


def exchange_once(session: zenoh.Session, clock: Clock, timeout_s: float = 1.0):
    """One exchange (``Exchange``), or None when no reply came."""
    t1 = clock.raw_ns()
    for reply in session.get(keys.time_key(), payload=encode_request(t1), timeout=timeout_s):
        t4 = clock.raw_ns()
        if reply.ok is None:
            continue
        try:
            e1, t2, t3 = decode_reply(reply.ok.payload.to_bytes())
            if e1 == t1:
                return check_exchange(t1, t2, t3, t4)
        except ValueError:
            continue
    return None


class TimeSync:
    """Keeps ``clock``'s correction to the router host's clock; ``ok``: the outputs may go out
    unflagged."""

    def __init__(self, session: zenoh.Session, clock: Clock, bound_ms: float = DEFAULT_BOUND_MS):
        self.session, self.clock, self.bound_ns = session, clock, bound_ms * 1e6
        self.estimator = OffsetEstimator()
        self.ok = False
        self.failures = 0
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    def burst(self, n: int = BURST, timeout_s: float = 1.0) -> Estimate:
        for _ in range(n):
            x = exchange_once(self.session, self.clock, timeout_s)
            with self._lock:
                if x is None:
                    self.failures += 1
                else:
                    self.estimator.add(x)
            if self._stop.is_set():
                break
        return self.update()

    def update(self) -> Estimate:
        with self._lock:
            est = self.estimator.estimate(self.clock.raw_ns())
        if est.samples:
            self.clock.set_correction(round(est.offset_ns))
        self.ok = est.ok(self.bound_ns)
        return est

    def start(self, period_s: float = PERIOD_S) -> TimeSync:
        self._thread = threading.Thread(target=self._loop, args=(period_s,), name="timesync", daemon=True)
        self._thread.start()
        return self

    def _loop(self, period_s: float) -> None:
        while not self._stop.wait(period_s):
            try:
                self.burst()
            except Exception:  # a closed session at shutdown; the next round tries again
                self.ok = False

    def stop(self) -> None:
        self._stop.set()

    def estimate(self) -> Estimate:
        with self._lock:
            return self.estimator.estimate(self.clock.raw_ns()) if self.estimator else UNKNOWN

    def status(self) -> dict[str, str]:
        """For the component's state (``ps``): offset and uncertainty in ms, the best round trip."""
        est = self.estimate()
        if not est.samples:
            return {"clock_offset_ms": "unknown", "clock_uncertainty_ms": "unknown", "clock_ok": "false"}
        return {
            "clock_offset_ms": f"{est.offset_ns * 1e-6:.3f}",
            "clock_uncertainty_ms": f"{est.uncertainty_ns * 1e-6:.3f}",
            "clock_delay_ms": f"{est.delay_ns * 1e-6:.3f}",
            "clock_ok": "true" if est.ok(self.bound_ns) else "false",
        }


def wait_for_time_service(session: zenoh.Session, clock: Clock, timeout_s: float) -> bool:
    """Until the router host's time service answers (True) or ``timeout_s`` passes (False)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if exchange_once(session, clock, min(1.0, max(0.05, end - time.monotonic()))) is not None:
            return True
        time.sleep(0.1)
    return False
