"""The face path on real photographs shipped in scikit-image's wheel: ``astronaut.png`` (Eileen
Collins, NASA, public domain; near-frontal) and ``camera.png`` (CC0, Lav Varshney; turned about
40 deg). Each check is a predicate that the estimated pose passes and a broken pose (the yaw's sign
flipped, two head axes swapped) fails, so a wrong convention cannot pass."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from shared_attention.modules.face_tracker.faces import faces_in_image
from shared_attention.modules.face_tracker.head_pose import FaceModel, default_K, yaw_pitch_roll_deg
from shared_attention.modules.face_tracker.networks import FaceNetworks

skimage = pytest.importorskip("skimage")
DATA = Path(skimage.__file__).parent / "data"


def _read(name: str) -> np.ndarray:
    return np.ascontiguousarray(cv2.imread(str(DATA / name))[:, :, ::-1])


@pytest.fixture(scope="module")
def nets() -> FaceNetworks:
    return FaceNetworks()


def _poses(nets, image):
    K = default_K(image.shape[1], image.shape[0])
    return [f.pose.T_camera_head for f in faces_in_image(nets, image, FaceModel.for_person(), K) if f.pose]


def flip_yaw(T: np.ndarray) -> np.ndarray:
    """A broken pose: the head mirrored left-right in the camera (yaw and roll change sign)."""
    M = np.diag([-1.0, 1.0, 1.0])  # the camera's x
    out = T.copy()
    out[:3, :3] = M @ T[:3, :3] @ np.diag([1.0, -1.0, 1.0])
    out[0, 3] = -T[0, 3]
    return out


def swap_axes(T: np.ndarray) -> np.ndarray:
    """A broken pose: the head's Y and Z axes swapped (with X negated to stay a rotation)."""
    out = T.copy()
    out[:3, :3] = T[:3, :3][:, [0, 2, 1]] @ np.diag([-1.0, 1.0, 1.0])
    return out


def frontal(T, tol_deg=5.0) -> bool:
    yaw, pitch, roll = yaw_pitch_roll_deg(T)
    return abs(yaw) < tol_deg and abs(roll) < tol_deg and abs(pitch) < 15.0


def mirrored(T, T_mirror, tol_deg=5.0, min_yaw_deg=20.0) -> bool:
    (y1, _, _), (y2, _, _) = yaw_pitch_roll_deg(T), yaw_pitch_roll_deg(T_mirror)
    return abs(y1) > min_yaw_deg and y1 * y2 < 0 and abs(y1 + y2) < tol_deg


def rolled_by(T, T_rot, r_deg, tol_deg=2.0) -> bool:
    d = yaw_pitch_roll_deg(T_rot)[2] - yaw_pitch_roll_deg(T)[2]
    return abs((d - r_deg + 180) % 360 - 180) < tol_deg


def test_astronaut_is_frontal_and_a_broken_pose_is_not(nets):
    (T,) = _poses(nets, _read("astronaut.png"))
    assert frontal(T), yaw_pitch_roll_deg(T)
    assert not frontal(swap_axes(T))
    yaw, _, _ = yaw_pitch_roll_deg(T)
    assert abs(yaw_pitch_roll_deg(flip_yaw(T))[0] + yaw) < 1e-6  # the broken pose's yaw is the negation


def test_mirror_flips_the_sign_of_yaw(nets):
    """camera.png: the astronaut is frontal to within 2 deg, too little for a sign to mean anything."""
    img = _read("camera.png")
    (T,) = _poses(nets, img)
    (T_m,) = _poses(nets, np.ascontiguousarray(img[:, ::-1]))
    assert mirrored(T, T_m), (yaw_pitch_roll_deg(T), yaw_pitch_roll_deg(T_m))
    assert not mirrored(T, flip_yaw(T_m))  # a sign error in the mirrored pose
    assert not mirrored(swap_axes(T), T_m)


@pytest.mark.parametrize("r_deg", [-25.0, 12.0, 30.0])
def test_in_plane_rotation_gives_roll(nets, r_deg):
    img = _read("astronaut.png")
    (T,) = _poses(nets, img)
    centre = tuple(float(v) for v in T[:2, 3] / T[2, 3] * default_K(512, 512)[0, 0] + 255.5)
    rot = cv2.warpAffine(img, cv2.getRotationMatrix2D(centre, r_deg, 1.0), (512, 512))
    (T_r,) = _poses(nets, rot)
    assert rolled_by(T, T_r, r_deg), (yaw_pitch_roll_deg(T), yaw_pitch_roll_deg(T_r))
    assert not rolled_by(T, flip_yaw(T_r), r_deg)
    assert not rolled_by(T, swap_axes(T_r), r_deg)


def test_no_face_gives_none(nets):
    assert _poses(nets, _read("coffee.png")) == []
    grey = np.full((480, 640, 3), 128, np.uint8)
    assert faces_in_image(nets, grey, FaceModel.for_person(), default_K(640, 480)) == []


def test_two_faces_side_by_side_give_two(nets):
    img = _read("astronaut.png")
    both = np.hstack([img, _read("camera.png")])
    faces = faces_in_image(nets, both, FaceModel.for_person(), default_K(1024, 512))
    assert len(faces) == 2
    assert faces[0].box.box_px[2] < 512 <= faces[1].box.box_px[0]  # left to right
    assert all(f.reason == "" for f in faces), [f.reason for f in faces]
