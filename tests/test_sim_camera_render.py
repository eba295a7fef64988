"""The simulator's rendered camera images (sim/camera_render.py): real tags found where the model
says, on the reference scenario's start, with and without sensor noise."""

from __future__ import annotations

import threading

import cv2
import numpy as np
import pytest
from shared_attention.modules.viman.detect import SafeDetector as Detector
from shared_attention.modules.viman.detect import shared_detector
from shared_attention.scene.objects import tag_corners_tag
from shared_attention.scene.robot import CameraModel
from shared_attention.scene.transforms import R_BODY_OPTICAL, invert, look_rotation, make_T, rot_z, transform_points
from shared_attention.sim.camera_render import StereoRenderer
from shared_attention.sim.world import load_scenario

APRILTAG_PIXEL_OFFSET = 0.5  # AprilTag 3 puts pixel centres at +0.5 (AprilRobotics/apriltag#121)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("face_to_face")


@pytest.fixture(scope="module")
def renderer(scenario) -> StereoRenderer:
    return StereoRenderer(scenario.knowledge)


@pytest.fixture(scope="module")
def detector() -> Detector:
    return shared_detector("tag36h11", "test_sim_camera_render", decimate=2.0)


@pytest.fixture(scope="module")
def start_pair(scenario, renderer):
    w = scenario.world
    return renderer.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)


def _detect(detector: Detector, rgb: np.ndarray) -> dict:
    return {d.tag_id: d for d in detector.detect(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))}


def _model_corners_px(scenario, side: str, tag_id: int, T_world_objects=None, pan=None, tilt=None) -> np.ndarray:
    k, w = scenario.knowledge, scenario.world
    T_world_objects = T_world_objects or w.T_world_objects
    obj, tag = k.object_by_tag()[("tag36h11", tag_id)]
    pan = w.pan_rad if pan is None else pan
    T_cam = k.robot.T_world_camera(side, pan, w.tilt_rad if tilt is None else tilt)
    T_cam_tag = invert(T_cam) @ T_world_objects[obj.name] @ tag.T_object_tag
    return k.robot.cameras[side].project(transform_points(T_cam_tag, tag_corners_tag(tag.size_m)))


def test_start_images_show_every_tag_with_its_id(start_pair, detector) -> None:
    left, right = start_pair
    assert left.shape == (480, 640, 3) and left.dtype == np.uint8 and right.shape == left.shape
    assert not np.array_equal(left, right)  # a real stereo pair
    for img in (left, right):
        assert set(_detect(detector, img)) == {1, 2, 3, 4}  # 1, 3, 4 face the robot, 2 on the toolbox top


def test_detected_corners_match_the_model_projection(scenario, start_pair, detector) -> None:
    """Corner order, tag frame, texture orientation, camera conversion and principal point at once."""
    errs = []
    for side, img in zip(("left", "right"), start_pair, strict=True):
        for tag_id, d in _detect(detector, img).items():
            model = _model_corners_px(scenario, side, tag_id)
            err = d.corners - model
            assert np.abs(err).max() < 1.0, (side, tag_id, d.corners.tolist(), model.tolist())
            errs.append(err - APRILTAG_PIXEL_OFFSET)
    errs = np.concatenate(errs)
    assert len(errs) == 4 * 8
    # once AprilTag's half-pixel convention is taken out, no bias is left: a renderer off by half a
    # pixel (principal point, flipped rows) would show here
    assert np.all(np.abs(errs.mean(axis=0)) < 0.15), errs.mean(axis=0)
    assert np.sqrt((errs**2).mean()) < 0.3


def test_tag_pose_from_the_image_matches_the_truth(scenario, start_pair, detector) -> None:
    k, w = scenario.knowledge, scenario.world
    cam = k.robot.cameras["left"]
    T_cam = k.robot.T_world_camera("left", w.pan_rad, w.tilt_rad)
    for tag_id, d in _detect(detector, start_pair[0]).items():
        obj, tag = k.object_by_tag()[("tag36h11", tag_id)]
        ok, rvec, tvec = cv2.solvePnP(
            tag_corners_tag(tag.size_m), d.corners - APRILTAG_PIXEL_OFFSET, cam.K, None, flags=cv2.SOLVEPNP_IPPE_SQUARE
        )
        assert ok
        T_true = invert(T_cam) @ w.T_world_objects[obj.name] @ tag.T_object_tag
        assert np.linalg.norm(tvec.ravel() - T_true[:3, 3]) < 0.01, tag_id
        R = cv2.Rodrigues(rvec)[0]
        angle = np.degrees(np.arccos(np.clip((np.trace(R.T @ T_true[:3, :3]) - 1) / 2, -1, 1)))
        assert angle < 5.0, (tag_id, angle)


def test_moved_object_moves_its_tag_and_absent_object_vanishes(scenario, renderer, detector) -> None:
    w = scenario.world
    moved = dict(w.T_world_objects)
    p_box = w.T_world_objects["small_box"][:3, 3] + [0.0, 0.06, 0.0]
    moved["small_box"] = make_T(rot_z(np.radians(25.0)), p_box)
    del moved["cup"]
    left, _ = renderer.render_stereo(moved, w.pan_rad, w.tilt_rad)
    found = _detect(detector, left)
    assert 4 not in found and {1, 3} <= set(found)
    model = _model_corners_px(scenario, "left", 3, T_world_objects=moved)
    assert np.abs(found[3].corners - model).max() < 1.0  # re-shaded after the turn, still where it should be
    # the same renderer goes back to the start state exactly
    again, _ = renderer.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)
    assert set(_detect(detector, again)) == {1, 2, 3, 4}


def test_neck_turn_moves_the_view(scenario, renderer, detector) -> None:
    w = scenario.world
    pan = np.radians(20.0)  # toward the toolbox, on the robot's left
    left, _ = renderer.render_stereo(w.T_world_objects, pan, w.tilt_rad)
    found = _detect(detector, left)
    assert 1 in found
    model = _model_corners_px(scenario, "left", 1, pan=pan)
    assert np.abs(found[1].corners - model).max() < 1.0


def test_noise_and_blur_change_the_image_but_tags_are_still_found(scenario, start_pair, detector) -> None:
    w = scenario.world
    noisy = StereoRenderer(scenario.knowledge, noise_sigma=6.0, blur_px=0.8, seed=3)
    left, right = noisy.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)
    diff = left.astype(float) - start_pair[0].astype(float)
    assert 3.0 < diff.std() < 15.0
    for img in (left, right):
        assert {1, 3, 4} <= set(_detect(detector, img))
    # reproducible from the seed; blur alone smooths the edges
    twin = StereoRenderer(scenario.knowledge, noise_sigma=6.0, blur_px=0.8, seed=3)
    assert np.array_equal(twin.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)[0], left)
    blurred = StereoRenderer(scenario.knowledge, blur_px=1.5).render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)[0]
    grad = lambda im: np.abs(np.diff(im.astype(float), axis=1)).mean()  # noqa: E731
    assert grad(blurred) < 0.8 * grad(start_pair[0])


def test_view_from_the_persons_eyes_looks_at_the_toolbox(scenario, renderer) -> None:
    k, w = scenario.knowledge, scenario.world
    person = k.person(w.person)
    p_head = person.T_world_head_nominal()[:3, 3]
    T_head = make_T(look_rotation(w.T_world_objects["toolbox"][:3, 3] - p_head), p_head)
    T_eyes = make_T(T_head[:3, :3] @ R_BODY_OPTICAL, person.eyes_world(T_head))
    K = np.array([[200.0, 0.0, 159.5], [0.0, 200.0, 119.5], [0.0, 0.0, 1.0]])
    cam = CameraModel("eyes", 320, 240, K, np.eye(4))
    img = renderer.render_view(
        cam, T_eyes, w.T_world_objects, w.pan_rad, w.tilt_rad, hide=(f"person/{person.name}/head",)
    )
    assert img.shape == (240, 320, 3)
    r, g, b = img[115:125, 155:165].reshape(-1, 3).mean(axis=0)
    assert r > 1.6 * g and r > 1.6 * b  # the red toolbox in the middle of the view
    # with the toolbox hidden, the middle is something else
    img2 = renderer.render_view((K, 320, 240), T_eyes, hide=("object/toolbox", f"person/{person.name}/head"))
    r2, g2, b2 = img2[115:125, 155:165].reshape(-1, 3).mean(axis=0)
    assert not (r2 > 1.6 * g2 and r2 > 1.6 * b2)


def test_render_from_another_thread(scenario, renderer, detector) -> None:
    w = scenario.world
    out: list = []
    t = threading.Thread(target=lambda: out.append(renderer.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)))
    t.start()
    t.join(timeout=30)
    assert out and set(_detect(detector, out[0][0])) == {1, 2, 3, 4}


def test_bad_input_is_refused_clearly_and_the_renderer_keeps_working(scenario, renderer, detector) -> None:
    w = scenario.world
    bad_T = np.array(w.T_world_objects["cup"])
    bad_T[0, 3] = np.nan
    cases = [
        (({"mug": np.eye(4)}, 0.0, 0.0), "unknown object 'mug'"),
        (({**w.T_world_objects, "cup": bad_T}, 0.0, 0.0), r"T_world_objects\['cup'\].*NaN"),
        (({"cup": np.eye(3)}, 0.0, 0.0), "4x4"),
        ((w.T_world_objects, float("inf"), 0.0), "pan_rad must be finite"),
    ]
    for args, match in cases:
        with pytest.raises(ValueError, match=match):
            renderer.render_stereo(*args)
    with pytest.raises(ValueError, match="unknown person 'bob'"):
        renderer.render_stereo(w.T_world_objects, 0.0, 0.0, T_world_heads={"bob": np.eye(4)})
    with pytest.raises(ValueError, match="hide: unknown"):
        renderer.render_view(scenario.knowledge.robot.cameras["left"], np.eye(4), hide=("object/mug",))
    with pytest.raises(ValueError, match="K must be"):
        renderer.render_view((np.zeros((3, 3)), 64, 48), np.eye(4))
    with pytest.raises(ValueError, match="noise_sigma"):
        StereoRenderer(scenario.knowledge, noise_sigma=-1.0)
    left, _ = renderer.render_stereo(w.T_world_objects, w.pan_rad, w.tilt_rad)
    assert set(_detect(detector, left)) == {1, 2, 3, 4}


def _moving_states(name: str, n: int):
    """``n`` instants of scenario ``name``'s timeline, the neck swinging: render_stereo's arguments."""
    from shared_attention.sim.player import WorldPlayer

    sc = load_scenario(name)
    player = WorldPlayer(sc.knowledge, sc.world)
    for t in np.linspace(0.0, sc.world.duration_s, n):
        st = player.state(float(t))
        pan, tilt = sc.world.pan_rad + 0.3 * np.sin(t), sc.world.tilt_rad + 0.1 * np.cos(t)
        yield sc, (st.T_world_objects, pan, tilt, player.T_world_heads(st), player.postures(st))


@pytest.mark.parametrize(("name", "faces"), [("three_people", False), ("face_to_face", True)])
def test_the_trimmed_pass_draws_pyrenders_image_to_the_bit(name, faces) -> None:
    """sim/gl_flat.py against pyrender's forward pass, on the same scene (the same nodes, so the
    same order of the nodes at equal distance), both cameras over a moving timeline."""
    renderer = None
    for sc, args in _moving_states(name, 8):
        renderer = renderer or StereoRenderer(sc.knowledge, faces=faces)
        renderer.set_state(*args)
        for side in ("left", "right"):
            cam = sc.knowledge.robot.cameras[side]
            T = sc.knowledge.robot.T_world_camera(side, args[1], args[2])
            renderer.pyrender_pass = False
            ours = renderer.render_view(cam, T, hide=("robot/head",))
            renderer.pyrender_pass = True
            theirs = renderer.render_view(cam, T, hide=("robot/head",))
            assert ours.shape == (cam.height, cam.width, 3)
            assert np.array_equal(ours, theirs), int((ours != theirs).any(axis=2).sum())
    from OpenGL.EGL import eglGetCurrentContext

    assert not eglGetCurrentContext()  # another thread may render next


def test_merged_parts_draw_the_parts_image_but_where_pyrender_orders_ties_by_chance() -> None:
    """A body's parts as one primitive (sim/camera_render.py) against one primitive a part through
    pyrender's pass (no sensor blur to spread a pixel): the same image but for the odd pixel where two
    coplanar faces of nodes at the same place meet (pyrender orders such nodes by its set of nodes,
    which differs between any two scenes: two pyrender renderers differ there as much)."""
    ours = theirs = None
    worst = 0
    for sc, args in _moving_states("three_people", 10):
        if ours is None:
            ours = StereoRenderer(sc.knowledge)
            theirs = StereoRenderer(sc.knowledge, pyrender_pass=True)
            assert len(ours._nodes["person/alice/body"].mesh.primitives) == 1
            assert len(theirs._nodes["person/alice/body"].mesh.primitives) > 1
        for a, b in zip(ours.render_stereo(*args), theirs.render_stereo(*args), strict=True):
            worst = max(worst, int((a != b).any(axis=2).sum()))
    assert worst <= 2


def test_the_sensor_noise_is_the_clipped_sum_of_the_image_and_the_noise(scenario) -> None:
    """The noise goes on as two saturating uint8 steps (its positive and negative parts): the same
    image as clip(image + noise, 0, 255) in int16, dark and bright pixels included."""
    ours = StereoRenderer(scenario.knowledge, noise_sigma=6.0, blur_px=0.5, seed=9)
    twin = StereoRenderer(scenario.knowledge, noise_sigma=6.0, blur_px=0.5, seed=9)
    img = (np.random.default_rng(1).random((480, 640, 3)) * 255).astype(np.uint8)
    img[:40], img[40:80] = 0, 255
    for _ in range(3):
        noisy = cv2.GaussianBlur(img, (0, 0), 0.5).astype(np.int16) + twin._noise(img.shape)
        assert np.array_equal(ours._sensor(img), np.clip(noisy, 0, 255).astype(np.uint8))
