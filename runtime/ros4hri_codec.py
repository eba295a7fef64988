"""ROS4HRI faces on the wire (REP-155): ``/humans/faces/tracked`` and the ``face_<id>``/``gaze_<id>`` frames
of ``/tf``, as ``hri_face_detect`` publishes them. Plain functions, no I/O.

``hri_msgs/IdsList`` is not in rosbags' Jazzy store: importing this module registers it in
``ros2_wire``'s store with upstream's definition (ros4hri/hri_msgs 0.9.0: ``std_msgs/Header header``,
``string[] ids``), so its RIHS01 hash, and with it the data key, is the one ROS 2 computes. Each decoder
raises ``ValueError`` saying what a publisher got wrong; the callers count it as a reject.
"""

from __future__ import annotations

import math

import numpy as np
from rosbags.typesys import get_types_from_msg
from shared_attention.runtime import ros2_wire as wire
from shared_attention.scene.transforms import T_from_pose

IDS_LIST = "hri_msgs/msg/IdsList"
#: upstream's IdsList.msg, fields only (comments do not enter the type hash)
IDS_LIST_MSG = "std_msgs/Header header\nstring[] ids\n"
FACES_TRACKED = "/humans/faces/tracked"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"


def register_types(store=None) -> None:
    """Register ``hri_msgs/IdsList`` in ``store`` (default: ``ros2_wire``'s); a no-op when it is there."""
    store = wire.typestore() if store is None else store
    if IDS_LIST not in store.fielddefs:
        store.register(get_types_from_msg(IDS_LIST_MSG, IDS_LIST))


register_types()


def face_frame(face_id: str) -> str:
    """REP-155's frame of face ``face_id``."""
    return f"face_{face_id}"


def gaze_frame(face_id: str) -> str:
    """REP-155's gaze frame of face ``face_id`` (collocated with its face frame)."""
    return f"gaze_{face_id}"


def check_face_id(face_id: str) -> str:
    """``face_id`` if it can name a frame and a topic (a ROS name token), else ValueError."""
    if not face_id or not (face_id[0].isalpha() and all(c.isalnum() or c == "_" for c in face_id)):
        raise ValueError(f"face id {face_id!r} is not a ROS name token (a letter, then letters, digits or '_')")
    return face_id


def ids_list_to_ros(stamp_ns: int, ids, frame_id: str = ""):
    """``hri_msgs/IdsList`` of ``ids`` at ``stamp_ns``."""
    return wire.make(IDS_LIST, header=wire.header(stamp_ns, frame_id), ids=[check_face_id(i) for i in ids])


def ids_from_ros(msg) -> tuple[int, list[str]]:
    """``(stamp_ns, ids)`` of an ``hri_msgs/IdsList``; ValueError for an id that is no ROS name token
    or a repeated id."""
    ids = [check_face_id(str(i)) for i in msg.ids]
    if len(set(ids)) != len(ids):
        raise ValueError(f"{FACES_TRACKED} repeats an id: {sorted(i for i in set(ids) if ids.count(i) > 1)}")
    return wire.stamp_ns_of(msg.header), ids


def tf_from_ros(msg) -> tuple[list[tuple[str, str, np.ndarray, int]], list[str]]:
    """The transforms of a ``tf2_msgs/TFMessage`` as ``(parent, child, T_parent_child, stamp_ns)``, and the
    problems of those left out (a non-finite value, a zero quaternion, an empty frame name)."""
    good, bad = [], []
    for t in msg.transforms:
        parent, child = str(t.header.frame_id).lstrip("/"), str(t.child_frame_id).lstrip("/")
        tr, q = t.transform.translation, t.transform.rotation
        values = (tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w)
        if not parent or not child:
            bad.append(f"transform {parent!r} -> {child!r}: empty frame name")
        elif not all(math.isfinite(float(v)) for v in values):
            bad.append(f"transform {parent} -> {child}: non-finite value in {tuple(float(v) for v in values)}")
        elif float(q.x) ** 2 + float(q.y) ** 2 + float(q.z) ** 2 + float(q.w) ** 2 < 1e-12:
            bad.append(f"transform {parent} -> {child}: zero quaternion")
        else:
            T = T_from_pose((float(tr.x), float(tr.y), float(tr.z)), (float(q.x), float(q.y), float(q.z), float(q.w)))
            good.append((parent, child, T, wire.stamp_ns_of(t.header)))
    return good, bad
