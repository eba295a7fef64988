"""The person: a seated body (torso, arms, hands), a head carried by the mocap pose, a cap.

Frames: the seat frame (on the floor under the hips, X forward toward the table, Y left, Z up) and
the head frame (centre of the head, X along the gaze when looking straight, Y left, Z up). The
eyes sit at ``p_head_eyes`` and the cap markers at ``p_head_markers`` in the head frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shared_attention.scene.transforms import look_rotation, make_T, transform_points

WRIST_M = 0.06  # from the wrist to the hand's centre

#: A hand cluster's markers in the hand frame (centre of the hand, X from the wrist to the fingers,
#: Z out of the back of the hand), m: on the back of the hand, 1 cm above it; their distances
#: (91.9, 82.8, 64.0 mm) differ by 9 mm or more, so each marker is known by its two distances.
HAND_CLUSTER_M = np.array([[-0.045, 0.0, 0.025], [0.040, 0.035, 0.025], [0.005, -0.040, 0.025]])


@dataclass(frozen=True)
class Posture:
    """Where the hands are, in the seat frame (m); ``*_hand_R`` the hand's orientation in the seat
    frame where a hand cluster gives it (None: along the line from the shoulder)."""

    left_hand_m: np.ndarray
    right_hand_m: np.ndarray
    left_hand_R: np.ndarray | None = None
    right_hand_R: np.ndarray | None = None

    def hand_m(self, side: str) -> np.ndarray:
        return self.left_hand_m if side == "left" else self.right_hand_m

    def hand_R(self, side: str) -> np.ndarray | None:
        return self.left_hand_R if side == "left" else self.right_hand_R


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
    hand_clusters: tuple[str, ...] = ()  # hands that carry a rigid cluster of 3 markers (p_hand_cluster)
    p_hand_cluster: np.ndarray = field(default_factory=lambda: HAND_CLUSTER_M.copy())  # (3, 3) hand frame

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
        for side in ("left", "right"):
            T_seat_hand = self.T_seat_hand(side, posture)
            wrist = T_seat_hand[:3, 3] - WRIST_M * T_seat_hand[:3, 0]
            parts.append((f"{side}_arm", *_segment_box(self.shoulder_seat_m(side), wrist, 0.08)))
            parts.append((f"{side}_hand", np.array([0.12, 0.09, 0.03]), T_seat_hand))
        return [(name, ext, self.T_world_seat @ T) for name, ext, T in parts]

    def T_seat_hand(self, side: str, posture: Posture | None = None) -> np.ndarray:
        """The hand frame in the seat frame: at the hand, X along the line from the shoulder (or the
        posture's orientation, from a hand cluster)."""
        posture = posture or self.posture
        hand = np.asarray(posture.hand_m(side), dtype=float)
        R = posture.hand_R(side)
        return make_T(look_rotation(_unit(hand - self.shoulder_seat_m(side))) if R is None else R, hand)

    def hand_markers_world(self, posture: Posture | None = None) -> dict[str, np.ndarray]:
        """Every hand marker's true place (world) for ``posture``: side -> (1, 3) for a wrist
        marker, (3, 3) for a hand cluster (``p_hand_cluster`` order)."""
        out = {side: p[None, :] for side, p in self.wrist_markers_world(posture).items()}
        for side in self.hand_clusters:
            out[side] = transform_points(self.T_world_seat @ self.T_seat_hand(side, posture), self.p_hand_cluster)
        return out

    def T_world_hands(self, posture: Posture | None = None) -> dict[str, np.ndarray]:
        """The hand frames (world) of the hands that carry a cluster."""
        return {side: self.T_world_seat @ self.T_seat_hand(side, posture) for side in self.hand_clusters}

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

    def posture_from_wrists(
        self,
        p_world_wrists: dict[str, np.ndarray],
        T_world_hands: dict[str, np.ndarray] | None = None,
        base: Posture | None = None,
    ) -> Posture:
        """The posture that puts the wrists where the markers are, and the hands where their
        clusters' fits are (``T_world_hands``: side -> hand frame, world); a hand given neither keeps
        ``base`` (default: the knowledge's posture)."""
        base = base or self.posture
        T_seat_world = np.linalg.inv(self.T_world_seat)
        hands = {s: (np.asarray(base.hand_m(s), dtype=float), base.hand_R(s)) for s in ("left", "right")}
        for side, p in p_world_wrists.items():
            hands[side] = (self.hand_from_wrist_seat_m(side, transform_points(T_seat_world, p)), None)
        for side, T in (T_world_hands or {}).items():
            T_seat_hand = T_seat_world @ np.asarray(T, dtype=float)
            hands[side] = (T_seat_hand[:3, 3].copy(), T_seat_hand[:3, :3].copy())
        return Posture(hands["left"][0], hands["right"][0], hands["left"][1], hands["right"][1])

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
