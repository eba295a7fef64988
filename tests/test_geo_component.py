"""GEO as a real process over Zenoh: the true head pose of face_to_face looking at the toolbox,
the true object poses and the joint state in on its in ports' keys; Attention, HeadTarget and
the attributes out; NaN and garbage payloads counted as rejected."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
from shared_attention.interfaces import keys
from shared_attention.interfaces.codec import encode
from shared_attention.interfaces.components import GEO
from shared_attention.interfaces.messages import (
    Attention,
    HeadPose,
    HeadTarget,
    JointState,
    ObjectPose,
    ObjectPoses,
    Pose,
)
from shared_attention.runtime.client import Client, ServiceCallError
from shared_attention.scene.transforms import pose_from_T, transform_points
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.world import load_scenario

from tests.component_launch import launched_component
from tests.waiting import wait_until

pytestmark = pytest.mark.timeout(120)


def in_key(port: str) -> str:
    return keys.port_key(*GEO.input(port).default_source.split("/"))


@pytest.fixture(scope="module")
def world():
    sc = load_scenario("face_to_face")
    player = WorldPlayer(sc.knowledge, sc.world)
    t = next(t for t in np.arange(2.0, 7.0, 0.1) if (s := player.state(t)).looking_at == "toolbox" and not s.shifting)
    return sc, player.state(t + 0.5)


def head_pose(sc, state, stamp_ns: int) -> HeadPose:
    person = sc.knowledge.person(state.person)
    T = state.T_world_head
    p, q = pose_from_T(T)
    eyes = person.eyes_world(T)
    return HeadPose(
        stamp_ns=stamp_ns,
        person=state.person,
        T_world_head=Pose(p, q),
        gaze_origin_m=tuple(float(x) for x in eyes),
        gaze_dir=tuple(float(x) for x in T[:3, 0]),
        rms_mm=0.5,
        markers_used=5,
    )


def object_poses(sc, state, stamp_ns: int) -> ObjectPoses:
    out = []
    for o in sc.knowledge.objects:
        p, q = pose_from_T(state.T_world_objects[o.name])
        out.append(
            ObjectPose(
                object_id=o.object_id,
                name=o.name,
                T_world_object=Pose(p, q),
                last_seen_ns=stamp_ns,
                confidence=1.0,
                tags_seen=1,
            )
        )
    return ObjectPoses(stamp_ns=stamp_ns, objects=out)


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    yield from launched_component("geo", tmp_path_factory.mktemp("geo_run"))


class Feeder:
    """Publishes the head pose (60 Hz, a fresh stamp each time) and the objects (15 Hz) like the
    upstream components would, in a thread, until stopped; remembers every head stamp sent."""

    def __init__(self, client: Client, sc, state):
        self.client, self.sc, self.state = client, sc, state
        self.stamps: list[int] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> Feeder:
        w = self.sc.world
        js = JointState(
            stamp_ns=time.time_ns(),
            names=["pan", "tilt"],
            position_rad=[w.pan_rad, w.tilt_rad],
            velocity_rad_s=[0.0, 0.0],
        )
        self.client.put_raw(in_key("joint_state"), encode(js))
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(2.0)

    def _run(self) -> None:
        i = 0
        while not self.stop.is_set():
            stamp = time.time_ns()
            if i % 4 == 0:
                self.client.put_raw(in_key("objects"), encode(object_poses(self.sc, self.state, stamp)))
            self.stamps.append(stamp)
            self.client.put_raw(in_key("head_pose"), encode(head_pose(self.sc, self.state, stamp)))
            i += 1
            self.stop.wait(1 / 60)


def port_rejects(client: Client, port: str) -> int:
    st = client.state("geo")
    return next(p.rejected for p in st.ports if p.name == port) if st else -1


def test_attention_and_head_target_on_the_toolbox(system, world) -> None:
    lc, client = system
    sc, state = world
    dwell_s = client.call("geo", "dwell_s")
    attention = client.collect("geo", "attention", Attention)
    targets = client.collect("geo", "head_target", HeadTarget)
    time.sleep(0.3)
    with Feeder(client, sc, state) as feed:
        t0 = time.monotonic()
        assert wait_until(lambda: any(a.name == "toolbox" for a in list(attention)), 15.0), [a.name for a in attention][
            -5:
        ]
        t_attended = time.monotonic() - t0
        assert wait_until(lambda: any(t.valid and t.name == "toolbox" for t in list(targets)), 5.0)
        sent = set(feed.stamps)
    assert t_attended >= dwell_s  # not before the dwell time
    first = next(i for i, a in enumerate(attention) if a.name == "toolbox")
    assert all(a.name == "" for a in attention[:first])  # nothing else was attended before
    a = attention[first]
    assert a.person == state.person and a.element_id >= 0 and not a.input_stale
    toolbox = sc.knowledge.object("toolbox")
    cog = transform_points(state.T_world_objects["toolbox"], toolbox.p_object_cog)
    valid = [t for t in targets if t.valid]
    assert valid and all(t.name == "toolbox" for t in valid)
    for t in valid:
        assert t.stamp_ns in sent  # stamped with the head pose that caused it
        assert np.linalg.norm(np.array(t.p_world) - cog) < 0.02, (t.p_world, cog)
    assert a.stamp_ns in sent


def test_mu_attribute_validates(system) -> None:
    lc, client = system
    mu = client.call("geo", "mu")
    assert 0.0 < mu <= 1.0
    try:
        assert client.call("geo", "mu", {"value": 0.7}) == pytest.approx(0.7)
        assert client.call("geo", "mu") == pytest.approx(0.7)
        for bad in (2, 0, -0.5, "high", True):
            with pytest.raises(ServiceCallError) as e:
                client.call("geo", "mu", {"value": bad})
            assert e.value.kind == "invalid", bad
        assert client.call("geo", "mu") == pytest.approx(0.7)
    finally:
        client.call("geo", "mu", {"value": mu})


def test_nan_and_garbage_are_counted_as_rejected(system, world) -> None:
    lc, client = system
    sc, state = world
    before = {p: port_rejects(client, p) for p in ("head_pose", "objects")}
    stamp = time.time_ns()
    good = head_pose(sc, state, stamp)
    nan_pose = encode(good).replace(np.float64(good.rms_mm).tobytes()[::-1], np.float64(math.nan).tobytes()[::-1])
    assert nan_pose != encode(good)  # the rms_mm double (big-endian in MessagePack) was replaced
    client.put_raw(in_key("head_pose"), nan_pose)
    client.put_raw(in_key("head_pose"), b"\x00\xffnot msgpack")
    client.put_raw(in_key("objects"), encode(good))  # a HeadPose on the objects port: wrong schema
    assert wait_until(
        lambda: (
            port_rejects(client, "head_pose") >= before["head_pose"] + 2
            and port_rejects(client, "objects") >= before["objects"] + 1
        ),
        5.0,
    )
    assert lc.children["geo"].starts == 1 and client.call("geo", "mu") > 0  # alive and answering


def test_visible_to_is_answered_by_the_place_task_while_the_cycles_go_on(system, world) -> None:
    lc, client = system
    sc, state = world
    targets = client.collect("geo", "head_target", HeadTarget)
    with Feeder(client, sc, state):
        assert wait_until(lambda: len(targets) > 3, 10.0)
        n0 = len(targets)
        r = client.call("geo", "visible_to", {"person": state.person, "object": "cup"}, timeout_s=20.0)
        n1 = len(targets)
        with pytest.raises(ServiceCallError) as e:  # a GeoInputError in the task is a clean error reply
            client.call("geo", "visible_to", {"person": "zoe", "object": "cup"}, timeout_s=20.0)
        assert wait_until(lambda: len(targets) > n1 + 3, 5.0)  # GEO's cycles went on
    assert r["person"] == state.person and r["object"] == "cup" and isinstance(r["visible"], bool)
    assert r["answer_s"] >= 0 and n1 >= n0
    assert e.value.kind == "invalid" and "unknown person 'zoe'" in e.value.message
    st = client.state("geo")
    assert any(t.name == "place" for t in st.tasks)
