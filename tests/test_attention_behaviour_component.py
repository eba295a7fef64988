"""attention_behaviour as a component over real Zenoh: one router, the component in a thread of
this process (its own client session); the test plays GEO (its ``head_target`` port and a
``visible_to`` service answering as interfaces/components.py declares it) and the mocap client,
and reads the ``behaviour`` port as head_ctrl does (modules/head_ctrl/selector.py)."""

from __future__ import annotations

import argparse
import json
import threading
import time

import pytest
import rerun as rr
import zenoh
from shared_attention.interfaces import keys
from shared_attention.interfaces.codec import decode, encode
from shared_attention.interfaces.messages import BehaviourState, HeadPose, HeadTarget, Pose
from shared_attention.modules.attention_behaviour.component import FACE_PERIOD_S, HEARTBEAT_S, AttentionBehaviour
from shared_attention.runtime.clock import Clock
from shared_attention.runtime.zenoh_session import client_config, free_tcp_port, router_config
from shared_attention.scene.scenario import load_knowledge

from tests.waiting import wait_until

KNOWLEDGE = load_knowledge("face_to_face")
CUP = (0.80, -0.30, 0.795)
FACE = (1.62, 0.0, 1.22)


class Rig:
    def __init__(self) -> None:
        endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
        self.router = zenoh.open(router_config(endpoint))
        self.me = zenoh.open(client_config(endpoint))
        args = argparse.Namespace(
            scenario="face_to_face",
            run_dir=None,
            seed=0,
            follow="latest",
            eye_contact_s=0.8,
            stale_s=0.5,
            rest_point=None,
        )
        self.shell = AttentionBehaviour(
            args,
            zenoh.open(client_config(endpoint)),
            KNOWLEDGE,
            Clock.from_env(),
            rr.RecordingStream("test_attention_behaviour", default_enabled=False),
        )
        self.lock = threading.Lock()
        self.states: list[BehaviourState] = []
        self.visible_answer: dict = {}
        self.sub = self.me.declare_subscriber(keys.port_key("attention_behaviour", "behaviour"), self._on_state)
        self.pub_att = self.me.declare_publisher(keys.port_key("geo", "head_target"))
        # the faces as mocap_client sends them to this component: its head poses at 10 Hz
        self.pub_head = self.me.declare_publisher(keys.port_key("mocap_client", "faces"))
        self.geo = self.me.declare_queryable(keys.service_key("geo", "visible_to"), self._visible_to)
        self.stop = threading.Event()
        self.threads = [
            threading.Thread(target=self.shell.serve, daemon=True),
            threading.Thread(target=self._faces, daemon=True),
        ]
        for t in self.threads:
            t.start()

    def _visible_to(self, q: zenoh.Query) -> None:
        args = json.loads(q.payload.to_bytes()) if q.payload is not None else {}
        ans = dict(self.visible_answer, person=args.get("person"), object=args.get("object"))
        q.reply(q.key_expr, json.dumps({"result": ans}).encode())

    def _on_state(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.states.append(decode(sample.payload.to_bytes(), BehaviourState))

    def _faces(self) -> None:
        while not self.stop.wait(0.1):
            self.pub_head.put(
                encode(
                    HeadPose(
                        stamp_ns=time.time_ns(),
                        person="alice",
                        T_world_head=Pose((1.55, 0.0, 1.2), (0, 0, 1, 0)),
                        gaze_origin_m=FACE,
                        gaze_dir=(-1, 0, 0),
                        rms_mm=1.0,
                        markers_used=5,
                        source="mocap_client",
                    )
                ),
                attachment=b"mocap_client",
            )

    def attended(self, name: str, p=CUP, person: str = "alice") -> int:
        stamp = time.time_ns()
        self.pub_att.put(
            encode(
                HeadTarget(
                    stamp_ns=stamp,
                    person=person,
                    element_id=3 if name else -1,
                    name=name,
                    p_world=p,
                    valid=bool(name),
                    source="geo",
                )
            ),
            attachment=b"geo",
        )
        return stamp

    def call(self, service: str, **args):
        replies = list(
            self.me.get(
                keys.service_key("attention_behaviour", service), payload=json.dumps(args).encode(), timeout=5.0
            )
        )
        assert replies, f"no reply from {service}"
        r = replies[0]
        if r.ok is None:
            return {"error": json.loads(r.err.payload.to_bytes())}
        return json.loads(r.ok.payload.to_bytes())["result"]

    def wait_activity(self, activity_id: int, timeout_s: float) -> dict:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            st = self.call("activity_status", activity_id=activity_id)
            if st["status"] != "running":
                return st
            time.sleep(0.02)
        raise AssertionError("activity did not end")

    def close(self) -> None:
        self.stop.set()
        self.shell.stopping.set()
        self.threads[0].join(5)
        for x in (self.sub, self.geo, self.pub_att, self.pub_head):
            x.undeclare()
        self.me.close()
        self.router.close()


@pytest.fixture(scope="module")
def rig():
    r = Rig()
    try:
        key = keys.service_key("attention_behaviour", "behaviour")
        assert wait_until(lambda: any(x.ok is not None for x in r.me.get(key, timeout=0.5)), 20.0)
        yield r
    finally:
        r.close()


def _latest(rig: Rig) -> BehaviourState | None:
    with rig.lock:
        return rig.states[-1] if rig.states else None


def _aims_at(rig: Rig, target: str) -> bool:
    t = _latest(rig)
    return t is not None and t.aim and t.target == target


def test_follow_selects_geo_target_of_the_person_and_carries_no_point(rig):
    rig.attended("cup")
    assert wait_until(lambda: (t := _latest(rig)) is not None and t.behaviour == "follow", 3.0)
    t = _latest(rig)
    assert t.person == "alice" and not t.aim and t.target == "cup"  # head_ctrl takes GEO's own target
    assert rig.call("behaviour")["behaviour"] == "follow"
    with rig.lock:
        n = len(rig.states)
    time.sleep(1.0)
    with rig.lock:
        got = rig.states[n:]
    gaps_s = [(b.sent_ns - a.sent_ns) * 1e-9 for a, b in zip(got, got[1:], strict=False)]
    # an unchanged state goes out as heartbeats (10 Hz), not every 30 Hz cycle, and head_ctrl's
    # selector (fresh for 0.5 s) never goes stale
    assert 3 <= len(got) <= 20 and max(gaps_s) < 0.5, gaps_s


def test_bad_follow_policy_is_refused_and_a_good_one_taken(rig):
    assert "error" in rig.call("follow", value="person:zoe")
    assert rig.call("follow", value="person:alice") == "person:alice"
    assert rig.call("follow") == "person:alice"
    rig.call("follow", value="latest")


def test_direct_attention_not_visible_fails_at_once_with_the_reason(rig):
    rig.visible_answer = {
        "visible": False,
        "watch": 0.1,
        "reason": "hidden_by: toolbox",
        "hidden_by": "toolbox",
        "p_object": list(CUP),
        "suggestion": {"p_world": [0.7, -0.2, 0.795], "tried": 3, "on": "table"},
    }
    t0 = time.monotonic()
    act = rig.call("direct_attention", person="alice", object="cup", timeout_s=5.0)
    st = rig.wait_activity(act["activity_id"], 5.0)
    assert time.monotonic() - t0 < 2.0
    res = st["result"]
    assert res["outcome"] == "not_visible" and res["reason"] == "hidden_by: toolbox"
    assert res["suggestion"]["p_world"] == [0.7, -0.2, 0.795]


def test_direct_attention_eye_contact_then_the_object_then_joint_attention(rig):
    rig.visible_answer = {
        "visible": True,
        "watch": 0.9,
        "reason": "",
        "hidden_by": "",
        "p_object": list(CUP),
        "suggestion": None,
    }
    rig.attended("")  # alice attends nothing
    act = rig.call("direct_attention", person="alice", object="cup", timeout_s=5.0)
    assert wait_until(lambda: (t := _latest(rig)) is not None and t.aim and tuple(t.p_world) == FACE, 0.6)
    assert _latest(rig).behaviour == "direct" and rig.call("behaviour")["phase"] == "eye_contact"
    # no joint state here: the head never reports being on the face, so eye contact ends after the
    # turn limit and the eye contact time (1.5 + 0.8 s)
    assert not wait_until(lambda: _aims_at(rig, "cup"), 1.8)
    assert wait_until(lambda: _aims_at(rig, "cup"), 1.5)
    assert tuple(_latest(rig).p_world) == CUP
    time.sleep(0.2)
    rig.attended("cup")  # GEO reports alice on the cup
    st = rig.wait_activity(act["activity_id"], 3.0)
    res = st["result"]
    assert res["outcome"] == "succeeded" and not res["gaze_on_object"]
    assert 2.3 <= res["time_to_joint_attention_s"] == res["total_s"] <= 4.0
    sw = rig.call("behaviour")["switches"]
    assert any(s["to"] == "direct" and s["phase"] == "eye_contact" for s in sw)
    assert any(s["to"] == "direct" and s["phase"] == "object" for s in sw)
    assert wait_until(lambda: (t := _latest(rig)) is not None and t.behaviour == "follow" and not t.aim, 1.0)


def test_direct_attention_times_out(rig):
    rig.attended("")
    act = rig.call("direct_attention", person="alice", object="cup", timeout_s=1.0)
    res = rig.wait_activity(act["activity_id"], 4.0)["result"]
    assert res["outcome"] == "timeout" and res["time_to_joint_attention_s"] is None
    act = rig.call("direct_attention", person="zoe", object="cup")
    st = rig.wait_activity(act["activity_id"], 2.0)
    assert st["status"] == "failed" and "unknown person 'zoe'" in st["error"]


def test_an_attention_on_the_same_target_waits_for_the_arbitration_a_new_one_switches_at_once(rig, monkeypatch):
    me = threading.get_ident()
    steps_here: list[int] = []
    step = rig.shell._step

    def counted(now_ns):
        if threading.get_ident() == me:
            steps_here.append(now_ns)
        return step(now_ns)

    monkeypatch.setattr(rig.shell, "_step", counted)

    def attend(name: str, p=CUP) -> int:
        stamp = time.time_ns()
        ht = HeadTarget(stamp_ns=stamp, person="alice", element_id=3, name=name, p_world=p, source="geo")
        rig.shell.on_attended(ht)
        return stamp

    attend("cup")
    assert rig.shell.arbiter.current.target == "cup" and steps_here  # arbitrated in the callback
    n = len(steps_here)
    stamp = attend("cup", p=(0.81, -0.30, 0.795))
    assert len(steps_here) == n  # the same target, fresh: no arbitration in the callback
    # the newest is the arbiter's at its next cycle (a heartbeat at the latest)
    assert wait_until(lambda: rig.shell.arbiter.observed["alice"].stamp_ns == stamp, 2.0)
    assert rig.shell.arbiter.observed["alice"].p_world[0] == 0.81
    attend("toolbox", p=(0.78, 0.30, 0.81))
    assert len(steps_here) == n + 1 and rig.shell.arbiter.current.target == "toolbox"  # a switch at once


def test_eye_contact_takes_the_face_at_the_heartbeat_and_direct_cycles_every_period(rig):
    rig.attended("robot", p=FACE)
    assert wait_until(lambda: _aims_at(rig, "alice") and rig.shell.arbiter.current.behaviour == "eye_contact", 3.0)
    cycles = rig.shell.cycles
    time.sleep(1.0)
    rate = rig.shell.cycles - cycles  # cycles a second in eye contact: the heartbeat's, not the task's 30
    assert 5 <= rate <= 1.0 / HEARTBEAT_S + 3, rate
    rest = rig.shell.idle_arbitrate()
    assert rest is not None and 0.0 <= rest <= FACE_PERIOD_S / rig.shell.clock.scale + 0.01
    with rig.shell.lock:  # directing attention runs its timers every period
        rig.shell.arbiter.start_direct("alice", "cup", CUP, rig.shell.clock.now_ns())
    try:
        assert rig.shell.idle_arbitrate() is None
    finally:
        with rig.shell.lock:
            rig.shell.arbiter.direct = None
    rig.attended("cup")  # back to following the cup for the tests after
    assert wait_until(lambda: rig.shell.arbiter.current.behaviour == "follow", 3.0)
