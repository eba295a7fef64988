"""Ports bound to Zenoh.

An out port is a publisher plus a queryable on the same key that answers the latest value, so a
late joiner can read it; each sample carries the publishing component's name as its attachment.
While no subscriber matches the key (Zenoh's matching status, followed by a listener), a publish
neither encodes nor puts: the queryable encodes the latest value when asked.

An in port is a subscriber that first admits a sample (per-source token buckets,
runtime/admission.py; its size against the payload cap), and only then copies, decodes and
validates it (types, bounds, finite values, the stamp against the component's clock): rejects are
counted and logged (rate-limited) and never reach the component. In ports
keep the latest message and, when declared with ``queue > 1``, a bounded queue that drops the
oldest when full (counted). They can be re-wired to another source at run time.

A push port (the default) does that in a Python callback on Zenoh's thread for each sample: it can
run the component's ``on_<port>`` handler and wake the tasks it triggers. A pull port
(``InPort(pull=True)``) costs nothing until it is read: its samples wait in a ring that lives in
Zenoh (``handlers.RingChannel``, the oldest overwritten when full, never blocking Zenoh), and
``latest()``, ``drain()``, ``latest_age_s()`` and ``stats()`` take them off it first, in the
reader's thread, through the same admission, size cap, decoding and checks.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

import zenoh
from shared_attention.interfaces import keys
from shared_attention.interfaces.codec import MAX_PAYLOAD_BYTES, DecodeError, check_stamp, decode, encode
from shared_attention.interfaces.declaration import InPort, OutPort
from shared_attention.interfaces.messages import STAMP_WINDOW_NS, Message, PortStats
from shared_attention.runtime.admission import Admission
from shared_attention.runtime.ratelimit import RateLimitedLog
from shared_attention.runtime.tasks import name_os_thread

#: a pull port's ring holds its queue plus this many samples: what arrives between two reads,
#: a flood's garbage included (dropped by admission when read, before decoding)
PULL_RING_SLACK = 256


class OutPortBinding:
    def __init__(self, session: zenoh.Session, component: str, decl: OutPort):
        self.decl = decl
        self.key = keys.port_key(component, decl.name)
        self.messages = 0  # published by the component, put or not (nobody subscribed)
        self._latest: tuple[Message, bytes | None] | None = None  # the message, its encoding once made
        self._attachment = component.encode()
        # above the default priority: a flood put at the default waits in its own queue (Zenoh
        # keeps one per priority on every link), the system's samples go first
        self._publisher = session.declare_publisher(self.key, priority=zenoh.Priority.DATA_HIGH)
        # whether a subscriber matches: the listener's news, else asked at the first publish (after the
        # component's setup, when the router has long answered)
        self._matched: bool | None = None
        # a put and the undeclare never overlap (Zenoh refuses the second: "Already borrowed"): a
        # component's shutdown closes its ports while an in port's callback may still publish
        self._put_lock = threading.Lock()
        self._closed = False
        self._listener = self._publisher.declare_matching_listener(self._on_matching)
        self._queryable = session.declare_queryable(self.key, self._answer_latest)

    def publish(self, msg: Message) -> None:
        """Put ``msg`` when a subscriber matches; else keep it for the queryable, not encoded."""
        if not isinstance(msg, self.decl.type):
            raise TypeError(f"port {self.decl.name} carries {self.decl.type.__name__}, not {type(msg).__name__}")
        if self._matched is None:
            self._matched = self.matching()
        if self._matched:
            data = encode(msg)
            self._latest = (msg, data)
            with self._put_lock:
                if not self._closed:
                    self._publisher.put(data, attachment=self._attachment)
        else:
            self._latest = (msg, None)
        self.messages += 1

    def latest_bytes(self) -> bytes | None:
        """The latest published message, encoded (now, if nobody was subscribed when it was published)."""
        latest = self._latest
        if latest is None:
            return None
        msg, data = latest
        if data is None:
            data = encode(msg)
            self._latest = (msg, data)
        return data

    def matching(self) -> bool:
        """Whether a subscriber matches the port's key now (a camera nobody watches need not render)."""
        with self._put_lock:
            return not self._closed and bool(self._publisher.matching_status.matching)

    def _on_matching(self, status: zenoh.MatchingStatus) -> None:
        self._matched = bool(status.matching)

    def _answer_latest(self, query: zenoh.Query) -> None:
        data = self.latest_bytes()
        if data is not None:
            query.reply(self.key, data)

    def stats(self) -> PortStats:
        return PortStats(name=self.decl.name, direction="out", key=self.key, messages=self.messages, rejected=0)

    def close(self) -> None:
        """Undeclare the port; a publish from here on keeps its message for nobody."""
        with self._put_lock:
            self._closed = True
            self._queryable.undeclare()
            self._listener.undeclare()
            self._publisher.undeclare()


class InPortBinding:
    """One in port: push (a callback per sample) or pull (a ring in Zenoh, taken off when read).

    Counters: ``messages`` the samples accepted, ``rejected`` those refused (``limited`` of them over
    their source's rate), ``dropped`` those pushed out of the queue unread. A pull port counts what it
    takes off its ring: samples its ring overwrote before a read (more than the ring holds between
    two reads) are lost uncounted, as Zenoh's ring does not report them."""

    def __init__(
        self,
        session: zenoh.Session,
        decl: InPort,
        log: RateLimitedLog,
        on_message: Callable[[Message], None] | None,
        wake: Callable[[], None] | None,
        admission: Admission | None = None,
        now_ns: Callable[[], int] | None = None,
        stamp_window_ns: int = STAMP_WINDOW_NS,
    ):
        if decl.pull and (on_message is not None or wake is not None):
            raise ValueError(f"in port {decl.name} is a pull port: it runs no handler and wakes no task")
        self.decl = decl
        self._pulls = decl.pull
        self._session, self._log, self._on_message, self._wake = session, log, on_message, wake
        self._admission, self._now_ns, self._stamp_window_ns = admission, now_ns, stamp_window_ns
        self.messages = 0
        self.limited = 0  # over the source's rate: dropped before the copy (part of ``rejected``)
        self.dropped = 0
        self._refused = 0
        self._kinds: dict[str, int] = {}
        self._wired_source, self._wired_name = "", b""
        self._latest: Message | None = None
        self._latest_mono = 0.0
        self._queue: deque[Message] = deque()
        self._lock = threading.Lock()
        self._pull_lock = threading.Lock()  # one reader takes samples off the ring at a time, in order
        self._subscriber = None
        self._named: object = None  # the subscriber whose callback thread has the port's name
        self.ready = False  # set once the component's setup is done: handlers run only then
        self.source = ""
        self.connect(decl.default_source)

    @property
    def key(self) -> str:
        return keys.port_key(*keys.parse_source(self.source))

    def connect(self, source: str) -> None:
        """Subscribe to ``component/port``. The new source is checked and its subscriber declared
        before the old one is undeclared: on any failure (``ValueError``) the old wiring stays."""
        key = keys.port_key(*keys.parse_source(source))
        try:
            key_expr = zenoh.KeyExpr(key)
        except Exception as e:  # zenoh raises ZError; say it as the caller's error
            raise ValueError(f"source {source!r} gives {key!r}, not a valid Zenoh key expression: {e}") from None
        handler = zenoh.handlers.RingChannel(max(self.decl.queue, 1) + PULL_RING_SLACK) if self._pulls else None
        try:
            new = self._session.declare_subscriber(key_expr, handler if handler is not None else self._receive)
        except Exception as e:
            raise ValueError(f"cannot subscribe to {key!r}: {e}") from None
        if not self._pulls:
            old, self._subscriber, self.source = self._subscriber, new, source
        else:  # what the old source sent before the switch is read as its own
            with self._pull_lock:
                self._take_waiting()
                old, self._subscriber, self.source = self._subscriber, new, source
        if old is not None:
            old.undeclare()

    def fetch_latest(self, timeout_s: float = 1.0) -> None:
        """Ask the source's out port for its latest value (late joiner)."""
        for reply in self._session.get(self.key, timeout=timeout_s):
            if reply.ok is not None:
                self._accept(reply.ok.payload.to_bytes())

    @property
    def rejected(self) -> int:
        """Everything refused at the boundary: over the rate, too large, not decodable, invalid."""
        return self._refused + self.limited

    @property
    def reject_kinds(self) -> dict[str, int]:
        return {**self._kinds, "rate_limited": self.limited} if self.limited else dict(self._kinds)

    def _receive(self, sample: zenoh.Sample) -> None:
        if self._named is not self._subscriber:  # Zenoh's Python thread of this subscriber, named once
            self._named = self._subscriber
            name_os_thread(f"in-{self.decl.name}")
        self._take(sample, False)

    def _take_waiting(self) -> None:
        """Take every waiting sample off a pull port's ring (the caller holds ``_pull_lock``)."""
        sub = self._subscriber
        if sub is None:
            return
        while (sample := sub.try_recv()) is not None:
            self._take(sample, True)

    def _read(self) -> None:
        if self._pulls:
            with self._pull_lock:
                self._take_waiting()

    def _take(self, sample: zenoh.Sample, pulled: bool) -> None:
        """Admission and the size cap, then ``_accept``. ``pulled``: off a ring, where the wired
        source needs no bucket (the ring bounds what a read takes; a bucket would count a burst
        read after a pause as over the rate): only the other publishers' shared one applies."""
        if self._admission is not None:  # the cheap path first: a flood costs this much per sample
            if self._wired_source is not self.source:
                self._wired_source, self._wired_name = self.source, self.source.partition("/")[0].encode()
            att = sample.attachment
            publisher = att.to_bytes() if att is not None else b""
            if not (pulled and publisher == self._wired_name) and not self._admission.admit(
                publisher, self._wired_name
            ):
                self.limited += 1  # one writer: Zenoh's thread of this subscriber, or a pull port's reader
                if self.limited & 0xFFF == 1:
                    self._log.warning(
                        f"limit:{self.decl.name}",
                        f"in port {self.decl.name} ({self.key}): "
                        f"{self.limited} samples over their source's rate dropped before decoding",
                    )
                return
        payload = sample.payload
        if len(payload) > MAX_PAYLOAD_BYTES:  # before the copy
            self.count_reject("too_large", f"{len(payload)} bytes > {MAX_PAYLOAD_BYTES}")
            return
        self._accept(payload.to_bytes())

    def _accept(self, data: bytes) -> None:
        try:
            msg = decode(data, self.decl.type)
            if self._now_ns is not None:
                check_stamp(msg, self._now_ns(), self._stamp_window_ns)
        except DecodeError as e:
            self.count_reject(e.kind, str(e))
            return
        except Exception as e:  # belt and braces: nothing escapes into Zenoh's threads
            self.count_reject("internal", f"{type(e).__name__}: {e}")
            return
        with self._lock:
            self.messages += 1
            self._latest = msg
            self._latest_mono = time.monotonic()
            if self.decl.queue > 1:
                if len(self._queue) >= self.decl.queue:
                    self._queue.popleft()
                    self.dropped += 1
                self._queue.append(msg)
        if not self.ready:
            return
        if self._on_message is not None:
            try:
                self._on_message(msg)
            except Exception as e:
                self._log.exception(f"on_{self.decl.name}", e)
        if self._wake is not None:
            self._wake()

    def count_reject(self, kind: str, detail: str) -> None:
        with self._lock:
            self._refused += 1
            self._kinds[kind] = self._kinds.get(kind, 0) + 1
        self._log.warning(
            f"reject:{self.decl.name}:{kind}",
            f"in port {self.decl.name} ({self.key}) rejected a payload: {detail[:200]}",
        )

    def latest(self) -> Message | None:
        self._read()
        return self._latest

    def latest_age_s(self) -> float:
        """Seconds since the latest message was accepted: for a pull port, since the read that took it
        off the ring (younger than its arrival by at most the time between two reads)."""
        self._read()
        return time.monotonic() - self._latest_mono if self._latest is not None else float("inf")

    def drain(self) -> list[Message]:
        self._read()
        with self._lock:
            items = list(self._queue)
            self._queue.clear()
        return items

    def stats(self) -> PortStats:
        self._read()
        return PortStats(
            name=self.decl.name,
            direction="in",
            key=self.key,
            messages=self.messages,
            rejected=self.rejected,
            dropped=self.dropped,
            limited=self.limited,
        )

    def close(self) -> None:
        """Undeclare the subscriber: nothing more arrives until ``connect``."""
        with self._pull_lock:
            if self._subscriber is not None:
                self._subscriber.undeclare()
                self._subscriber = None
