"""The simulator's ROS4HRI faces (``sim --as ros2-robot --hri-faces``), decoded with rosbags' own store and
upstream's IdsList definition (not our decoder): REP-155 collocation of ``face_``/``gaze_``, faces only in
a camera's view, ids as tracks; and the round trip through the tf buffer and ros4hri_persons' matcher to
the true heads. A stand-in session takes the puts: no processes."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
import zenoh.ext
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from shared_attention.modules.ros4hri_persons.faces import Face, FaceMatcher
from shared_attention.runtime import ros2_wire as wire
from shared_attention.scene.rep155 import face_from_head
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.tf_buffer import TfBuffer
from shared_attention.scene.transforms import T_from_pose, make_T, rot_z
from shared_attention.sim.hri_faces import HriFacePublisher, HriFaces, in_view

ROOT = Path(__file__).resolve().parents[1]
STAMP_NS = 1_700_000_000_000_000_000


def rosbags_store():
    """rosbags' Jazzy store plus upstream's hri_msgs/IdsList, read from the package's .msg file."""
    store = get_typestore(Stores.ROS2_JAZZY)
    text = (ROOT / "modules/ros2/msg/hri_msgs/msg/IdsList.msg").read_text()
    store.register(get_types_from_msg(text, "hri_msgs/msg/IdsList"))
    return store


class _Handle:
    def undeclare(self) -> None:
        pass


class CaptureSession:
    """Takes every put: ``puts`` holds (key, payload) in order."""

    def __init__(self):
        self.puts: list[tuple[str, bytes]] = []
        self.info = argparse.Namespace(zid=lambda: "0123456789abcdef0123456789abcdef")

    def liveliness(self):
        return argparse.Namespace(declare_token=lambda t: _Handle())

    def declare_publisher(self, key: str):
        session = self

        class Pub(_Handle):
            def put(self, payload: bytes, attachment: bytes | None = None) -> None:
                session.puts.append((key, bytes(payload)))

        return Pub()


@pytest.fixture
def published(monkeypatch):
    """One instant of two_people's faces as the simulator puts them, decoded with rosbags."""
    monkeypatch.setattr(zenoh.ext, "declare_advanced_publisher", lambda s, key, **kw: s.declare_publisher(key))
    k = load_knowledge("two_people")
    session = CaptureSession()
    node = wire.RosNode(session, 0, "robot", lambda: STAMP_NS)
    pub = HriFacePublisher(node, k, lambda: STAMP_NS, seed=3)
    heads = {p.name: p.T_world_head_nominal() for p in k.persons}
    pan, tilt = 0.05, 0.45
    pub.publish(STAMP_NS, heads, pan, tilt)
    store = rosbags_store()
    decoded = []
    for key, payload in session.puts:
        _domain, *topic, dds, rihs = key.split("/")
        typename = {"tf2_msgs::msg::dds_::TFMessage_": "tf2_msgs/msg/TFMessage"}.get(dds, "hri_msgs/msg/IdsList")
        assert rihs == store.hash_rihs01(typename), key  # the key names the type rosbags hashes
        decoded.append(("/" + "/".join(topic), store.deserialize_cdr(payload, typename)))
    return k, heads, (pan, tilt), decoded


def _tree(decoded) -> dict[str, tuple[str, np.ndarray, int]]:
    out = {}
    for topic, msg in decoded:
        if topic in ("/tf", "/tf_static"):
            for t in msg.transforms:
                tr, q = t.transform.translation, t.transform.rotation
                T = T_from_pose((tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w))
                out[t.child_frame_id] = (t.header.frame_id, T, t.header.stamp.sec * 10**9 + t.header.stamp.nanosec)
    return out


def test_faces_decode_with_rosbags_and_gaze_is_collocated_with_face_to_1e_6_m(published):
    k, heads, (pan, tilt), decoded = published
    (tracked,) = [m for topic, m in decoded if topic == "/humans/faces/tracked"]
    assert tracked.header.stamp.sec * 10**9 + tracked.header.stamp.nanosec == STAMP_NS
    ids = list(tracked.ids)
    assert len(ids) == 3  # alice in the head camera and the torso camera, bob in his webcam
    tree = _tree(decoded)
    T_world_head_cam = k.robot.T_world_head(pan, tilt) @ k.robot.cameras["left"].T_head_camera

    def T_world(frame: str) -> np.ndarray:
        if frame == "left_camera_optical_frame":
            return T_world_head_cam
        if frame == "world":
            return np.eye(4)
        parent, T, _ = tree[frame]
        return T_world(parent) @ T

    true_faces = [face_from_head(T, p.p_head_eyes) for p, T in ((k.person(n), T) for n, T in heads.items())]
    for face_id in ids:
        parent, _, stamp = tree[f"face_{face_id}"]
        assert parent.endswith("_camera_optical_frame") and stamp == STAMP_NS
        gaze_parent, T_face_gaze, _ = tree[f"gaze_{face_id}"]
        assert gaze_parent == f"face_{face_id}"
        assert np.linalg.norm(T_face_gaze[:3, 3]) <= 1e-6
        p_face, p_gaze = T_world(f"face_{face_id}")[:3, 3], T_world(f"gaze_{face_id}")[:3, 3]
        assert np.linalg.norm(p_face - p_gaze) <= 1e-6
        assert np.allclose(T_world(f"gaze_{face_id}")[:3, 2], T_world(f"face_{face_id}")[:3, 0], atol=1e-6)
        assert min(np.linalg.norm(p_face - T[:3, 3]) for T in true_faces) < 0.06  # within the noise


def test_only_faces_in_a_cameras_view_and_ids_are_tracks():
    k = load_knowledge("two_people")
    faces = HriFaces(k, seed=1)
    alice, bob = (k.person(n).T_world_head_nominal() for n in ("alice", "bob"))
    ids, tfs = faces.faces({"alice": alice, "bob": bob}, 0.0, 0.4)
    parents = {child: parent for parent, child, _ in tfs}
    first = {parents[f"face_{i}"]: i for i in ids}
    assert set(first) == {"left_camera_optical_frame", "torso_camera_optical_frame", "bob_cam_camera_optical_frame"}
    # the same faces next frame keep their ids
    ids2, _ = faces.faces({"alice": alice, "bob": bob}, 0.0, 0.4)
    assert ids2 == ids
    # alice turns her back to the robot: no camera on the robot's side sees her face, bob's stays
    away = alice @ make_T(rot_z(np.pi))
    ids3, tfs3 = faces.faces({"alice": away, "bob": bob}, 0.0, 0.4)
    assert ids3 == [first["bob_cam_camera_optical_frame"]]
    # she turns back: new ids, as a detector gives when a face comes back
    ids4, _ = faces.faces({"alice": alice, "bob": bob}, 0.0, 0.4)
    assert len(ids4) == 3 and set(ids4) - set(ids) and first["bob_cam_camera_optical_frame"] in ids4
    # the view test itself: behind the camera, outside the image
    cam = k.robot.cameras["left"]
    T_world_cam = k.robot.T_world_head(0.0, 0.0) @ cam.T_head_camera
    R_camera_face = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])  # X to the camera, Z up
    ahead = T_world_cam @ make_T(R_camera_face, [0.0, 0.0, 1.5])
    assert in_view(T_world_cam, cam.K, (cam.width, cam.height), ahead)
    behind = ahead.copy()
    behind[:3, 3] = T_world_cam[:3, :3] @ np.array([0.0, 0.0, -1.5]) + T_world_cam[:3, 3]
    assert not in_view(T_world_cam, cam.K, (cam.width, cam.height), behind)
    aside = ahead.copy()
    aside[:3, 3] = T_world_cam[:3, :3] @ np.array([2.0, 0.0, 1.0]) + T_world_cam[:3, 3]
    assert not in_view(T_world_cam, cam.K, (cam.width, cam.height), aside)


def test_round_trip_through_tf_and_the_matcher_gives_the_true_heads():
    """What the simulator publishes, read the way ros4hri_persons reads it, is each person's true head."""
    k = load_knowledge("two_people")
    faces = HriFaces(k, seed=2)
    tf = TfBuffer()
    for parent, child, T in faces.static_frames():
        tf.add(parent, child, T, 0, static=True)
    for name, cam in k.robot.cameras.items():
        tf.add("head", f"{name}_camera_optical_frame", cam.T_head_camera, 0, static=True)
    m = FaceMatcher({p.name: (p.T_world_head_nominal(), p.p_head_eyes) for p in k.persons})
    heads = {p.name: p.T_world_head_nominal() for p in k.persons}
    errors = {"alice": [], "bob": []}
    for frame in range(30):
        stamp = STAMP_NS + frame * 66_000_000
        pan, tilt = 0.1 * np.sin(frame / 5), 0.45
        tf.add("world", "head", k.robot.T_world_head(pan, tilt), stamp)
        ids, tfs = faces.faces(heads, pan, tilt)
        for parent, child, T in tfs:
            tf.add(parent, child, T, stamp)
        listed = [
            Face(i, stamp, tf.lookup("world", f"face_{i}", stamp), tf.lookup("world", f"gaze_{i}", stamp)) for i in ids
        ]
        up = m.update(stamp, listed)
        assert not up.rejects and up.unknown_faces == len(ids) - 2  # a second camera on the same face
        for o in up.outputs:
            errors[o.person].append(np.linalg.norm(o.T_world_head[:3, 3] - heads[o.person][:3, 3]))
            assert np.degrees(np.arccos(np.clip(o.gaze_dir @ heads[o.person][:3, 0], -1, 1))) < 6.0
    for name, e in errors.items():
        assert len(e) == 30 and np.median(e) < 0.02, (name, np.median(e))
