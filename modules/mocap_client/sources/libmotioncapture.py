"""Vicon, OptiTrack, Qualisys, VRPN (and "mock") rigid bodies through libmotioncapture.

For labs whose vendor software already tracks the cap as a rigid body: each frame gives
``T_world_body`` per rigid body; the component maps a body to a person (``T_body_head`` identity by
default). Connecting to an absent server blocks inside C++, so the connection runs in a daemon thread
that is abandoned (never joined) when it does not answer within ``connect_timeout_s``; the source
then says so and retries.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
from shared_attention.modules.mocap_client.sources.frame import SourceFrame, axis_rotation

log = logging.getLogger(__name__)


def _connect_in_thread(kind: str, cfg: dict[str, str], timeout_s: float):
    box: dict = {}

    def run() -> None:
        try:
            import motioncapture

            box["mc"] = motioncapture.connect(kind, cfg)
        except Exception as e:  # C++ exceptions arrive as RuntimeError
            box["error"] = e

    th = threading.Thread(target=run, name=f"motioncapture-connect-{kind}", daemon=True)
    th.start()
    th.join(timeout_s)
    if th.is_alive():
        raise TimeoutError(f"{kind} did not answer within {timeout_s:g} s")
    if "error" in box:
        raise ConnectionError(str(box["error"]))
    return box["mc"]


class LibMotionCaptureSource:
    def __init__(
        self,
        kind: str,
        hostname: str = "localhost",
        options: dict[str, str] | None = None,
        up_axis: str = "z",
        connect_timeout_s: float = 5.0,
        retry_s: float = 2.0,
        now_ns: Callable[[], int] = time.time_ns,
    ):
        self.kind, self.cfg = kind, {"hostname": hostname, **(options or {})}
        self.now_ns = now_ns  # the component's clock: corrected to the router host's on several hosts
        self.R = axis_rotation(up_axis)
        self.connect_timeout_s, self.retry_s = connect_timeout_s, retry_s
        self.status: dict = {
            "kind": f"libmotioncapture/{kind}",
            "server": hostname,
            "connected": False,
            "error": "",
            "frames": 0,
        }

    def convert(self, bodies: dict, frame_number: int) -> SourceFrame:
        M = np.eye(4)
        M[:3, :3] = self.R
        out = {}
        for name, rb in bodies.items():
            q = rb.rotation
            x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
            n = np.sqrt(x * x + y * y + z * z + w * w)
            p = np.asarray(rb.position, dtype=float)
            if not (np.isfinite(n) and n > 1e-6 and np.all(np.isfinite(p))):
                continue
            x, y, z, w = x / n, y / n, z / n, w / n
            R = np.array(
                [
                    [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
                ]
            )
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, p
            out[str(name)] = M @ T @ M.T
        return SourceFrame(self.now_ns(), frame_number, np.zeros((0, 3)), None, out)

    def frames(self, stop: threading.Event) -> Iterator[SourceFrame]:
        while not stop.is_set():
            try:
                mc = _connect_in_thread(self.kind, self.cfg, self.connect_timeout_s)
            except (TimeoutError, ConnectionError) as e:
                self.status.update(connected=False, error=str(e))
                log.warning("libmotioncapture %s: %s; retrying in %.1f s", self.kind, e, self.retry_s)
                stop.wait(self.retry_s)
                continue
            self.status.update(connected=True, error="")
            k = 0
            while not stop.is_set():
                try:
                    mc.waitForNextFrame()
                    bodies = mc.rigidBodies
                except Exception as e:
                    self.status.update(connected=False, error=f"lost: {e}")
                    break
                k += 1
                self.status["frames"] = k
                yield self.convert(bodies, k)
