"""The logged frames' marker clouds and head poses, sent to rerun as columns.

A ``rr.log`` of a cloud or a transform costs its Python conversion every call (~120 us each on the
2-core machine, several times that after the idle gap between two frames); one ``send_columns``
of ten frames costs about as much as two such calls. ``FrameColumns`` keeps what each logged frame
shows (the cloud, each person's ``T_world_head``) and ``send`` writes them on the same ``time``
timeline at their frames' stamps: the recording holds the same rows; a live viewer sees them up
to ``FRAMES_PER_SEND`` logged frames late (1 s at the default 10 Hz).
"""

from __future__ import annotations

import threading

import numpy as np
import rerun as rr
from shared_attention.runtime.rerun_blueprint import TIMELINE

#: logged frames kept before a send (``--rr-every 12`` logs 10 of the 120 frames a second)
FRAMES_PER_SEND = 10
MARKERS_PATH = "world/mocap/markers"
MARKER_RADIUS_M = 0.006


def head_path(person: str) -> str:
    return f"world/{person}/head"


def warm_up() -> None:
    """rerun's column API imports its table libraries on first use (~0.2-0.4 s): done before the
    first frame (the fork server's preload), never on the marker-to-head-pose path."""
    rr.Points3D.columns(positions=np.zeros((1, 3)), radii=np.full(1, MARKER_RADIUS_M)).partition([1])
    rr.Transform3D.columns(translation=np.zeros((1, 3)), mat3x3=np.eye(3)[None])


class FrameColumns:
    """Clouds and head poses of logged frames, until ``send``."""

    def __init__(self, frames_per_send: int = FRAMES_PER_SEND):
        self.frames_per_send = max(1, int(frames_per_send))
        self._stamps: list[int] = []
        self._clouds: list[np.ndarray] = []
        self._heads: dict[str, tuple[list[int], list[np.ndarray]]] = {}  # person -> stamps, T_world_head
        self._lock = threading.Lock()  # frames come on the port's thread, the last send at teardown

    def add(self, stamp_ns: int, points_m: np.ndarray, heads: dict[str, np.ndarray]) -> bool:
        """One logged frame: its finite points (M, 3) and each person's ``T_world_head`` (4, 4);
        True when ``frames_per_send`` frames are kept (time to ``send``)."""
        p = np.asarray(points_m, dtype=float).reshape(-1, 3)
        with self._lock:
            self._stamps.append(int(stamp_ns))
            self._clouds.append(p[np.all(np.isfinite(p), axis=1)])
            for person, T in heads.items():
                stamps, poses = self._heads.setdefault(person, ([], []))
                stamps.append(int(stamp_ns))
                poses.append(np.array(T, dtype=float))
            return len(self._stamps) >= self.frames_per_send

    def __len__(self) -> int:
        return len(self._stamps)

    def send(self, stream) -> int:
        """Every kept frame to ``stream`` (one call for the clouds, one a person); how many frames."""
        with self._lock:
            stamps_ns, clouds, heads = self._stamps, self._clouds, self._heads
            self._stamps, self._clouds, self._heads = [], [], {}
        if stamps_ns:
            lengths = [len(c) for c in clouds]
            points = np.concatenate(clouds) if sum(lengths) else np.zeros((0, 3))
            stream.send_columns(
                MARKERS_PATH,
                indexes=[_time(stamps_ns)],
                columns=rr.Points3D.columns(positions=points, radii=np.full(len(points), MARKER_RADIUS_M)).partition(
                    lengths
                ),
            )
        for person, (stamps, poses) in heads.items():
            if stamps:
                T = np.array(poses)
                stream.send_columns(
                    head_path(person),
                    indexes=[_time(stamps)],
                    columns=rr.Transform3D.columns(translation=T[:, :3, 3], mat3x3=T[:, :3, :3]),
                )
        return len(stamps_ns)


def _time(stamps_ns: list[int]) -> rr.TimeColumn:
    return rr.TimeColumn(TIMELINE, timestamp=np.array(stamps_ns, dtype="datetime64[ns]"))
