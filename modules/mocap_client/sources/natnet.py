"""OptiTrack Motive over NatNet (the ``natnet`` client library), unicast or multicast.

Gives the cap's markers (``markers="unlabelled"``: the point cloud, identified by the tracker;
``"labelled"``: the marker sets, named ``set:label``), and every rigid body as ``T_world_body``. The
model definitions (marker set names, rigid bodies' own marker layouts) are requested after connecting
and kept in ``descriptions``: a rigid body's layout can serve as the cap model. Motive streams Y up by
default (``up_axis="y"``); the simulator streams our Z-up world frame. A source that cannot connect,
or whose server goes silent for ``silence_s``, says so in ``status`` and reconnects every ``retry_s``.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Iterator

import numpy as np

from modules.mocap_client.sources.frame import SourceFrame, axis_rotation
from scene.transforms import T_from_pose

log = logging.getLogger(__name__)


class NatNetSource:
    def __init__(self, server: str = "127.0.0.1", local: str = "127.0.0.1", multicast: bool = False,
                 multicast_address: str = "239.255.42.99", command_port: int = 1510, data_port: int = 1511,
                 markers: str = "unlabelled", up_axis: str = "z", clock_hz: float = 1e9,
                 stamp: str = "server", retry_s: float = 1.0, silence_s: float = 2.0):
        if markers not in ("unlabelled", "labelled"):
            raise ValueError(f"natnet markers must be 'unlabelled' or 'labelled', got {markers!r}")
        self.kw = dict(server_ip_address=server, local_ip_address=local, multicast_address=multicast_address,
                       command_port=command_port, data_port=data_port, use_multicast=multicast)
        self.markers, self.R, self.clock_hz, self.stamp = markers, axis_rotation(up_axis), clock_hz, stamp
        self.retry_s, self.silence_s = retry_s, silence_s
        self.descriptions = None
        self._q: queue.Queue = queue.Queue(maxsize=1024)
        self.status: dict = {"kind": "natnet", "server": f"{server}:{command_port}",
                             "mode": "multicast" if multicast else "unicast", "connected": False,
                             "error": "", "frames": 0, "reconnects": 0}

    def _on_frame(self, df) -> None:
        try:
            self._q.put_nowait((time.time_ns(), df))
        except queue.Full:
            pass

    def _on_desc(self, desc) -> None:
        self.descriptions = desc

    def names(self) -> tuple[dict[int, str], list[tuple[str, tuple[str, ...]]]]:
        d = self.descriptions
        if d is None:
            return {}, []
        rbs = {rb.id_num: (rb.name or f"rb{rb.id_num}") for rb in d.rigid_bodies}
        return rbs, [(ms.name, tuple(ms.marker_names)) for ms in d.marker_sets]

    def convert(self, df, received_ns: int) -> SourceFrame:
        """A natnet ``DataFrame`` as a ``SourceFrame`` in our frame (m, Z up)."""
        rb_names, set_names = self.names()
        labels: list[str] | None = None
        if self.markers == "labelled":
            pts, labels = [], []
            for ms in df.marker_sets or ():
                names = dict(set_names).get(ms.model_name, ())
                for i, p in enumerate(ms.marker_pos_list):
                    pts.append(p)
                    labels.append(f"{ms.model_name}:{names[i] if i < len(names) else i + 1}")
            p = np.array(pts, dtype=float).reshape(-1, 3)
        else:
            p = np.array(df.unlabeled_marker_pos or (), dtype=float).reshape(-1, 3)
        p[np.all(p == 0.0, axis=1)] = np.nan  # Motive sends occluded markers at the origin
        p = p @ self.R.T
        M = np.eye(4)
        M[:3, :3] = self.R
        bodies, errors = {}, {}
        for rb in df.rigid_bodies or ():
            if rb.tracking_valid is False:
                continue
            try:
                T = M @ T_from_pose(rb.pos, rb.rot) @ M.T
            except ValueError:
                continue
            name = rb_names.get(rb.id_num, f"rb{rb.id_num}")
            bodies[name] = T
            errors[name] = float(rb.marker_error or 0.0)
        stamp = received_ns
        ticks = getattr(df.suffix, "stamp_camera_mid_exposure", None)
        if self.stamp == "server" and ticks:
            stamp = int(round(ticks * 1e9 / self.clock_hz))
        return SourceFrame(stamp, int(df.prefix.frame_number), p, labels, bodies, errors)

    def frames(self, stop: threading.Event) -> Iterator[SourceFrame]:
        """Frames until ``stop`` is set; connects, and reconnects after failure or silence."""
        while not stop.is_set():
            client = _client_class()(**self.kw)
            client.on_data_frame_received_event.handlers.append(self._on_frame)
            client.on_data_description_received_event.handlers.append(self._on_desc)
            try:
                client.connect(timeout=self.retry_s)
                client.request_modeldef()
                client.run_async()
            except (TimeoutError, OSError, Exception) as e:  # the library raises several kinds
                client.shutdown()
                self.status.update(connected=False, error=f"cannot connect: {type(e).__name__} {e}".strip())
                log.warning("natnet %s: %s; retrying in %.1f s", self.status["server"], self.status["error"],
                            self.retry_s)
                self.status["reconnects"] += 1
                stop.wait(self.retry_s)
                continue
            self.status.update(connected=True, error="")
            last = time.monotonic()
            try:
                while not stop.is_set():
                    try:
                        received, df = self._q.get(timeout=0.1)
                    except queue.Empty:
                        if time.monotonic() - last > self.silence_s:
                            self.status.update(connected=False, error=f"no frame for {self.silence_s:g} s")
                            log.warning("natnet %s: silent, reconnecting", self.status["server"])
                            break
                        continue
                    last = time.monotonic()
                    if self.descriptions is None:
                        client.request_modeldef()
                    self.status["frames"] += 1
                    try:
                        yield self.convert(df, received)
                    except (ValueError, TypeError, AttributeError) as e:
                        self.status["error"] = f"bad frame: {e}"
            finally:
                client.shutdown()
            self.status["reconnects"] += 1


def _client_class():
    """``natnet.NatNetClient`` whose unicast data socket binds on ``local_ip_address``.

    natnet 0.3 binds that socket on 0.0.0.0 (all interfaces) in unicast mode, where frames come
    back on the command socket anyway: it would accept packets from any host. Found by
    tests/test_security_loopback.py; multicast keeps the library's own binding.
    """
    from natnet import NatNetClient

    class LocalNatNetClient(NatNetClient):
        def _NatNetClient__create_data_socket(self, port):  # the library's private method, name-mangled
            if self._NatNetClient__use_multicast:
                return super()._NatNetClient__create_data_socket(port)
            return self._NatNetClient__create_socket(self._NatNetClient__local_ip_address, 0)

    return LocalNatNetClient
