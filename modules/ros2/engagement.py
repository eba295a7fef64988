"""Each person's engagement with the robot as ROS4HRI's ``hri_msgs/EngagementLevel``, decided the
way ROS4HRI's ``hri_engagement`` decides it. Plain functions and one state machine, no I/O.

The visual social engagement score (Webb and Lemaignan, RO-MAN 2022) of robot A and person B:

- ``gaze_AB`` in [0, 1]: how close B's face is to A's line of sight, ``1 - r / (tan(fov) x)``
  with ``x`` the distance of B along A's forward axis and ``r`` its distance off that axis, 0
  behind A or outside the cone of half-angle ``fov``; ``gaze_BA`` the same from B's gaze ray to
  A's head. Ours: A's line of sight is the robot head's X axis, B's the gaze ray of its head pose,
  and ``gaze_BA`` is 1 while our attention (geo, with its dwell) has the robot as B's target, so
  that the score rests on our mutual gaze and attention;
- a distance factor ``log(d_max + 1 - d) / log(d_max + 1)``: 1 face to face, 0 at ``d_max``;
- ``S = min(1, gaze_AB * gaze_BA * factor)``; a person farther than ``d_max`` scores -1 at once.

Each assessment votes +1 when ``S`` exceeds the threshold, else -1. The level follows the mean
``m`` of the votes of the last observation window, once half a window of votes is in, with
hysteresis: unknown -> disengaged; disengaged -> engaging when ``m > -0.4``; engaging ->
disengaged below -0.6, -> engaged above 0.5; engaged -> disengaging below 0.4; disengaging ->
engaged above 0.6, -> disengaged below -0.5. A person with no head pose for ``unknown_after_s``
goes back to unknown. The defaults are hri_engagement's parameters."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

#: hri_msgs/EngagementLevel's levels
UNKNOWN, DISENGAGED, ENGAGING, ENGAGED, DISENGAGING = 0, 1, 2, 3, 4
LEVEL_NAMES = {UNKNOWN: "unknown", DISENGAGED: "disengaged", ENGAGING: "engaging", ENGAGED: "engaged"}
LEVEL_NAMES[DISENGAGING] = "disengaging"

#: a person farther than this from the robot's head is disengaged (m)
MAX_DISTANCE_M = 4.0
#: half-angle of the cone of attention of the robot and of the persons (deg)
FIELD_OF_VIEW_DEG = 60.0
#: a score above this votes engaged
ENGAGEMENT_THRESHOLD = 0.5
#: the votes averaged into the level (s)
OBSERVATION_WINDOW_S = 10.0
#: assessments per second (hri_engagement's rate; ours are paced by the attention messages)
RATE_HZ = 10.0
#: with no head pose for this long, the level is unknown again (s)
UNKNOWN_AFTER_S = 10.0


def gaze_score(T_world_viewer: np.ndarray, p_world: np.ndarray, fov_deg: float = FIELD_OF_VIEW_DEG) -> float:
    """How close point ``p_world`` (3,) is to the X axis of the frame ``T_world_viewer`` (4, 4):
    ``max(0, 1 - r / (tan(fov) x))``, 0 behind the viewer."""
    p = np.linalg.inv(np.asarray(T_world_viewer, dtype=float)) @ np.append(np.asarray(p_world, dtype=float), 1.0)
    x, r = float(p[0]), math.hypot(float(p[1]), float(p[2]))
    if x <= 0.0:
        return 0.0
    return max(0.0, 1.0 - r / (math.tan(math.radians(fov_deg)) * x))


def ray_score(origin_m: np.ndarray, dir_world: np.ndarray, p_world: np.ndarray, fov_deg: float = FIELD_OF_VIEW_DEG):
    """``gaze_score`` for a gaze ray (origin (3,), direction (3,)) instead of a frame."""
    d = np.asarray(dir_world, dtype=float)
    n = float(np.linalg.norm(d))
    if not math.isfinite(n) or n == 0.0:
        return 0.0
    v = np.asarray(p_world, dtype=float) - np.asarray(origin_m, dtype=float)
    x = float(v @ d) / n
    if x <= 0.0:
        return 0.0
    r = math.sqrt(max(0.0, float(v @ v) - x * x))
    return max(0.0, 1.0 - r / (math.tan(math.radians(fov_deg)) * x))


def distance_factor(distance_m: float, max_distance_m: float = MAX_DISTANCE_M) -> float:
    """1 at contact, 0 at ``max_distance_m`` (and beyond): ``log(d_max + 1 - d) / log(d_max + 1)``."""
    if distance_m >= max_distance_m:
        return 0.0
    return math.log(max_distance_m + 1.0 - max(0.0, distance_m)) / math.log(max_distance_m + 1.0)


def social_engagement(
    T_world_robot_head: np.ndarray,
    face_m: np.ndarray,
    gaze_dir: np.ndarray,
    attends_robot: bool,
    fov_deg: float = FIELD_OF_VIEW_DEG,
    max_distance_m: float = MAX_DISTANCE_M,
) -> float:
    """The score ``S`` in [0, 1] of one person (face at ``face_m``, gaze ``gaze_dir``), or -1
    when the person is farther than ``max_distance_m`` from the robot's head."""
    robot_m = np.asarray(T_world_robot_head, dtype=float)[:3, 3]
    d = float(np.linalg.norm(np.asarray(face_m, dtype=float) - robot_m))
    if d > max_distance_m:
        return -1.0
    g_ab = gaze_score(T_world_robot_head, face_m, fov_deg)
    g_ba = 1.0 if attends_robot else ray_score(face_m, gaze_dir, robot_m, fov_deg)
    return min(1.0, g_ab * g_ba * distance_factor(d, max_distance_m))


@dataclass
class EngagementConfig:
    threshold: float = ENGAGEMENT_THRESHOLD
    window_s: float = OBSERVATION_WINDOW_S
    rate_hz: float = RATE_HZ
    unknown_after_s: float = UNKNOWN_AFTER_S

    def __post_init__(self):
        for name in ("window_s", "rate_hz", "unknown_after_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"engagement {name} must be finite and > 0, got {v!r}")
        if not 0.0 <= self.threshold < 1.0:
            raise ValueError(f"engagement threshold must be in [0, 1), got {self.threshold!r}")

    @property
    def history(self) -> int:
        return max(2, int(self.rate_hz * self.window_s))


def next_level(level: int, mean_vote: float) -> int:
    """hri_engagement's transitions between the five levels on the mean vote in [-1, 1]."""
    if level == UNKNOWN:
        return DISENGAGED
    if level == DISENGAGED:
        return ENGAGING if mean_vote > -0.4 else DISENGAGED
    if level == ENGAGING:
        return DISENGAGED if mean_vote < -0.6 else ENGAGED if mean_vote > 0.5 else ENGAGING
    if level == ENGAGED:
        return DISENGAGING if mean_vote < 0.4 else ENGAGED
    if level == DISENGAGING:
        return ENGAGED if mean_vote > 0.6 else DISENGAGED if mean_vote < -0.5 else DISENGAGING
    raise ValueError(f"engagement level {level!r} is not one of 0..4")


@dataclass
class PersonEngagement:
    """One person's votes and level: ``assess`` at most ``rate_hz`` times a second."""

    config: EngagementConfig = field(default_factory=EngagementConfig)
    level: int = UNKNOWN
    votes: deque = field(default_factory=deque)
    last_ns: int | None = None  # the last assessment
    seen_ns: int | None = None  # the last head pose

    def assess(self, stamp_ns: int, score: float) -> int | None:
        """Vote with ``score`` at ``stamp_ns``; the level when it is due (None: too soon since the last)."""
        period_ns = int(1e9 / self.config.rate_hz)
        self.seen_ns = stamp_ns
        if self.last_ns is not None and stamp_ns - self.last_ns < period_ns:
            return None
        self.last_ns = stamp_ns
        self.votes.append(1 if score > self.config.threshold else -1)
        while len(self.votes) > self.config.history:
            self.votes.popleft()
        if len(self.votes) >= self.config.history // 2:
            self.level = next_level(self.level, sum(self.votes) / len(self.votes))
        return self.level

    def expire(self, now_ns: int) -> bool:
        """Back to unknown (votes forgotten) when no head pose came for ``unknown_after_s``; True if so."""
        if self.seen_ns is None or self.level == UNKNOWN:
            return False
        if (now_ns - self.seen_ns) * 1e-9 < self.config.unknown_after_s:
            return False
        self.level, self.last_ns = UNKNOWN, None
        self.votes.clear()
        return True
