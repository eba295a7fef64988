"""A tracker output as the ``HeadPose`` message of the ``head_pose`` port."""

from __future__ import annotations

import numpy as np

from interfaces.messages import HandPosition, HeadPose, Pose
from modules.mocap_client.tracker import TrackOutput
from scene.transforms import pose_from_T


def head_pose_message(o: TrackOutput, hands: dict[str, tuple[np.ndarray, float]] | None = None) -> HeadPose:
    """``stamp_ns`` is the marker frame's; a stale pose keeps the last fit's rms; ``hands``: the
    wrist markers (side: (world m, age s)) from ``WristTracker``."""
    pos, q = pose_from_T(o.T_world_head)
    return HeadPose(
        stamp_ns=int(o.stamp_ns),
        person=o.person,
        T_world_head=Pose(pos, q),
        gaze_origin_m=tuple(float(x) for x in o.gaze_origin_m),
        gaze_dir=tuple(float(x) for x in o.gaze_dir),
        rms_mm=float(o.rms_mm) if np.isfinite(o.rms_mm) else 0.0,
        markers_used=int(o.markers_used),
        stale=bool(o.stale),
        age_s=float(o.age_s),
        hands=[
            HandPosition(side=side, p_world_m=tuple(float(x) for x in p), age_s=float(age))
            for side, (p, age) in sorted((hands or {}).items())
        ],
    )
