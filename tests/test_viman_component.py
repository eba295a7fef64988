"""ViMan as a real process over Zenoh: rendered face_to_face stereo pairs and joint states in on
its in ports' keys, tracked object poses out; the ``detector`` attribute; malformed images."""

from __future__ import annotations

import time

import msgspec
import numpy as np
import pytest
from shared_attention.interfaces import keys
from shared_attention.interfaces.codec import encode
from shared_attention.interfaces.components import VIMAN
from shared_attention.interfaces.messages import CameraInfo, Image, JointState, ObjectPoses, Pose, StereoImages
from shared_attention.runtime.client import Client, ServiceCallError
from shared_attention.scene.transforms import T_from_pose, pose_from_T
from shared_attention.sim.camera_render import StereoRenderer
from shared_attention.sim.world import load_scenario

from tests.component_launch import launched_component
from tests.waiting import wait_until

pytestmark = pytest.mark.timeout(120)

STEREO_KEY = keys.port_key(*VIMAN.input("stereo").default_source.split("/"))
#: the test's own joint states: the router passes the simulator's at <= 55 Hz, and a burst of them
#: from one put after another would lose all but the first
JOINT_SOURCE = "viman_test/joint_state"
JOINT_KEY = keys.port_key(*JOINT_SOURCE.split("/"))
MS = 1_000_000


def camera_info(name: str, cam) -> CameraInfo:
    p, q = pose_from_T(cam.T_head_camera)
    return CameraInfo(
        camera=name,
        width=cam.width,
        height=cam.height,
        K=tuple(float(x) for x in cam.K.ravel()),
        D=[0.0] * 5,
        T_head_camera=Pose(p, q),
    )


def image(name: str, a: np.ndarray) -> Image:
    return Image(camera=name, width=a.shape[1], height=a.shape[0], encoding="rgb8", data=a.tobytes())


@pytest.fixture(scope="module")
def pair():
    """The scenario and one stereo message at the initial neck angles (stamp set per use)."""
    sc = load_scenario("face_to_face")
    k, w = sc.knowledge, sc.world
    left, right = StereoRenderer(k, noise_sigma=2.0, blur_px=0.6, seed=3).render_stereo(
        w.T_world_objects, w.pan_rad, w.tilt_rad
    )
    cams = k.robot.cameras
    msg = StereoImages(
        left=image("left", left),
        right=image("right", right),
        left_info=camera_info("left", cams["left"]),
        right_info=camera_info("right", cams["right"]),
    )
    return sc, msg


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    yield from launched_component(
        "viman", tmp_path_factory.mktemp("viman_run"), ["--connect", f"joint_state={JOINT_SOURCE}"]
    )


def send(client: Client, sc, msg: StereoImages, stamp_ns: int, joints: bool = True) -> None:
    """Joint states around ``stamp_ns`` (every 10 ms of stamps, initial neck angles), then the stereo pair."""
    w = sc.world
    if joints:
        for dt in range(-50, 60, 10):
            js = JointState(
                stamp_ns=stamp_ns + dt * MS,
                names=["pan", "tilt"],
                position_rad=[w.pan_rad, w.tilt_rad],
                velocity_rad_s=[0.0, 0.0],
            )
            client.put_raw(JOINT_KEY, encode(js), source="sim")  # standing in for the simulator
        time.sleep(0.05)  # the joint states are queued before the image wakes the detect task
    client.put_raw(STEREO_KEY, encode(msgspec.structs.replace(msg, stamp_ns=stamp_ns)), source="sim")


def stereo_rejects(client: Client) -> int:
    st = client.state("viman")
    return next(p.rejected for p in st.ports if p.name == "stereo") if st else -1


def test_objects_within_1cm_of_the_truth(system, pair) -> None:
    lc, client = system
    sc, msg = pair
    got = client.collect("viman", "objects", ObjectPoses)
    time.sleep(0.3)
    stamp = time.time_ns()
    send(client, sc, msg, stamp)
    assert wait_until(lambda: any(m.stamp_ns == stamp for m in list(got)), 20.0), "no ObjectPoses"
    out = next(m for m in got if m.stamp_ns == stamp)
    assert out.source == "viman" and out.unknown_tags == 0
    assert {o.name for o in out.objects} == {"toolbox", "small_box", "cup"}
    for o in out.objects:
        T = T_from_pose(o.T_world_object.position_m, o.T_world_object.quat_xyzw)
        err_m = np.linalg.norm(T[:3, 3] - sc.world.T_world_objects[o.name][:3, 3])
        assert err_m < 0.01, (o.name, err_m)
        assert o.last_seen_ns == stamp and o.tags_seen >= 1 and o.confidence > 0.3
    listed = client.call("viman", "objects")
    assert {o["name"] for o in listed} == {"toolbox", "small_box", "cup"}


def test_detector_attribute_validates(system) -> None:
    lc, client = system
    now = client.call("viman", "detector")
    assert now["family"] == "tag36h11" and now["decimate"] == 1.0
    try:
        assert client.call("viman", "detector", {"decimate": 2.0})["decimate"] == 2.0
        assert client.call("viman", "detector")["decimate"] == 2.0
        for bad in ({"decimate": 0.5}, {"family": "tag99"}, {"sigma": -1.0}, {"decimate": "fast"}):
            with pytest.raises(ServiceCallError) as e:
                client.call("viman", "detector", bad)
            assert e.value.kind == "invalid", bad
        with pytest.raises(ServiceCallError) as e:
            client.call("viman", "detector", {"colour": "red"})
        assert e.value.kind == "invalid" and "colour" in e.value.message
        assert client.call("viman", "detector")["decimate"] == 2.0  # unchanged by the refused calls
    finally:
        client.call("viman", "detector", {"decimate": 1.0})


def test_malformed_images_are_rejected_and_it_keeps_publishing(system, pair) -> None:
    lc, client = system
    sc, msg = pair
    got = client.collect("viman", "objects", ObjectPoses)
    time.sleep(0.3)
    before = stereo_rejects(client)
    rep = msgspec.structs.replace
    base = time.time_ns()
    small = np.zeros((240, 320, 3), np.uint8)
    bad = [
        rep(msg, left=rep(msg.left, data=msg.left.data[:1000])),  # truncated: refused by the codec
        rep(msg, right=rep(msg.right, encoding="yuv422")),  # unknown encoding: codec
        rep(msg, left=image("left", small)),  # image size differs from its calibration: viman
        rep(msg, left_info=rep(msg.left_info, K=(0.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0))),  # fx 0
    ]
    for i, m in enumerate(bad):
        send(client, sc, m, base + i * 200 * MS)
        time.sleep(0.1)
    send(client, sc, msg, base + 10_000 * MS, joints=False)  # no joint state at the image's time
    time.sleep(0.2)
    client.put_raw(STEREO_KEY, b"\x93garbage")
    assert wait_until(lambda: stereo_rejects(client) >= before + len(bad) + 2, 10.0), stereo_rejects(client)
    assert not any(m.stamp_ns >= base for m in list(got))  # nothing published for a bad pair
    good = base + 20_000 * MS
    send(client, sc, msg, good)
    assert wait_until(lambda: any(m.stamp_ns == good for m in list(got)), 20.0), "stopped publishing"
    assert len(next(m for m in got if m.stamp_ns == good).objects) == 3
    assert lc.pids().get("viman") and lc.children["viman"].starts == 1  # never restarted
