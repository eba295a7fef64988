"""The person: a seated body (torso, arms, hands), a head carried by the mocap pose, a cap.

Frames: the seat frame (on the floor under the hips, X forward toward the table, Y left, Z up) and
the head frame (centre of the head, X along the gaze when looking straight, Y left, Z up). The
eyes sit at ``p_head_eyes`` and the cap markers at ``p_head_markers`` in the head frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scene.transforms import look_rotation, make_T, transform_points


@dataclass(frozen=True)
class Posture:
    """Where the hands are, in the seat frame (m)."""

    left_hand_m: np.ndarray
    right_hand_m: np.ndarray


@dataclass(frozen=True)
class PersonModel:
    name: str
    T_world_seat: np.ndarray
    p_seat_head: np.ndarray  # nominal head centre, seated, looking straight
    p_head_eyes: np.ndarray
    marker_labels: tuple[str, ...]
    p_head_markers: np.ndarray  # (N, 3)
    posture: Posture
    fov_deg: float = 120.0
    cone_deg: float = 30.0
    head_radius_m: float = 0.10
    shoulder_width_m: float = 0.40
    torso_size_m: tuple[float, float, float] = (0.24, 0.40, 0.55)
    seat_height_m: float = 0.47

    def T_world_head_nominal(self) -> np.ndarray:
        return self.T_world_seat @ make_T(p=self.p_seat_head)

    def body_boxes(self, posture: Posture | None = None) -> list[tuple[str, np.ndarray, np.ndarray]]:
        """The body below the head as ``(part, extents_m, T_world_part)``: torso, arms, hands.

        Arms are boxes from the shoulder to the hand, so a hand raised before the face occludes.
        """
        posture = posture or self.posture
        d, w, h = self.torso_size_m
        z0 = self.seat_height_m
        parts = [("torso", np.array([d, w, h]), make_T(p=np.array([0.0, 0.0, z0 + h / 2.0])))]
        shoulder_z = z0 + h - 0.05
        for side, sign, hand in (("left", 1.0, posture.left_hand_m), ("right", -1.0, posture.right_hand_m)):
            shoulder = np.array([0.0, sign * self.shoulder_width_m / 2.0, shoulder_z])
            hand = np.asarray(hand, dtype=float)
            wrist = hand - 0.06 * _unit(hand - shoulder)
            parts.append((f"{side}_arm", *_segment_box(shoulder, wrist, 0.08)))
            parts.append((f"{side}_hand", np.array([0.12, 0.09, 0.03]),
                          make_T(look_rotation(_unit(hand - shoulder)), hand)))
        return [(name, ext, self.T_world_seat @ T) for name, ext, T in parts]

    def head_extents_m(self) -> np.ndarray:
        r = self.head_radius_m
        return np.array([2 * r, 1.6 * r, 2.2 * r])

    def markers_world(self, T_world_head: np.ndarray) -> np.ndarray:
        return transform_points(T_world_head, self.p_head_markers)

    def eyes_world(self, T_world_head: np.ndarray) -> np.ndarray:
        return transform_points(T_world_head, self.p_head_eyes)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _segment_box(a: np.ndarray, b: np.ndarray, thickness_m: float) -> tuple[np.ndarray, np.ndarray]:
    length = float(np.linalg.norm(b - a))
    return np.array([length, thickness_m, thickness_m]), make_T(look_rotation(_unit(b - a)), (a + b) / 2.0)
