"""Look-at inverse kinematics through scene.robot: centring, the camera offsets, clamping, bad targets."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from shared_attention.modules.head_ctrl.look_at import (
    TargetRejected,
    check_target,
    gaze_error_rad,
    make_aim,
    solve_look_at,
)
from shared_attention.scene.robot import CameraModel
from shared_attention.scene.scenario import load_knowledge
from shared_attention.scene.transforms import invert, transform_points

ROBOT = load_knowledge("face_to_face").robot
# points across the table top (x 0.35 to 1.15, y -0.6 to 0.6, top at z 0.74) and above it; the
# near edge's middle (x < 0.5) needs more than the 45 deg of tilt this neck has
TABLE = [np.array([x, y, z]) for x, y, z in itertools.product((0.55, 0.8, 1.1), (-0.55, 0.0, 0.55), (0.74, 0.9))]


def pixel(aim, pan: float, tilt: float, p_world: np.ndarray) -> np.ndarray:
    T_world_cam = ROBOT.T_world_head(pan, tilt) @ aim.camera.T_head_camera
    return aim.camera.project(transform_points(invert(T_world_cam), p_world))[0]


def centre(cam: CameraModel) -> np.ndarray:
    return np.array([(cam.width - 1) / 2.0, (cam.height - 1) / 2.0])


@pytest.mark.parametrize("view", ["view", "left", "right"])
def test_targets_across_the_table_land_on_the_image_centre(view: str) -> None:
    aim = make_aim(ROBOT, view)
    for p in TABLE:
        sol = solve_look_at(ROBOT, aim, p)
        assert not sol.clamped, (p, sol.reason)
        assert ROBOT.limits.contains(sol.pan_rad, sol.tilt_rad)
        assert np.linalg.norm(pixel(aim, sol.pan_rad, sol.tilt_rad, p) - centre(aim.camera)) < 1e-6
        assert gaze_error_rad(ROBOT, aim, sol.pan_rad, sol.tilt_rad, p) < 1e-12


def test_camera_offsets_matter_naive_atan2_misses_by_pixels() -> None:
    """atan2 from the neck origin ignores that the cameras sit ahead of and above the tilt axis."""
    aim = make_aim(ROBOT, "left")
    worst = 0.0
    for p in TABLE:
        o = transform_points(ROBOT.T_world_base, ROBOT.pan_axis_m + ROBOT.tilt_offset_m)
        d = p - o
        naive = (np.arctan2(d[1], d[0]), np.arctan2(-d[2], np.hypot(d[0], d[1])))
        worst = max(worst, float(np.linalg.norm(pixel(aim, *naive, p) - centre(aim.camera))))
    assert worst > 20.0  # the closed form plus refinement is exact where this is tens of pixels off


def test_off_centre_principal_point_still_centres_the_image() -> None:
    """The aim goes through the image centre, not the principal point, for any calibration."""
    cam = ROBOT.cameras["left"]
    K = cam.K.copy()
    K[0, 2] += 25.0
    K[1, 2] -= 12.0
    robot = dataclasses.replace(ROBOT, cameras={**ROBOT.cameras, "left": dataclasses.replace(cam, K=K)})
    aim = make_aim(robot, "left")
    for p in TABLE[:6]:
        sol = solve_look_at(robot, aim, p)
        assert not sol.clamped
        T = robot.T_world_camera("left", sol.pan_rad, sol.tilt_rad)
        uv = aim.camera.project(transform_points(invert(T), p))[0]
        assert np.linalg.norm(uv - centre(aim.camera)) < 1e-6


def test_target_behind_the_robot_is_clamped_to_the_nearest_reachable_gaze() -> None:
    aim = make_aim(ROBOT, "view")
    p = np.array([-1.5, 0.3, 1.3])  # the robot's base is at x = -0.25, looking along +x
    sol = solve_look_at(ROBOT, aim, p)
    assert sol.clamped and "outside the limits" in sol.reason
    assert ROBOT.limits.contains(sol.pan_rad, sol.tilt_rad)
    # nearest: no posture of a dense grid over the reachable range looks closer to the target
    grid = itertools.product(np.linspace(*ROBOT.limits.pan_rad, 41), np.linspace(*ROBOT.limits.tilt_rad, 41))
    best = min(gaze_error_rad(ROBOT, aim, a, b, p) for a, b in grid)
    assert sol.error_rad <= best + 1e-6
    assert sol.error_rad > np.radians(90)


def test_target_above_the_tilt_range_is_clamped_in_tilt_only() -> None:
    aim = make_aim(ROBOT, "view")
    sol = solve_look_at(ROBOT, aim, np.array([0.6, 0.0, 3.5]))
    assert sol.clamped and "tilt" in sol.reason and "pan" not in sol.reason.split(";")[0]
    assert sol.tilt_rad == pytest.approx(ROBOT.limits.tilt_rad[0])
    assert sol.pan_rad == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize(
    "bad, words",
    [
        ([np.nan, 0.0, 0.8], "not finite"),
        ([0.7, np.inf, 0.8], "not finite"),
        ([0.7, 0.0], "3 coordinates"),
        ("here", "not a point"),
        ([1e4, 0.0, 0.0], "from the robot"),
    ],
)
def test_bad_targets_are_rejected_with_the_reason(bad, words: str) -> None:
    aim = make_aim(ROBOT, "view")
    with pytest.raises(TargetRejected, match=words):
        check_target(ROBOT, aim, bad, 0.0, 0.5)


@pytest.mark.parametrize("camera", ["view", "left", "right"])
def test_a_target_at_a_cameras_own_position_is_rejected(camera: str) -> None:
    aim = make_aim(ROBOT, "view")
    pan, tilt = 0.2, 0.4
    T = ROBOT.T_world_view(pan, tilt) if camera == "view" else ROBOT.T_world_camera(camera, pan, tilt)
    with pytest.raises(TargetRejected, match=f"10 mm from the {camera} camera"):
        check_target(ROBOT, aim, T[:3, 3] + [0.0, 0.0, 0.01], pan, tilt)
