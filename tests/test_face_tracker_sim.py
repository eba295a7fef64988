"""The simulator's faces (sim/face_texture.py) through face_tracker's pipeline: a rendered head is
found and its pose follows the truth (a broken convention, a head yawed the other way, does not
pass); without ``faces`` the sim draws no face (the default scenes unchanged)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shared_attention.modules.face_tracker import pipeline as pl
from shared_attention.modules.face_tracker.camera import Camera
from shared_attention.modules.face_tracker.head_pose import FaceModel
from shared_attention.modules.face_tracker.networks import FaceNetworks
from shared_attention.scene.transforms import look_rotation, make_T, rot_z
from shared_attention.sim.world import load_scenario

pytest.importorskip("skimage")


def angle_deg(R1: np.ndarray, R2: np.ndarray) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(R1.T @ R2) - 1) / 2))))


@pytest.fixture(scope="module")
def scene():
    from shared_attention.sim.camera_render import StereoRenderer

    sc = load_scenario("face_to_face")
    k = sc.knowledge
    return sc, StereoRenderer(k, noise_sigma=2.0, blur_px=0.5, faces=True), StereoRenderer(k), FaceNetworks()


def _observe(scene, renderer, yaw_deg: float):
    sc, _, _, nets = scene
    k, w = sc.knowledge, sc.world
    person, robot = k.persons[0], k.robot
    T0 = person.T_world_head_nominal()
    v = np.linalg.inv(robot.T_world_head(0.0, 0.0)) @ np.append(T0[:3, 3], 1.0)  # the neck towards the face
    pan, tilt = robot.limits.clamp(math.atan2(v[1], v[0]), -math.atan2(v[2], math.hypot(v[0], v[1])))
    p_view = robot.T_world_view(pan, tilt)[:3, 3]
    T = make_T(look_rotation(p_view - T0[:3, 3]) @ rot_z(math.radians(yaw_deg)), T0[:3, 3])
    left, right = renderer.render_stereo(w.T_world_objects, pan, tilt, {person.name: T})
    cams = {
        s: pl.PlacedCamera(
            Camera(s, robot.cameras[s].width, robot.cameras[s].height, robot.cameras[s].K, np.zeros(5)),
            robot.T_world_camera(s, pan, tilt),
        )
        for s in ("left", "right")
    }
    predicted = [(T0, FaceModel.for_person(person.p_head_eyes), person.p_head_eyes)]
    per = {s: pl.faces_in_camera(nets, img, cams[s], predicted) for s, img in (("left", left), ("right", right))}
    return T, pl.observations(per, cams, ("left", "right"))


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0])
def test_a_rendered_face_gives_the_true_head(scene, yaw_deg) -> None:
    T, obs = _observe(scene, scene[1], yaw_deg)
    (o,) = obs
    assert o.method == "stereo" and o.reason == ""
    assert angle_deg(o.T_world_head[:3, :3], T[:3, :3]) < 12.0
    assert np.linalg.norm(o.T_world_head[:3, 3] - T[:3, 3]) < 0.06
    mirrored = T[:3, :3] @ rot_z(math.radians(-2 * yaw_deg)) if yaw_deg else None
    if mirrored is not None:  # the yaw's sign matters: the other way is far off
        assert angle_deg(o.T_world_head[:3, :3], mirrored) > 40.0


def test_no_face_without_faces(scene) -> None:
    _, obs = _observe(scene, scene[2], 0.0)
    assert obs == []


def test_tracking_meshes_again_without_detection(scene, monkeypatch) -> None:
    """The second frame of a face is meshed in the crop of its last landmarks: no detector call."""
    sc, faces_renderer, _, nets = scene
    k, w = sc.knowledge, sc.world
    person, robot = k.persons[0], k.robot
    T0 = person.T_world_head_nominal()
    v = np.linalg.inv(robot.T_world_head(0.0, 0.0)) @ np.append(T0[:3, 3], 1.0)
    pan, tilt = robot.limits.clamp(math.atan2(v[1], v[0]), -math.atan2(v[2], math.hypot(v[0], v[1])))
    T = make_T(look_rotation(robot.T_world_view(pan, tilt)[:3, 3] - T0[:3, 3]), T0[:3, 3])
    left, _ = faces_renderer.render_stereo(w.T_world_objects, pan, tilt, {person.name: T})
    c = robot.cameras["left"]
    cam = pl.PlacedCamera(Camera("left", c.width, c.height, c.K, np.zeros(5)), robot.T_world_camera("left", pan, tilt))
    predicted = [(T0, FaceModel.for_person(person.p_head_eyes), person.p_head_eyes)]
    tracking = pl.CameraTracking()
    (first,) = tracking.faces(nets, left, cam, predicted)
    calls = []
    monkeypatch.setattr(nets, "detect_in", lambda *a, **kw: calls.append(a) or [])
    (second,) = tracking.faces(nets, left, cam, predicted)
    assert calls == []
    assert angle_deg(first.pose.T_camera_head[:3, :3], second.pose.T_camera_head[:3, :3]) < 3.0
    assert np.linalg.norm(second.pose.T_camera_head[:3, 3] - first.pose.T_camera_head[:3, 3]) < 0.02
