"""head_ctrl as a component over real Zenoh, against the simulator's neck plant run by the test.

One router, the component in a thread of this process (its own client session), and a "robot"
here: it subscribes to the joint commands, steps ``sim.neck.NeckPlant`` at 100 Hz and publishes
the joint state. GEO's head target is published by the test.
"""

from __future__ import annotations

import argparse
import json
import re
import threading
import time

import numpy as np
import pytest
import rerun as rr
import zenoh
from shared_attention.interfaces import keys
from shared_attention.interfaces.codec import decode, encode
from shared_attention.interfaces.messages import HeadTarget, JointCommand, JointState
from shared_attention.modules.head_ctrl.component import HeadCtrl
from shared_attention.runtime.clock import Clock
from shared_attention.runtime.zenoh_session import client_config, free_tcp_port, router_config
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import invert, transform_points
from shared_attention.sim.neck import NeckPlant

from tests.waiting import wait_until

pytestmark = pytest.mark.system

KNOWLEDGE = load_knowledge("face_to_face")
ROBOT = KNOWLEDGE.robot


class Rig:
    def __init__(self) -> None:
        endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
        self.router = zenoh.open(router_config(endpoint))
        self.me = zenoh.open(client_config(endpoint))
        args = argparse.Namespace(scenario="face_to_face", run_dir=None, seed=0, view="view", tolerance_deg=0.2)
        self.shell = HeadCtrl(
            args,
            zenoh.open(client_config(endpoint)),
            KNOWLEDGE,
            Clock.from_env(),
            rr.RecordingStream("test_head_ctrl", default_enabled=False),
        )
        self.plant = NeckPlant(ROBOT.limits, 0.0, np.radians(32.0))
        self.lock = threading.Lock()
        self.commands = 0
        self.stop = threading.Event()
        self.sub = self.me.declare_subscriber(keys.port_key("head_ctrl", "joint_command"), self._on_command)
        self.pub_js = self.me.declare_publisher(keys.port_key("sim", "joint_state"))
        self.pub_ht = self.me.declare_publisher(keys.port_key("geo", "head_target"))
        self.threads = [
            threading.Thread(target=self.shell.serve, daemon=True),
            threading.Thread(target=self._robot, daemon=True),
        ]
        for t in self.threads:
            t.start()

    def _on_command(self, sample: zenoh.Sample) -> None:
        cmd = decode(sample.payload.to_bytes(), JointCommand)
        with self.lock:
            self.plant.command(cmd.names, cmd.position_rad, cmd.velocity_rad_s)
            self.commands += 1

    def _robot(self) -> None:
        seq = 0
        while not self.stop.wait(0.01):
            with self.lock:
                self.plant.step(0.01)
                q, v = self.plant.q.tolist(), self.plant.v.tolist()
            seq += 1
            self.pub_js.put(
                encode(
                    JointState(
                        stamp_ns=time.time_ns(),
                        seq=seq,
                        source="sim",
                        names=["pan", "tilt"],
                        position_rad=q,
                        velocity_rad_s=v,
                    )
                )
            )

    def q(self) -> np.ndarray:
        with self.lock:
            return self.plant.q.copy()

    def call(self, service: str, **args):
        replies = list(
            self.me.get(keys.service_key("head_ctrl", service), payload=json.dumps(args).encode(), timeout=5.0)
        )
        assert replies, f"no reply from {service}"
        r = replies[0]
        if r.ok is not None:
            return json.loads(r.ok.payload.to_bytes())["result"]
        raise RuntimeError(json.loads(r.err.payload.to_bytes())["message"])

    def pixel_error(self, p_world) -> float:
        aim = self.shell.ctrl.aim
        T = ROBOT.T_world_head(*self.q()) @ aim.camera.T_head_camera
        uv = aim.camera.project(transform_points(invert(T), np.asarray(p_world)))[0]
        return float(np.linalg.norm(uv - [319.5, 239.5]))

    def at_rest(self, window_s: float = 0.2) -> bool:
        """The plant moved less than 1e-7 rad over ``window_s``: its last creep has ended."""
        q0 = self.q()
        time.sleep(window_s)
        return float(np.abs(self.q() - q0).max()) < 1e-7

    def close(self) -> None:
        self.stop.set()
        self.shell.stopping.set()
        for t in self.threads:
            t.join(5.0)
        self.shell.session.close()
        self.me.close()
        self.router.close()


@pytest.fixture
def rig(monkeypatch):
    monkeypatch.setenv("SA_NAMESPACE", f"hc{time.time_ns() % 10**9}")
    r = Rig()
    assert wait_until(lambda: r.commands > 5, 5.0), "no joint commands"
    yield r
    r.close()


def test_follows_geo_head_target_and_centres_it_then_ignores_bad_ones(rig: Rig) -> None:
    target = [0.78, 0.30, 0.81]
    rig.pub_ht.put(
        encode(
            HeadTarget(
                stamp_ns=time.time_ns(),
                seq=1,
                source="geo",
                person="alice",
                element_id=1,
                name="toolbox",
                p_world=tuple(target),
            )
        )
    )
    assert wait_until(lambda: rig.pixel_error(target) < 2.0, 5.0), rig.pixel_error(target)
    wait_until(rig.at_rest, 3.0, "the plant's last creep to end")
    q0 = rig.q()
    # a NaN target (rejected at the port) and one at the camera (rejected by the codel)
    nan = encode(
        HeadTarget(
            stamp_ns=time.time_ns(),
            seq=2,
            source="geo",
            person="alice",
            element_id=1,
            name="toolbox",
            p_world=(0.7, 0.0, 0.8),
        )
    ).replace(np.float64(0.7).tobytes()[::-1], np.float64(np.nan).tobytes()[::-1])
    rig.pub_ht.put(nan)
    p_cam = tuple(ROBOT.T_world_view(*q0)[:3, 3].tolist())
    rig.pub_ht.put(
        encode(
            HeadTarget(
                stamp_ns=time.time_ns(),
                seq=3,
                source="geo",
                person="alice",
                element_id=1,
                name="toolbox",
                p_world=p_cam,
            )
        )
    )
    time.sleep(0.5)
    assert np.abs(rig.q() - q0).max() < 1e-6  # the head held still
    ports = {p.name: p for p in rig.shell.state().ports}
    assert ports["head_target"].rejected >= 1


def test_look_at_activity_reports_done_and_clamped(rig: Rig) -> None:
    started = rig.call("look_at", point=[0.8, -0.3, 0.795])
    act = started["activity_id"]
    assert wait_until(lambda: rig.call("activity_status", activity_id=act)["status"] != "running", 5.0)
    st = rig.call("activity_status", activity_id=act)
    assert st["status"] == "done" and st["result"]["error_deg"] < 0.2 and not st["result"]["clamped"]
    assert rig.pixel_error([0.8, -0.3, 0.795]) < 2.0
    behind = rig.call("look_at", point=[-1.5, 0.0, 1.3])["activity_id"]
    assert wait_until(lambda: rig.call("activity_status", activity_id=behind)["status"] != "running", 5.0)
    st = rig.call("activity_status", activity_id=behind)
    assert st["status"] == "done" and st["result"]["clamped"]
    assert "outside the limits" in st["result"]["reason"]
    assert ROBOT.limits.contains(*rig.q(), tol=1e-9)
    wait_until(rig.at_rest, 3.0, "the plant's last creep to end (done means within tolerance)")
    q0 = rig.q()
    # refused at the call by the contract (types, finite values) ...
    for bad, words in (
        ([0.1, "x", 0.2], "element 1 (y) is a string"),
        ([float("nan"), 0.0, 0.8], "not finite"),
        ([1.0, 0.0], "has 2 elements, not 3"),
    ):
        with pytest.raises(RuntimeError, match=re.escape(words)):
            rig.call("look_at", point=bad)
    # ... or by the activity, for what depends on where the head is
    a = rig.call("look_at", point=list(ROBOT.T_world_view(*q0)[:3, 3]))["activity_id"]
    assert wait_until(lambda a=a: rig.call("activity_status", activity_id=a)["status"] != "running", 2.0)
    st = rig.call("activity_status", activity_id=a)
    assert st["status"] == "failed" and "from the view camera" in st["error"]
    time.sleep(0.3)
    assert np.abs(rig.q() - q0).max() < 1e-4  # the head held still


def test_limits_stop_and_follow_services(rig: Rig) -> None:
    lim = rig.call("limits")
    assert lim["pan_deg"] == pytest.approx([-45.0, 45.0])
    lim = rig.call("limits", value={"velocity_rad_s": 0.5})
    assert lim["velocity_rad_s"] == 0.5
    with pytest.raises(RuntimeError, match="hardware"):
        rig.call("limits", value={"velocity_rad_s": 9.0})
    with pytest.raises(RuntimeError, match=r"value\.speed=1\.0: unknown argument"):
        rig.call("limits", value={"speed": 1.0})
    q_start = rig.q()
    rig.call("look_at", point=[0.8, 0.5, 0.8])
    wait_until(lambda: np.abs(rig.q() - q_start).max() > 0.02, 3.0, "the head to start towards the target")
    assert rig.call("stop")["mode"] == "hold"
    wait_until(rig.at_rest, 3.0, "the head to come to rest after stop")
    q_stop = rig.q()
    time.sleep(0.3)
    assert np.abs(rig.q() - q_stop).max() < 1e-4  # stopped, short of the target
    assert rig.pixel_error([0.8, 0.5, 0.8]) > 10.0
    assert rig.call("follow")["mode"] == "follow"
