"""The ROS 2 message types we speak: rosbags' Jazzy type store plus the ``.msg`` files of this
package (hri_msgs of ROS4HRI, shared_attention_msgs of ours), with their DDS names and RIHS01
type hashes (REP-2011) as rmw_zenoh puts them into key expressions."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

MSG_DIR = Path(__file__).resolve().parent / "msg"
#: the packages whose ``.msg`` files ship with this module, in dependency order
OWN_PACKAGES = ("hri_msgs", "shared_attention_msgs")


def msg_files() -> dict[str, Path]:
    """``pkg/msg/Name`` -> its ``.msg`` file, for every message of ``OWN_PACKAGES``."""
    return {f"{pkg}/msg/{f.stem}": f for pkg in OWN_PACKAGES for f in sorted((MSG_DIR / pkg / "msg").glob("*.msg"))}


@lru_cache(maxsize=1)
def typestore():
    """rosbags' ROS 2 Jazzy store with our packages registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    defs: dict = {}
    for name, path in msg_files().items():
        defs.update(get_types_from_msg(path.read_text(), name))
    store.register(defs)
    return store


def dds_type_name(typename: str) -> str:
    """``geometry_msgs/msg/Pose`` -> ``geometry_msgs::msg::dds_::Pose_`` (rmw_zenoh's key chunk)."""
    pkg, kind, name = typename.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def type_hash(typename: str) -> str:
    """The REP-2011 ``RIHS01_<sha256>`` hash of a type, as rosidl computes it."""
    return typestore().hash_rihs01(typename)


def msgdef(typename: str) -> str:
    """The ``ros2msg`` schema text of a type with its dependencies (MCAP, rosbag2)."""
    return typestore().generate_msgdef(typename, ros_version=2)[0]


def serialize(msg, typename: str) -> bytes:
    """CDR, little-endian, with its 4-byte encapsulation header (``00 01 00 00``)."""
    return bytes(typestore().serialize_cdr(msg, typename))


def deserialize(data: bytes, typename: str):
    return typestore().deserialize_cdr(data, typename)
