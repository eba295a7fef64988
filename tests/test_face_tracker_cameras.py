"""Person cameras: the knowledge's cameras fixed to the robot's base or to the world (parsed, placed,
checked), how often a face leaves the head's cameras (from the truth, bench face_tracker --view),
one observation per face across cameras, and the images face_tracker takes from them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shared_attention.bench.face_tracker import face_in_view, view_rows
from shared_attention.interfaces.codec import DecodeError, decode, encode
from shared_attention.interfaces.messages import CameraImages, Image
from shared_attention.modules.face_tracker.component import fixed_cameras
from shared_attention.modules.face_tracker.tracker import FaceTracker, Observation, merge_views
from shared_attention.scene.scenario import load_knowledge, parse_knowledge
from shared_attention.scene.transforms import make_T, rot_z
from shared_attention.scene.yamlread import ScenarioError, parse_yaml

ALICE_HEAD = np.array([1.55, 0.0, 1.2])


def knowledge_with(cameras: str):
    """face_to_face's knowledge with ``cameras`` (YAML) as its person_cameras."""
    from shared_attention.scene.scenario import resolve

    text = resolve("face_to_face").read_text()
    start = text.index("  person_cameras:")
    end = text.index("\n  objects:\n") + 1
    return parse_knowledge(parse_yaml(text[:start] + cameras + text[end:], "test.yaml"))


def centre_px(cam, T_world_camera: np.ndarray, p_world: np.ndarray) -> np.ndarray:
    p = np.linalg.inv(T_world_camera) @ np.append(p_world, 1.0)
    assert p[2] > 0, "the point is behind the camera"
    return (cam.K @ (p[:3] / p[2]))[:2]


def test_a_base_camera_looks_at_its_point_and_moves_with_the_base() -> None:
    k = load_knowledge("face_to_face")
    (torso,) = k.person_cameras
    assert (torso.name, torso.mount, torso.width, torso.height) == ("torso", "base", 640, 480)
    T = torso.T_world_camera(k.robot.T_world_base)
    # look_at_m [1.80, 0, 1.15] in the base frame is world [1.55, 0, 1.15] (the base at x = -0.25)
    np.testing.assert_allclose(centre_px(torso, T, np.array([1.55, 0.0, 1.15])), [319.5, 239.5], atol=1e-6)
    # image up is world up: a point above the target is above the image centre (smaller v)
    assert centre_px(torso, T, np.array([1.55, 0.0, 1.35]))[1] < 239.5 - 10
    # image right is the robot's right (-Y): a point at -Y is right of the centre
    assert centre_px(torso, T, np.array([1.55, -0.2, 1.15]))[0] > 319.5 + 10
    moved = make_T(rot_z(math.radians(90)), np.array([0.0, 0.0, 0.0]))
    np.testing.assert_allclose(torso.T_world_camera(moved)[:3, 3], [0.0, 0.14, 1.15], atol=1e-9)


def test_a_world_camera_stays_where_declared() -> None:
    k = load_knowledge("two_people")
    cam = {c.name: c for c in k.person_cameras}["bob_cam"]
    assert cam.mount == "world"
    T = cam.T_world_camera(make_T(p=np.array([5.0, 5.0, 0.0])))  # the base does not move it
    np.testing.assert_allclose(T[:3, 3], [0.40, -0.45, 0.95])
    np.testing.assert_allclose(centre_px(cam, T, np.array([0.90, 0.95, 1.20])), [319.5, 239.5], atol=1e-6)


@pytest.mark.parametrize(
    ("cameras", "says"),
    [
        (
            "  person_cameras:\n    - {name: t, mount: hip, position_m: [0, 0, 1], look_at_m: [1, 0, 1], "
            "width: 64, height: 48, fx: 50, fy: 50}\n",
            "mount",
        ),
        (
            "  person_cameras:\n    - {name: t, mount: base, position_m: [0, 0, 1], look_at_m: [0, 0, 1.01], "
            "width: 64, height: 48, fx: 50, fy: 50}\n",
            "look_at_m",
        ),
        (
            "  person_cameras:\n    - {name: left, mount: base, position_m: [0, 0, 1], look_at_m: [1, 0, 1], "
            "width: 64, height: 48, fx: 50, fy: 50}\n",
            "unique",
        ),
        (
            "  person_cameras:\n    - {name: t, mount: base, position_m: [0, 0, 1], look_at_m: [1, 0, 1], "
            "width: 64, height: 48, fx: 50, fy: 50, yaw_deg: 3}\n",
            "unknown key",
        ),
    ],
)
def test_a_bad_person_camera_is_refused_naming_the_key(cameras: str, says: str) -> None:
    with pytest.raises(ScenarioError, match=says):
        knowledge_with(cameras)


def test_no_person_cameras_is_none() -> None:
    assert load_knowledge("bare_table").person_cameras == ()


def test_face_in_view_from_the_true_head() -> None:
    k = load_knowledge("face_to_face")
    cam = k.robot.cameras["left"]
    facing_robot = make_T(rot_z(math.pi), ALICE_HEAD)
    T_level = k.robot.T_world_camera("left", 0.0, math.radians(8))
    assert face_in_view(cam.K, cam.width, cam.height, T_level, facing_robot) == ""
    T_down = k.robot.T_world_camera("left", 0.0, math.radians(40))  # the neck down at the table
    assert face_in_view(cam.K, cam.width, cam.height, T_down, facing_robot) == "out of the image"
    turned = make_T(rot_z(math.pi + math.radians(80)), ALICE_HEAD)
    assert face_in_view(cam.K, cam.width, cam.height, T_level, turned) == "turned away"
    (torso,) = k.person_cameras
    T_torso = torso.T_world_camera(k.robot.T_world_base)
    assert face_in_view(torso.K, torso.width, torso.height, T_torso, facing_robot) == ""


def test_the_head_cameras_lose_alice_and_the_torso_camera_keeps_her() -> None:
    (row,) = view_rows("face_to_face", step_s=0.5)
    assert 0.1 < row["head_cameras_lost"] < 0.6  # the neck down at the table objects
    assert row["person_cameras_lost"] == 0.0 and row["every_camera_lost"] == 0.0


def obs(p, camera: str, err_deg: float = 2.0, reason: str = "", yaw_deg: float = 0.0) -> Observation:
    return Observation(make_T(p=np.asarray(p, float)), err_deg, 0.01, "mono", camera, reason, yaw_deg)


def test_one_face_seen_by_two_cameras_is_one_observation_the_most_trusted() -> None:
    a_head, a_torso = obs(ALICE_HEAD, "left+right", 3.0), obs(ALICE_HEAD + 0.03, "torso", 2.0)
    bob = obs([0.9, 0.95, 1.2], "torso", 4.0)
    kept = merge_views([a_head, a_torso, bob])
    assert [id(o) for o in kept] == [id(a_torso), id(bob)]
    stale = obs(ALICE_HEAD, "torso", 1.0, reason="turned away: 70 deg")
    assert [id(o) for o in merge_views([stale, a_head])] == [id(a_head)]  # a usable one before a stale one
    # two faces of one camera are two faces, however near
    assert len(merge_views([obs(ALICE_HEAD, "torso"), obs(ALICE_HEAD + 0.05, "torso")])) == 2


def test_the_more_frontal_view_of_a_face_is_kept() -> None:
    turned = obs(ALICE_HEAD, "bob_cam", 1.0, yaw_deg=-45.0)  # the mesh reads a turned face short
    frontal = obs(ALICE_HEAD + 0.02, "left+right", 3.0, yaw_deg=12.0)
    assert [id(o) for o in merge_views([turned, frontal])] == [id(frontal)]
    t = FaceTracker({"alice": make_T(p=ALICE_HEAD)})
    assert t.covered([turned]) == set()  # a turned face: the other cameras are looked in
    assert t.covered([frontal]) == {"alice"}


def test_covered_names_the_persons_a_usable_face_would_go_to() -> None:
    t = FaceTracker({"alice": make_T(p=ALICE_HEAD), "bob": make_T(p=np.array([0.9, 0.95, 1.2]))})
    assert t.covered([obs(ALICE_HEAD + 0.02, "left")]) == {"alice"}
    assert t.covered([obs(ALICE_HEAD, "left", reason="too small: 12 px")]) == set()
    assert t.covered([obs([3.0, 3.0, 1.2], "left")]) == set()


def image(camera: str, w: int = 640, h: int = 480, data: bytes | None = None) -> Image:
    return Image(camera=camera, width=w, height=h, encoding="rgb8", data=bytes(w * h * 3) if data is None else data)


def test_person_camera_images_are_placed_from_the_knowledge_and_bad_ones_refused() -> None:
    k = load_knowledge("two_people")
    declared = {c.name: c for c in k.person_cameras}
    placed, errors = fixed_cameras(
        declared, k.robot.T_world_base, [image("torso"), image("bob_cam", 320, 240), image("door")]
    )
    assert list(placed) == ["torso"]
    pc, a = placed["torso"]
    assert a.shape == (480, 640, 3)
    np.testing.assert_allclose(pc.T_world_camera, declared["torso"].T_world_camera(k.robot.T_world_base))
    assert errors == [
        "bob_cam is 320x240, declared 640x480",
        "image of 'door': no such person camera in the knowledge",
    ]


def test_camera_images_cross_the_wire_and_a_short_image_is_invalid() -> None:
    msg = CameraImages(stamp_ns=5, images=[image("torso", 4, 3), image("bob_cam", 2, 2)])
    assert decode(encode(msg), CameraImages) == msg
    bad = CameraImages(stamp_ns=5, images=[image("torso", 4, 3, data=bytes(35))])
    with pytest.raises(DecodeError, match=r"images\[0\]"):
        decode(encode(bad), CameraImages)
