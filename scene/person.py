"""The person: a seated body (torso, arms, hands), a head carried by the mocap pose, a cap.

Frames: the seat frame (on the floor under the hips, X forward toward the table, Y left, Z up) and
the head frame (centre of the head, X along the gaze when looking straight, Y left, Z up). The
eyes sit at ``p_head_eyes`` and the cap markers at ``p_head_markers`` in the head frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scene.transforms import look_rotation, make_T, transform_points

WRIST_M = 0.06  # from the wrist to the hand's centre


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
    wrist_markers: tuple[str, ...] = ()  # hands ("left", "right") that carry a marker on the wrist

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
        for side, hand in (("left", posture.left_hand_m), ("right", posture.right_hand_m)):
            shoulder = self.shoulder_seat_m(side)
            hand = np.asarray(hand, dtype=float)
            wrist = self.wrist_seat_m(side, hand)
            parts.append((f"{side}_arm", *_segment_box(shoulder, wrist, 0.08)))
            parts.append(
                (f"{side}_hand", np.array([0.12, 0.09, 0.03]), make_T(look_rotation(_unit(hand - shoulder)), hand))
            )
        return [(name, ext, self.T_world_seat @ T) for name, ext, T in parts]

    def shoulder_seat_m(self, side: str) -> np.ndarray:
        sign = 1.0 if side == "left" else -1.0
        return np.array([0.0, sign * self.shoulder_width_m / 2.0, self.seat_height_m + self.torso_size_m[2] - 0.05])

    def wrist_seat_m(self, side: str, hand_seat_m: np.ndarray) -> np.ndarray:
        """The wrist (where a wrist marker sits): on the line from the shoulder, WRIST_M short of the hand."""
        hand = np.asarray(hand_seat_m, dtype=float)
        return hand - WRIST_M * _unit(hand - self.shoulder_seat_m(side))

    def hand_from_wrist_seat_m(self, side: str, wrist_seat_m: np.ndarray) -> np.ndarray:
        """The inverse of ``wrist_seat_m``: the hand lies WRIST_M further along the shoulder-wrist line."""
        wrist = np.asarray(wrist_seat_m, dtype=float)
        return wrist + WRIST_M * _unit(wrist - self.shoulder_seat_m(side))

    def wrist_markers_world(self, posture: Posture | None = None) -> dict[str, np.ndarray]:
        """The wrist markers' true places (world) for ``posture``, per hand that carries one."""
        posture = posture or self.posture
        hands = {"left": posture.left_hand_m, "right": posture.right_hand_m}
        return {
            side: transform_points(self.T_world_seat, self.wrist_seat_m(side, hands[side]))
            for side in self.wrist_markers
        }

    def posture_from_wrists(self, p_world_wrists: dict[str, np.ndarray]) -> Posture:
        """The posture that puts the wrists where the markers are; a hand without one keeps the
        knowledge's posture."""
        T_seat_world = np.linalg.inv(self.T_world_seat)
        hands = {"left": self.posture.left_hand_m, "right": self.posture.right_hand_m}
        for side, p in p_world_wrists.items():
            hands[side] = self.hand_from_wrist_seat_m(side, transform_points(T_seat_world, p))
        return Posture(np.asarray(hands["left"], dtype=float), np.asarray(hands["right"], dtype=float))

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
