"""Pull in ports (samples wait in Zenoh until read, checked in the reader's thread) and out ports
that neither encode nor put while nobody subscribes (runtime/ports.py)."""

from __future__ import annotations

import logging
import threading
import time

import pytest
import zenoh
from shared_attention.interfaces import keys
from shared_attention.interfaces.codec import decode, encode
from shared_attention.interfaces.components import GEO
from shared_attention.interfaces.declaration import Component, InPort, OutPort, Task
from shared_attention.interfaces.messages import JointState
from shared_attention.runtime.admission import Admission
from shared_attention.runtime.ports import PULL_RING_SLACK, InPortBinding, OutPortBinding
from shared_attention.runtime.ratelimit import RateLimitedLog

from tests.waiting import wait_until

pytestmark = pytest.mark.system


@pytest.fixture
def session():
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    s = zenoh.open(conf)
    yield s
    s.close()


def _js(seq: int, stamp_ns: int | None = None) -> bytes:
    return encode(
        JointState(
            stamp_ns=stamp_ns or time.time_ns(),
            seq=seq,
            source="sim",
            names=["pan"],
            position_rad=[0.001 * seq],
            velocity_rad_s=[0.0],
        )
    )


def _pull_port(session, queue: int = 1, source: str = "sim/joint_state") -> InPortBinding:
    port = InPortBinding(
        session,
        InPort("joint_state", JointState, source, rate_hz=100, queue=queue, pull=True),
        RateLimitedLog(logging.getLogger("test")),
        None,
        None,
        admission=Admission(100.0),
        now_ns=time.time_ns,
    )
    port.ready = True
    return port


def _settle(session, port: InPortBinding, key: str) -> None:
    """Zenoh delivers asynchronously: a marker sample read back means the ones before it are in."""
    session.put(key, _js(10**6), attachment=b"sim")
    assert wait_until(lambda: (m := port.latest()) is not None and m.seq == 10**6, 3.0)


def test_a_pull_port_accepts_nothing_until_read_then_gives_the_newest(session):
    port = _pull_port(session)
    key = keys.port_key("sim", "joint_state")
    for i in range(1, 51):
        session.put(key, _js(i), attachment=b"sim")
    time.sleep(0.3)
    assert port.messages == 0  # nothing ran on Zenoh's thread: the samples wait in the ring
    assert port.latest().seq == 50 and port.messages == 50
    assert port.latest_age_s() < 0.5
    assert port.latest().seq == 50 and port.messages == 50  # a second read finds nothing new
    port.close()


def test_a_pull_queue_drains_in_order_and_counts_what_it_pushed_out(session):
    port = _pull_port(session, queue=8)
    key = keys.port_key("sim", "joint_state")
    for i in range(1, 101):
        session.put(key, _js(i), attachment=b"sim")
    time.sleep(0.3)
    got = [m.seq for m in port.drain()]
    assert got == list(range(93, 101)) and port.dropped == 92 and port.stats().dropped == 92
    assert port.drain() == []
    port.close()


def test_what_the_ring_overwrote_before_a_read_is_not_counted(session):
    port = _pull_port(session)
    key = keys.port_key("sim", "joint_state")
    n = 1 + PULL_RING_SLACK + 100
    for i in range(1, n + 1):
        session.put(key, _js(i), attachment=b"sim")
    time.sleep(0.5)
    assert port.latest().seq == n
    assert port.messages == 1 + PULL_RING_SLACK  # the ring's capacity: the first 100 never read
    port.close()


def test_garbage_and_a_foreign_flood_are_refused_at_the_read_and_the_wired_source_gets_through(session):
    port = _pull_port(session, queue=64)
    key = keys.port_key("sim", "joint_state")
    flood = session.declare_publisher(key)
    legit: list[int] = []
    for round_ in range(20):
        for _ in range(10):
            flood.put(b"\xc1" * 16, attachment=b"sim")  # garbage claiming the wired name: decoded, refused
        for _ in range(50):
            flood.put(_js(10**9), attachment=b"intruder")  # valid, from another publisher: its shared bucket
        session.put(key, _js(round_ + 1), attachment=b"sim")
        time.sleep(0.01)
        if round_ % 2:  # reads now and then, as a task does
            legit += [m.seq for m in port.drain() if m.seq < 10**6]
    _settle(session, port, key)
    legit += [m.seq for m in port.drain() if m.seq < 10**6]
    assert legit == list(range(1, 21))  # every legit sample, in order
    assert port.reject_kinds["not_msgpack"] == 200
    assert port.limited >= 1000 - 400  # the others' bucket: 200 at once, 200 a second
    assert port.rejected == 200 + port.limited
    port.close()


def test_rewiring_a_pull_port_reads_what_the_old_source_sent_then_the_new_one(session):
    port = _pull_port(session, source="sim/joint_state")
    old, new = keys.port_key("sim", "joint_state"), keys.port_key("head_ctrl", "joint_state")
    session.put(old, _js(1), attachment=b"sim")
    time.sleep(0.2)
    port.connect("head_ctrl/joint_state")
    assert port.messages == 1 and port.latest().seq == 1  # taken off the old ring at the switch
    session.put(old, _js(2), attachment=b"sim")
    session.put(new, _js(3), attachment=b"head_ctrl")
    assert wait_until(lambda: port.latest().seq == 3, 3.0)
    assert port.messages == 2 and port.key == new
    port.close()


def test_the_late_joiner_fetch_fills_a_pull_port(session):
    out = OutPortBinding(session, "sim", OutPort("joint_state", JointState, rate_hz=100))
    msg = decode(_js(7), JointState)
    out.publish(msg)
    port = _pull_port(session)
    port.fetch_latest(1.0)
    assert port.latest().seq == 7 and port.messages == 1
    port.close()
    out.close()


def test_readers_in_several_threads_share_a_pull_queue_without_loss_or_repeat(session):
    port = _pull_port(session, queue=4096)
    key = keys.port_key("sim", "joint_state")
    got: list[int] = []
    got_lock = threading.Lock()
    stop = threading.Event()

    def reader() -> None:
        while not stop.is_set():
            seqs = [m.seq for m in port.drain()]
            with got_lock:
                got.extend(seqs)

    readers = [threading.Thread(target=reader) for _ in range(3)]
    for t in readers:
        t.start()
    pub = session.declare_publisher(key)
    for i in range(1, 201):
        pub.put(_js(i), attachment=b"sim")
        if i % 50 == 0:
            time.sleep(0.02)  # below the ring's size between reads
    assert wait_until(lambda: port.messages == 200, 3.0)
    stop.set()
    for t in readers:
        t.join()
    got.extend(m.seq for m in port.drain())
    assert sorted(got) == list(range(1, 201))
    port.close()


def test_a_pull_port_takes_no_handler_and_triggers_no_task(session):
    with pytest.raises(ValueError, match="pull port"):
        InPortBinding(
            session,
            InPort("js", JointState, "sim/joint_state", pull=True),
            RateLimitedLog(logging.getLogger("test")),
            lambda m: None,
            None,
        )
    with pytest.raises(ValueError, match="pull port"):
        Component(
            name="c",
            doc="",
            inputs=(InPort("js", JointState, "sim/joint_state", pull=True),),
            tasks=(Task("t", None, triggers=("js",)),),
        )


def test_the_product_pulls_only_ports_read_by_its_tasks():
    pulled = {p.name for p in GEO.inputs if p.pull}
    assert pulled == {"objects", "joint_state"}  # head_pose triggers assess and has its handler


def test_an_out_port_nobody_subscribes_to_neither_encodes_nor_puts_but_answers_its_latest(session):
    out = OutPortBinding(session, "sim", OutPort("joint_state", JointState, rate_hz=100))
    out.publish(decode(_js(1), JointState))
    assert out._latest[1] is None and out.messages == 1  # kept as the message, not encoded
    replies = [r.ok.payload.to_bytes() for r in session.get(out.key, timeout=1.0) if r.ok is not None]
    assert [decode(b, JointState).seq for b in replies] == [1]  # encoded when asked
    seen: list[int] = []
    sub = session.declare_subscriber(out.key, lambda s: seen.append(decode(s.payload.to_bytes(), JointState).seq))
    assert wait_until(lambda: out.matching() and out._matched, 3.0)  # the listener's news
    out.publish(decode(_js(2), JointState))
    assert wait_until(lambda: seen == [2], 3.0)
    sub.undeclare()
    assert wait_until(lambda: out._matched is False, 3.0)
    out.publish(decode(_js(3), JointState))
    assert out._latest[1] is None and out.latest_bytes() is not None and out.messages == 3
    out.close()


def test_a_closed_in_port_unmatches_its_source_and_a_connect_wires_it_again(session):
    out = OutPortBinding(session, "sim", OutPort("joint_state", JointState, rate_hz=100))
    port = _pull_port(session)
    assert wait_until(lambda: out.matching() and out._matched, 3.0)
    port.close()  # what ComponentShell.unwire does: the publisher skips its puts
    assert wait_until(lambda: out._matched is False, 3.0)
    out.publish(decode(_js(1), JointState))
    assert port.latest() is None and out._latest[1] is None
    port.connect("sim/joint_state")
    assert wait_until(lambda: out._matched, 3.0)
    out.publish(decode(_js(2), JointState))
    assert wait_until(lambda: port.latest() is not None and port.latest().seq == 2, 3.0)
    port.close()
    out.close()


def test_an_out_port_closes_while_another_thread_publishes(session):
    """A component's shutdown closes its ports while an in port's callback may still publish: neither
    side raises, and what comes after the close is kept for nobody."""
    sub = session.declare_subscriber(keys.port_key("sim", "joint_state"), lambda s: None)
    for _ in range(5):
        out = OutPortBinding(session, "sim", OutPort("joint_state", JointState, rate_hz=100))
        assert wait_until(lambda port=out: port.matching(), 3.0)
        errors: list[BaseException] = []
        started = threading.Event()

        def publish(port=out, errors=errors, started=started):
            msg = decode(_js(1), JointState)
            try:
                for i in range(20000):
                    port.publish(msg)
                    if i == 10:
                        started.set()
            except BaseException as e:  # noqa: BLE001 - the test reports what escaped
                errors.append(e)

        t = threading.Thread(target=publish)
        t.start()
        started.wait(3.0)
        out.close()
        t.join(10.0)
        assert not errors and not out.matching()
    sub.undeclare()
