"""A tracker output as the ``HeadPose`` message of the ``head_pose`` port."""

from __future__ import annotations

import math

import numpy as np
from shared_attention.interfaces.messages import (
    HandPosition,
    HeadPose,
    PersonsPresent,
    Pose,
    persons_present,
)
from shared_attention.modules.mocap_client.float_fit import quat_from_rows
from shared_attention.modules.mocap_client.presence import Presence
from shared_attention.modules.mocap_client.tracker import TrackOutput
from shared_attention.scene.transforms import pose_from_T


def head_pose_message(o: TrackOutput, hands: dict[str, tuple[np.ndarray, float]] | None = None) -> HeadPose:
    """``stamp_ns`` is the marker frame's; a stale pose keeps the last fit's rms; ``hands``: side:
    (wrist world m, age s) from ``WristTracker``, or (T_world_hand 4x4, age s) from
    ``HandClusterTracker``. Made from the output's floats (``pose_rows``, ``gaze_floats``)."""
    R, (x, y, z) = o.pose_rows
    eyes, gaze = o.gaze_floats
    rms_mm = float(o.rms_mm)
    return HeadPose(
        stamp_ns=int(o.stamp_ns),
        person=o.person,
        T_world_head=Pose((x, y, z), quat_from_rows(R)),
        gaze_origin_m=eyes,
        gaze_dir=gaze,
        rms_mm=rms_mm if math.isfinite(rms_mm) else 0.0,
        markers_used=int(o.markers_used),
        stale=bool(o.stale),
        age_s=float(o.age_s),
        hands=[_hand(side, p, age) for side, (p, age) in sorted(hands.items())] if hands else [],
        stale_reason=o.reason if o.stale else "",
    )


def persons_present_message(stamp_ns: int, presence: Presence) -> PersonsPresent:
    """The ``persons`` port's message: every declared person, tracked or lost, with times."""
    return persons_present(stamp_ns, presence.state.values())


def _hand(side: str, p: np.ndarray, age_s: float) -> HandPosition:
    p = np.asarray(p, dtype=float)
    if p.shape == (4, 4):  # a cluster's hand frame
        pos, q = pose_from_T(p)
        return HandPosition(side=side, p_world_m=pos, age_s=float(age_s), quat_xyzw=q)
    return HandPosition(side=side, p_world_m=tuple(float(x) for x in p), age_s=float(age_s))
