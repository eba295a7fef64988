"""A tf buffer: the frame tree of ``/tf`` and ``/tf_static``, looked up at a stamp.

Pure codel, no I/O: the caller decodes ``tf2_msgs/TFMessage`` and calls :meth:`TfBuffer.add` for each
``geometry_msgs/TransformStamped``. Semantics follow tf2's ``BufferCore``: every child frame has one parent
(a new parent replaces the old edge), static edges hold for every stamp, a dynamic edge is interpolated
between the two samples that bracket the stamp (lerp of the translation, slerp of the rotation) and never
extrapolated, and each dynamic edge keeps a bounded history (a duration and a sample count). A lookup
composes the chain through the two frames' nearest common ancestor.

>>> from shared_attention.scene.transforms import make_T, rot_z
>>> tf = TfBuffer()
>>> tf.add("world", "base", make_T(p=[1.0, 0.0, 0.0]), 0, static=True)
>>> tf.add("base", "head", make_T(p=[0.0, 0.0, 1.0]), 1_000, static=False)
>>> tf.add("base", "head", make_T(p=[0.0, 0.0, 2.0]), 3_000, static=False)
>>> tf.lookup("world", "head", 2_000)[:3, 3].tolist()
[1.0, 0.0, 1.5]
>>> tf.can_transform("world", "head", 5_000)  # after the newest sample: tf2 does not extrapolate
False
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np
from shared_attention.scene.transforms import R_from_quat, checked_transform, invert, make_T, quat_from_R

#: How long a dynamic edge keeps its samples behind its newest one (tf2's default cache time is 10 s).
DEFAULT_HISTORY_S = 10.0
#: The most samples a dynamic edge keeps, whatever their spacing (bounds memory for a fast publisher).
DEFAULT_MAX_SAMPLES = 1000


class TfLookupError(LookupError):
    """A lookup that the buffer cannot answer; ``edge`` names the missing or short edge as (parent, child),
    or (frame, None) for a frame the buffer has never seen."""

    def __init__(self, message: str, edge: tuple[str, str | None]):
        super().__init__(message)
        self.edge = edge


class TfExtrapolationError(TfLookupError):
    """The edge exists but the stamp lies outside its history: tf2 does not extrapolate, neither do we."""


@dataclass
class _Edge:
    """One parent -> child edge: a static transform, or a time-sorted history of samples."""

    parent: str
    static: bool
    stamps_ns: list[int] = field(default_factory=list)
    positions_m: list[np.ndarray] = field(default_factory=list)
    quats_xyzw: list[np.ndarray] = field(default_factory=list)


def slerp(q0_xyzw: np.ndarray, q1_xyzw: np.ndarray, u: float) -> np.ndarray:
    """The unit quaternion (4,) a fraction ``u`` in [0, 1] of the way from ``q0_xyzw`` to ``q1_xyzw`` (4,), along
    the shorter arc.

    >>> q = slerp(np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0, 0.0]), 0.5)
    >>> np.round(q, 12).tolist()
    [0.0, 0.0, 0.707106781187, 0.707106781187]
    """
    q0 = np.asarray(q0_xyzw, dtype=float)
    q1 = np.asarray(q1_xyzw, dtype=float)
    dot = float(q0 @ q1)
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + u * (q1 - q0)
    else:
        theta = math.acos(min(1.0, dot))
        s = math.sin(theta)
        q = (math.sin((1.0 - u) * theta) / s) * q0 + (math.sin(u * theta) / s) * q1
    return q / np.linalg.norm(q)


class TfBuffer:
    """The frame tree of ``/tf`` + ``/tf_static``: :meth:`add` transforms, :meth:`lookup` a chain at a stamp."""

    def __init__(self, history_s: float = DEFAULT_HISTORY_S, max_samples: int = DEFAULT_MAX_SAMPLES):
        if not (history_s > 0.0 and math.isfinite(history_s)):
            raise ValueError(f"history_s must be a positive finite number of seconds, got {history_s!r}")
        if int(max_samples) < 2:
            raise ValueError(f"max_samples must be at least 2 (interpolation needs two), got {max_samples!r}")
        self.history_ns = int(round(history_s * 1e9))
        self.max_samples = int(max_samples)
        self._edges: dict[str, _Edge] = {}

    # -- writing -----------------------------------------------------------------------------------------------

    def add(self, parent: str, child: str, T_parent_child: np.ndarray, stamp_ns: int, static: bool = False) -> None:
        """Record ``T_parent_child`` (4, 4; maps child coordinates into the parent) at ``stamp_ns``.

        ValueError for an empty or self-referencing frame name, a non-rigid transform, or a link that would
        close a loop. A sample older than the edge's history is dropped; one at a stamp already held replaces it.
        """
        parent, child = str(parent).lstrip("/"), str(child).lstrip("/")
        if not parent or not child:
            raise ValueError(f"tf edge {parent!r} -> {child!r}: frame names must be non-empty")
        if parent == child:
            raise ValueError(f"tf edge {parent!r} -> {child!r}: a frame cannot be its own parent")
        T = checked_transform(T_parent_child, f"tf edge {parent} -> {child}")
        if child in self._ancestors(parent):
            raise ValueError(f"tf edge {parent} -> {child} would close a loop ({parent} descends from {child})")
        edge = self._edges.get(child)
        if edge is None or edge.parent != parent or edge.static != bool(static):
            edge = _Edge(parent=parent, static=bool(static))
            self._edges[child] = edge
        position = T[:3, 3].copy()
        quat = np.array(quat_from_R(T))
        stamp_ns = int(stamp_ns)
        if edge.static:
            edge.stamps_ns[:] = [stamp_ns]
            edge.positions_m[:] = [position]
            edge.quats_xyzw[:] = [quat]
            return
        if edge.stamps_ns and stamp_ns < edge.stamps_ns[-1] - self.history_ns:
            return
        i = bisect.bisect_left(edge.stamps_ns, stamp_ns)
        if i < len(edge.stamps_ns) and edge.stamps_ns[i] == stamp_ns:
            edge.positions_m[i], edge.quats_xyzw[i] = position, quat
            return
        edge.stamps_ns.insert(i, stamp_ns)
        edge.positions_m.insert(i, position)
        edge.quats_xyzw.insert(i, quat)
        oldest_ns = edge.stamps_ns[-1] - self.history_ns
        drop = max(bisect.bisect_left(edge.stamps_ns, oldest_ns), len(edge.stamps_ns) - self.max_samples)
        if drop > 0:
            del edge.stamps_ns[:drop], edge.positions_m[:drop], edge.quats_xyzw[:drop]

    def clear(self) -> None:
        """Forget every edge (tf2's reaction to time jumping backwards, e.g. a bag restarting)."""
        self._edges.clear()

    # -- reading -----------------------------------------------------------------------------------------------

    def frames(self) -> set[str]:
        """Every frame named by an edge, parents and children."""
        return set(self._edges) | {e.parent for e in self._edges.values()}

    def parent(self, frame: str) -> str | None:
        """The parent of ``frame``, or None for a root or an unknown frame."""
        edge = self._edges.get(frame.lstrip("/"))
        return None if edge is None else edge.parent

    def latest_stamp_ns(self, parent: str, child: str) -> int | None:
        """The newest stamp of the edge ``parent -> child`` (its only one if static), None if there is no such edge."""
        edge = self._edges.get(child.lstrip("/"))
        if edge is None or edge.parent != parent.lstrip("/") or not edge.stamps_ns:
            return None
        return edge.stamps_ns[-1]

    def lookup(self, target: str, source: str, stamp_ns: int | None = None) -> np.ndarray:
        """``T_target_source`` (4, 4) at ``stamp_ns``: maps points in ``source`` into ``target``.

        ``stamp_ns`` None means tf2's "time 0": the latest stamp at which every dynamic edge of the chain is
        known. TfLookupError names the missing edge (or the unknown frame, or the two roots of disconnected
        trees); TfExtrapolationError names the edge whose history does not cover the stamp.
        """
        target, source = target.lstrip("/"), source.lstrip("/")
        up_source = self._chain(source)
        up_target = self._chain(target)
        if target == source:
            return np.eye(4)
        common = set(up_target)
        meet = next((f for f in up_source if f in common), None)
        if meet is None:
            raise TfLookupError(
                f"no tf chain between {target!r} (tree of {up_target[-1]!r}) and {source!r} "
                f"(tree of {up_source[-1]!r})",
                (up_target[-1], up_source[-1]),
            )
        source_path = up_source[: up_source.index(meet)]
        target_path = up_target[: up_target.index(meet)]
        if stamp_ns is None:
            dynamic = [self._edges[f] for f in source_path + target_path if not self._edges[f].static]
            stamp_ns = min((e.stamps_ns[-1] for e in dynamic), default=0)
        T_meet_source = np.eye(4)
        for frame in reversed(source_path):
            T_meet_source = T_meet_source @ self._edge_T(frame, int(stamp_ns))
        T_meet_target = np.eye(4)
        for frame in reversed(target_path):
            T_meet_target = T_meet_target @ self._edge_T(frame, int(stamp_ns))
        return invert(T_meet_target) @ T_meet_source

    def can_transform(self, target: str, source: str, stamp_ns: int | None = None) -> bool:
        """Whether :meth:`lookup` would answer."""
        try:
            self.lookup(target, source, stamp_ns)
        except TfLookupError:
            return False
        return True

    # -- internals ---------------------------------------------------------------------------------------------

    def _ancestors(self, frame: str) -> list[str]:
        """``frame`` and its ancestors up to its root (no check that ``frame`` is known)."""
        chain = [frame]
        while frame in self._edges:
            frame = self._edges[frame].parent
            chain.append(frame)
        return chain

    def _chain(self, frame: str) -> list[str]:
        """``frame`` and its ancestors up to its root; TfLookupError for a frame no edge names."""
        if frame not in self._edges and frame not in {e.parent for e in self._edges.values()}:
            raise TfLookupError(f"frame {frame!r} is unknown to the tf buffer", (frame, None))
        return self._ancestors(frame)

    def _edge_T(self, child: str, stamp_ns: int) -> np.ndarray:
        """``T_parent_child`` of the edge into ``child`` at ``stamp_ns``, interpolated between the bracketing
        samples."""
        edge = self._edges[child]
        if edge.static:
            return make_T(R_from_quat(edge.quats_xyzw[0]), edge.positions_m[0])
        stamps = edge.stamps_ns
        if not stamps or stamp_ns < stamps[0] or stamp_ns > stamps[-1]:
            span = f"[{stamps[0]}, {stamps[-1]}]" if stamps else "(empty)"
            raise TfExtrapolationError(
                f"edge {edge.parent} -> {child}: stamp {stamp_ns} ns is outside its history {span} ns",
                (edge.parent, child),
            )
        i = bisect.bisect_left(stamps, stamp_ns)
        if stamps[i] == stamp_ns:
            return make_T(R_from_quat(edge.quats_xyzw[i]), edge.positions_m[i])
        u = (stamp_ns - stamps[i - 1]) / (stamps[i] - stamps[i - 1])
        position = (1.0 - u) * edge.positions_m[i - 1] + u * edge.positions_m[i]
        quat = slerp(edge.quats_xyzw[i - 1], edge.quats_xyzw[i], u)
        return make_T(R_from_quat(quat), position)
