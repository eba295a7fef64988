"""GEO's inputs built from the knowledge, for benches and tests: a seated person's head pose looking at
a point, and the objects at given places (what mocap_client and ViMan would publish, exact)."""

from __future__ import annotations

import numpy as np
from shared_attention.interfaces.messages import HeadPose, ObjectPose, ObjectPoses, Pose
from shared_attention.scene.scenario import Knowledge
from shared_attention.scene.transforms import look_rotation, make_T, pose_from_T

#: face_to_face's objects on the table (world m)
FACE_TO_FACE_OBJECTS = {"toolbox": [0.78, 0.30, 0.81], "small_box": [0.70, -0.02, 0.785], "cup": [0.80, -0.30, 0.795]}


def head_looking_at(k: Knowledge, person: str, p_world, stamp_ns: int) -> HeadPose:
    """``person`` at their nominal head position, the head turned so that the eyes look at ``p_world``."""
    p = k.person(person)
    T = p.T_world_head_nominal()
    T = make_T(look_rotation(np.asarray(p_world, dtype=float) - p.eyes_world(T)), T[:3, 3])
    pos, q = pose_from_T(T)
    return HeadPose(
        stamp_ns=stamp_ns,
        person=person,
        T_world_head=Pose(pos, q),
        gaze_origin_m=pos,
        gaze_dir=tuple(T[:3, 0]),
        rms_mm=1.0,
        markers_used=5,
    )


def object_poses(k: Knowledge, positions: dict, stamp_ns: int = 1) -> ObjectPoses:
    """Every object of the knowledge at ``positions[name]`` (world m, no rotation), seen at ``stamp_ns``."""
    return ObjectPoses(
        stamp_ns=stamp_ns,
        objects=[
            ObjectPose(
                object_id=o.object_id,
                name=o.name,
                T_world_object=Pose(tuple(positions[o.name]), (0, 0, 0, 1)),
                last_seen_ns=stamp_ns,
                confidence=1.0,
            )
            for o in k.objects
        ],
    )
