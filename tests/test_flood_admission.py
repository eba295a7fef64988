"""Floods cannot starve an in port of its wired source: per-source token buckets before
anything is decoded (runtime/admission.py, runtime/ports.py), and the heap trimmer."""

from __future__ import annotations

import logging
import subprocess
import sys
import threading
import time

import pytest
import zenoh
from shared_attention.interfaces import keys
from shared_attention.interfaces.codec import encode
from shared_attention.interfaces.declaration import InPort
from shared_attention.interfaces.messages import JointState
from shared_attention.runtime.admission import Admission, TokenBucket
from shared_attention.runtime.heap import HeapTrimmer, rss_bytes
from shared_attention.runtime.ports import InPortBinding
from shared_attention.runtime.ratelimit import RateLimitedLog

from tests.waiting import wait_until


def test_token_bucket_spends_its_burst_then_refills_at_its_rate():
    b = TokenBucket(rate_hz=100.0, burst=10.0)
    assert sum(b.take() for _ in range(50)) == 10
    time.sleep(0.1)
    assert 8 <= sum(b.take() for _ in range(50)) <= 13


def test_the_wired_source_has_a_bucket_of_its_own():
    a = Admission(source_rate_hz=100.0, other_rate_hz=10.0)
    assert sum(a.admit(b"", b"sim") for _ in range(1000)) == 10  # everyone else shares 10
    assert sum(a.admit(b"flood", b"sim") for _ in range(1000)) == 0
    assert sum(a.admit(b"sim", b"sim") for _ in range(1000)) == 200  # 4 x 100 Hz, half a second saved


def _session() -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    return zenoh.open(conf)


def _js(seq: int) -> bytes:
    return encode(
        JointState(
            stamp_ns=time.time_ns(), seq=seq, source="sim", names=["pan"], position_rad=[0.0], velocity_rad_s=[0.0]
        )
    )


@pytest.mark.system
def test_a_flood_on_the_key_is_dropped_before_decoding_and_the_wired_source_gets_through():
    session = _session()
    try:
        port = InPortBinding(
            session,
            InPort("joint_state", JointState, "sim/joint_state", queue=1000),
            RateLimitedLog(logging.getLogger("test")),
            None,
            None,
            admission=Admission(100.0),
            now_ns=time.time_ns,
        )
        port.ready = True
        key = keys.port_key("sim", "joint_state")
        legit_sent = [0]
        stop = threading.Event()

        def legit() -> None:  # the simulator at 100 Hz, attaching its name as every out port does
            pub = session.declare_publisher(key)
            while not stop.is_set():
                legit_sent[0] += 1
                pub.put(_js(legit_sent[0]), attachment=b"sim")
                time.sleep(0.01)

        th = threading.Thread(target=legit)
        th.start()
        flood = session.declare_publisher(key)
        t0, flooded = time.monotonic(), 0
        garbage, valid_foreign = b"\xc1" * 16, _js(10**9)
        while time.monotonic() - t0 < 1.0:
            for _ in range(200):
                flood.put(garbage)
                flood.put(valid_foreign, attachment=b"intruder")
            flooded += 400
        stop.set()
        th.join()
        assert wait_until(lambda: port.messages >= legit_sent[0], 3.0)
        got = [m.seq for m in port.drain()]
        legit_got = [s for s in got if s < 10**9]
        assert legit_got == list(range(1, legit_sent[0] + 1))  # every legit message, in order
        assert len(got) - len(legit_got) <= 200 * 1.2 + 200  # others: their shared bucket at most
        assert port.limited >= flooded - 1000 and port.stats().limited == port.limited
        assert port.rejected >= port.limited and port.reject_kinds["rate_limited"] == port.limited
        port.close()
    finally:
        session.close()


@pytest.mark.system
def test_a_stale_or_future_stamp_is_rejected_at_the_port():
    session = _session()
    try:
        port = InPortBinding(
            session,
            InPort("joint_state", JointState, "sim/joint_state"),
            RateLimitedLog(logging.getLogger("test")),
            None,
            None,
            admission=Admission(100.0),
            now_ns=time.time_ns,
        )
        port.ready = True
        key = keys.port_key("sim", "joint_state")
        for stamp in (1, 2**63 - 1):
            session.put(
                key, encode(JointState(stamp_ns=stamp, names=[], position_rad=[], velocity_rad_s=[])), attachment=b"sim"
            )
        assert wait_until(lambda: port.rejected == 2, 3.0)
        assert port.reject_kinds == {"bad_stamp": 2} and port.messages == 0
        port.close()
    finally:
        session.close()


def test_the_heap_trimmer_gives_freed_memory_back():
    trimmer = HeapTrimmer(margin=0.05, min_interval_s=0.0)
    trimmer.tick()
    before = rss_bytes()
    blocks = [bytearray(64 * 1024) for _ in range(4000)]  # 256 MB in small (non-mmap) blocks
    for b in blocks[::97]:
        b[0] = 1
    del blocks[:-1]  # the last keeps the heap's top, so glibc cannot shrink it by itself
    high = rss_bytes()
    trimmer.tick()
    after = rss_bytes()
    assert trimmer.trims == 1
    # the heap may reuse what earlier tests of this process freed: at least half the 256 MB is new
    assert high - before > 128e6 and after < before + 0.2 * (high - before), (before, high, after)


def test_the_heap_is_trimmed_on_a_schedule_too():
    trimmer = HeapTrimmer(margin=10.0, every_s=0.2)  # never a burst: only the schedule trims
    trimmer.tick()
    trimmer.tick()
    assert trimmer.trims == 0
    time.sleep(0.25)
    trimmer.tick()
    assert trimmer.trims == 1
    trimmer.tick()
    assert trimmer.trims == 1


def test_what_a_trim_cannot_give_back_becomes_the_floor():
    trimmer = HeapTrimmer(margin=0.05, min_interval_s=0.0, every_s=3600.0)
    trimmer.tick()
    live = [bytearray(64 * 1024) for _ in range(2000)]  # 128 MB still in use: nothing to give back
    for b in live:
        b[0] = 1
    trimmer.tick()
    assert trimmer.trims == 1
    for _ in range(5):
        trimmer.tick()
    assert trimmer.trims == 1, "a process that grew on purpose is trimmed once, not at every tick"
    assert trimmer.floor >= rss_bytes() * 0.9
    del live


_HOLD_PROBE = """
import ctypes, sys
from shared_attention.runtime.heap import hold_freed_heap, rss_bytes
held = sys.argv[1] == "hold" and hold_freed_heap()
block = bytearray(6 << 20)  # a big message: under MMAP_THRESHOLD_BYTES, so from the heap once held
for i in range(0, len(block), 4096):
    block[i] = 1
high = rss_bytes()
del block
freed = rss_bytes()
ctypes.CDLL(None).malloc_trim(0)  # what HeapTrimmer.tick calls after a burst
print(held, (high - freed) >> 20, (high - rss_bytes()) >> 20)
"""


@pytest.mark.system
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_freed_heap_is_held_for_the_next_message_and_trimmed_after_a_burst():
    """By default glibc gives a freed 6 MB block back at once (the next message faults its pages
    in again); held, it stays until the trimmer's ``malloc_trim``."""

    def probe(mode: str) -> list[str]:
        out = subprocess.run(
            [sys.executable, "-c", _HOLD_PROBE, mode], capture_output=True, text=True, timeout=30, check=True
        )
        return out.stdout.split()

    held, given_back_at_free, given_back_at_trim = probe("hold")
    assert held == "True"
    assert int(given_back_at_free) == 0 and int(given_back_at_trim) >= 5
    _, default_at_free, _ = probe("default")
    assert int(default_at_free) >= 5
