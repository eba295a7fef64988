"""face_tracker's instants as their images come (component.py's task_track): the persons the person
cameras see usably are published when those images arrive, not after the stereo pair's render; the
pair is looked in only for the others; an instant whose pair never comes is finished by the next.
The networks are replaced by scripted faces: this is about the order of work, not the faces."""

from __future__ import annotations

import threading
import types

import numpy as np
import pytest
from shared_attention.interfaces.messages import CameraImages, Image, StereoImages
from shared_attention.modules.face_tracker import component as ftc
from shared_attention.modules.face_tracker.head_pose import FaceModel
from shared_attention.modules.face_tracker.tracker import FaceTracker, Observation
from shared_attention.sim.world import load_scenario

MS = 1_000_000


class ScriptedTracking:
    """A camera's faces: the scripted observations of that camera this instant."""

    script: dict[str, list[Observation]] = {}
    looked: list[tuple[str, int]] = []  # (camera, number of persons looked for)

    def faces(self, nets, image, cam, predicted):
        name = cam.camera.name
        ScriptedTracking.looked.append((name, len(predicted)))
        return ScriptedTracking.script.get(name, [])


def scripted_observations(per_camera, placed, stereo):
    return [o for faces in per_camera.values() for o in faces]


def seen(T_world_head: np.ndarray, camera: str) -> Observation:
    return Observation(np.asarray(T_world_head, float), 2.0, 0.01, "mono", camera)


@pytest.fixture
def shell(monkeypatch):
    monkeypatch.setattr(ftc, "CameraTracking", ScriptedTracking)
    monkeypatch.setattr(ftc, "observations", scripted_observations)
    ScriptedTracking.script, ScriptedTracking.looked = {}, []
    k = load_scenario("three_people").knowledge
    s = object.__new__(ftc.FaceTrackerShell)
    s.args = types.SimpleNamespace(stereo_fit=True, fixed_joints=None)
    s.knowledge = k
    s.nets = None
    s.persons = {p.name: p for p in k.persons}
    s.models = {p.name: FaceModel.for_person(p.p_head_eyes) for p in k.persons}
    s.tracker = FaceTracker({p.name: p.T_world_head_nominal() for p in k.persons})
    s.neck = None
    s.tracking = {}
    s.lock = threading.Lock()
    s._last_msg, s._last_pc, s._waiting, s._done_ns = None, None, None, 0
    s._last_presence_ns, s._frames = 0, 0
    s.fixed = {c.name: c for c in k.person_cameras}
    s._used = set()
    s.info = {}
    s.inputs, s.sent, s.rejected = {}, [], []
    s.latest = lambda port: s.inputs.get(port)
    s.publish = lambda port, msg: s.sent.append((port, msg))
    s.reject = lambda port, detail, kind="invalid": s.rejected.append((port, detail))
    s._update_neck = lambda: None
    s._joints_at = lambda stamp_ns: (0.0, 0.0)
    pair = {n: ftc.PlacedCamera(types.SimpleNamespace(name=n), np.eye(4)) for n in ("left", "right")}
    s._placed = lambda msg, joints: (pair, {n: None for n in pair})
    return s


def person_cameras(s, stamp_ns: int) -> CameraImages:
    cams = s.knowledge.person_cameras
    blank = [
        Image(camera=c.name, width=c.width, height=c.height, encoding="rgb8", data=bytes(c.width * c.height * 3))
        for c in cams
    ]
    return CameraImages(stamp_ns=stamp_ns, images=blank)


def stereo(stamp_ns: int) -> StereoImages:
    img = Image(camera="left", width=1, height=1, encoding="mono8", data=b"\0")
    return StereoImages(stamp_ns=stamp_ns, left=img, right=img, left_info=None, right_info=None)


def poses(s) -> list[tuple[str, bool]]:
    return [(m.person, m.stale) for port, m in s.sent if port == "head_pose"]


def nominal(s, name: str) -> np.ndarray:
    return s.persons[name].T_world_head_nominal()


def test_persons_the_person_cameras_see_go_out_before_the_pair(shell) -> None:
    s = shell
    ScriptedTracking.script = {
        "torso": [seen(nominal(s, "alice"), "torso")],
        "bob_cam": [seen(nominal(s, "bob"), "bob_cam")],
        "carol_cam": [seen(nominal(s, "carol"), "carol_cam")],
    }
    s.inputs["person_cameras"] = person_cameras(s, 100 * MS)
    s.task_track()  # the person cameras' images only: the pair is still being rendered
    assert sorted(poses(s)) == [("alice", False), ("bob", False), ("carol", False)]
    s.sent.clear()
    s.inputs["stereo"] = stereo(100 * MS)
    s.task_track()  # the pair of the same instant: nobody left to look for
    assert poses(s) == []
    assert not any(cam in ("left", "right") for cam, _ in ScriptedTracking.looked)


def test_the_pair_looks_only_for_the_persons_the_person_cameras_miss(shell) -> None:
    s = shell
    ScriptedTracking.script = {
        "torso": [seen(nominal(s, "alice"), "torso")],
        "bob_cam": [seen(nominal(s, "bob"), "bob_cam")],
        "left": [seen(nominal(s, "carol"), "left")],
    }
    s.inputs["person_cameras"] = person_cameras(s, 100 * MS)
    s.task_track()
    assert poses(s) == []  # carol is missing: the instant waits for its pair
    s.inputs["stereo"] = stereo(100 * MS)
    s.task_track()
    assert sorted(poses(s)) == [("alice", False), ("bob", False), ("carol", False)]
    assert ("left", 1) in ScriptedTracking.looked  # the pair looked for carol alone


def test_an_instant_whose_pair_never_comes_is_finished_by_the_next(shell) -> None:
    s = shell
    ScriptedTracking.script = {"torso": [seen(nominal(s, "alice"), "torso")]}
    s.inputs["person_cameras"] = person_cameras(s, 100 * MS)
    s.task_track()
    assert poses(s) == []
    s.inputs["person_cameras"] = person_cameras(s, 166 * MS)
    s.task_track()  # the next instant: the first is published with what it had
    assert poses(s) == [("alice", False)]
    assert s.tracker.tracks["alice"].last_seen_ns == 100 * MS
    s.inputs["stereo"] = stereo(100 * MS)  # the first instant's pair, late: its instant is done
    s.sent.clear()
    s.task_track()
    assert poses(s) == []


def test_a_pair_alone_looks_for_everyone(shell) -> None:
    s = shell
    s.fixed = {}
    ScriptedTracking.script = {"left": [seen(nominal(s, n), "left") for n in ("alice", "bob", "carol")]}
    s.inputs["stereo"] = stereo(100 * MS)
    s.task_track()
    assert sorted(poses(s)) == [("alice", False), ("bob", False), ("carol", False)]
    assert ("left", 3) in ScriptedTracking.looked
