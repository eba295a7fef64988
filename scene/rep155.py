"""Our head frame and REP-155's face and gaze frames, both ways: plain functions over (4, 4) transforms.

Our head frame (scene/person.py): origin at the head's centre, X along the gaze when looking straight,
Y left, Z up; the eyes' midpoint at ``p_head_eyes`` in it. REP-155's ``face_<id>``: origin at the
sellion, which REP-155 lets an estimator approximate by the midpoint of the eyes, X forward (out of the
face), Y left, Z up: the head's rotation, moved to the eyes. ``gaze_<id>``: collocated with the face,
Z along the gaze, X right, Y down (an optical frame). A head-only estimator (hri_face_detect, the motion
capture) gazes along the face's X axis, so its gaze frame is the face frame turned by ``R_BODY_OPTICAL``.

>>> import numpy as np
>>> from shared_attention.scene.transforms import make_T, rot_z
>>> T_world_head = make_T(rot_z(np.pi), [1.55, 0.0, 1.2])
>>> p_head_eyes = np.array([0.085, 0.0, 0.02])
>>> T_world_face = face_from_head(T_world_head, p_head_eyes)
>>> np.round(T_world_face[:3, 3], 6).tolist()
[1.465, 0.0, 1.22]
>>> T_back, origin, gaze = head_from_face(T_world_face, p_head_eyes)
>>> bool(np.allclose(T_back, T_world_head)), np.round(gaze, 6).tolist()
(True, [-1.0, 0.0, 0.0])
"""

from __future__ import annotations

import numpy as np
from shared_attention.scene.transforms import R_BODY_OPTICAL, make_T

#: ``gaze_<id>`` in ``face_<id>`` for a gaze along the face's X axis: zero translation, the optical rotation
T_FACE_GAZE_FORWARD = make_T(R_BODY_OPTICAL)


def face_from_head(T_ref_head: np.ndarray, p_head_eyes: np.ndarray) -> np.ndarray:
    """``T_ref_face`` (4, 4): the head's rotation, its origin at the eyes' midpoint ``p_head_eyes`` (3,) m."""
    T = np.array(T_ref_head, dtype=float)
    T[:3, 3] = T[:3, :3] @ np.asarray(p_head_eyes, dtype=float) + T[:3, 3]
    return T


def head_from_face(
    T_ref_face: np.ndarray, p_head_eyes: np.ndarray, T_ref_gaze: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Our head pose from REP-155's frames: ``(T_ref_head (4, 4), gaze_origin_m (3,), gaze_dir (3,))``.

    The head is the face moved back from the eyes by ``p_head_eyes`` (3,) m; the gaze starts at the sellion
    and runs along the gaze frame's Z axis where ``T_ref_gaze`` (4, 4) is given, else along the face's X.
    """
    T_face = np.asarray(T_ref_face, dtype=float)
    R = T_face[:3, :3]
    T_head = make_T(R, T_face[:3, 3] - R @ np.asarray(p_head_eyes, dtype=float))
    gaze_dir = R[:, 0] if T_ref_gaze is None else np.asarray(T_ref_gaze, dtype=float)[:3, 2]
    return T_head, T_face[:3, 3].copy(), gaze_dir / np.linalg.norm(gaze_dir)
