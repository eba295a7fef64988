"""OptiTrack Motive over NatNet (the ``natnet`` client library), unicast or multicast.

What Motive sends (NatNet 3.0, Motive 2.1, read from real captures; 4.0/4.1 for Motive 3):

- Server info: NatNet version and the frequency of Motive's high-resolution clock (3 312 787 Hz in
  one capture, not 1e9). Each frame carries three ticks of that clock: camera mid-exposure, data
  received, transmit. A frame is stamped with its mid-exposure tick mapped onto our system clock
  (``clock_map.ClockMap``: offset from the transmit tick, lower envelope, drift followed; the frames
  waiting in the queue are all sampled before any is stamped, and the first 0.25 s of frames are held
  until the estimate has seen them all, so that a backlog at start-up or after a stall does not bias
  the offset; a frame whose stamp would not be after the last one, after a clock step, is
  dropped and counted in ``dropped_stamp_back``). ``status["latency_ms"]`` is Motive's own latency
  (transmit minus mid-exposure).
- Positions in metres, Y up by default (Motive's "Up axis" setting; ``up_axis="z"`` for Z-up).
- Markers (``markers="unlabelled"``): NatNet's rules. A labelled-list marker whose id has model id 0
  (high 16 bits) is unlabelled; a legacy "other markers" entry is unlabelled only when it belongs to
  no asset (is not also a labelled marker of a model): in real frames that list holds the rigid
  bodies' own markers. ``markers="labelled"``: the marker sets, named ``set:label``.
- Rigid bodies as ``T_world_body``, by name; ``SourceFrame.rigid_body_ids`` maps ids to names.

A source that cannot connect, whose server goes silent for ``silence_s``, sends packets that do not
decode (counted in ``bad_packets``), or speaks a NatNet version the library cannot decode, says so
in ``status`` (``connected: false``, ``error``) and reconnects every ``retry_s``.
"""

from __future__ import annotations

import logging
import queue
import struct
import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
from shared_attention.modules.mocap_client.clock_map import ClockMap
from shared_attention.modules.mocap_client.sources.frame import SourceFrame, axis_rotation
from shared_attention.scene.transforms import T_from_pose

log = logging.getLogger(__name__)

#: NatNet versions the ``natnet`` 0.3 package decodes (frames and model definitions): [3.0, 4.2).
SUPPORTED = ((3, 0), (4, 2))
NAT_SERVERINFO, NAT_FRAMEOFDATA = 1, 7
HOLD_MAX_S = 0.5  # frames held for the clock estimate at most this long (a stream that stops early)
#: unicast keep-alives at most this often: the library sends one before each packet it waits for (a
#: frame's arrival, 120 a second, or its 0.1 s receive timeout); a server forgets a client after
#: seconds of silence (Motive's, the simulator's ``client_timeout_s``)
KEEPALIVE_S = 0.1


class NatNetVersionError(RuntimeError):
    """The server speaks a NatNet version this client cannot decode."""


def check_version(version: tuple[int, ...], app: str = "", server_version: tuple[int, ...] = ()) -> None:
    v = tuple(version[:2])
    if not SUPPORTED[0] <= v < SUPPORTED[1]:
        who = f" ({app} {'.'.join(map(str, server_version))})" if app else ""
        raise NatNetVersionError(
            f"the server{who} speaks NatNet {'.'.join(map(str, version))}: this client (natnet 0.3) decodes "
            f"NatNet 3.0 to 4.1 only; set Motive's streaming to a supported NatNet version"
        )


def parse_server_info_extra(packet: bytes) -> dict:
    """What the library leaves out of a NatNet 3+ server-info packet: the clock frequency, data port and
    multicast group (after the 256-byte name and the two 4-byte versions)."""
    payload = memoryview(packet)[4:]
    out = {
        "app": bytes(payload[:256]).split(b"\0", 1)[0].decode("utf-8", "replace"),
        "server_version": tuple(payload[256:260]),
        "natnet_version": tuple(payload[260:264]),
    }
    if len(payload) >= 264 + 8:
        out["clock_hz"] = struct.unpack_from("<Q", payload, 264)[0]
    if len(payload) >= 264 + 15:
        port, mc = struct.unpack_from("<HB", payload, 272)
        out.update(data_port=port, multicast=bool(mc), multicast_address=".".join(map(str, payload[275:279])))
    return out


def unlabelled_points(df) -> np.ndarray:
    """NatNet's unlabelled markers, (N, 3): labelled-list entries of model id 0 (not occluded), plus
    legacy "other markers" that coincide with no labelled-list marker (those belong to an asset, or
    are the same unlabelled marker twice). One numpy pass over the frame's markers."""
    labelled = df.labeled_markers or ()
    S = np.array([m.pos for m in labelled], dtype=float).reshape(-1, 3)
    keep = [m.model_id == 0 and not (m.param is not None and m.param & 0x01) for m in labelled]
    own = S[np.array(keep, dtype=bool)] if labelled else S
    U = np.array(df.unlabeled_marker_pos or (), dtype=float).reshape(-1, 3)
    if len(S) and len(U):
        U = U[~(np.abs(U[:, None, :] - S[None, :, :]).max(axis=2) < 1e-5).any(axis=1)]
    return np.concatenate([own, U])


class NatNetSource:
    def __init__(
        self,
        server: str = "127.0.0.1",
        local: str = "127.0.0.1",
        multicast: bool = False,
        multicast_address: str = "239.255.42.99",
        command_port: int = 1510,
        data_port: int = 1511,
        markers: str = "unlabelled",
        up_axis: str = "y",
        stamp: str = "server",
        retry_s: float = 1.0,
        silence_s: float = 2.0,
        now_ns: Callable[[], int] = time.time_ns,
    ):
        if markers not in ("unlabelled", "labelled"):
            raise ValueError(f"natnet markers must be 'unlabelled' or 'labelled', got {markers!r}")
        if stamp not in ("server", "received"):
            raise ValueError(f"natnet stamp must be 'server' or 'received', got {stamp!r}")
        self.kw = dict(
            server_ip_address=server,
            local_ip_address=local,
            multicast_address=multicast_address,
            command_port=command_port,
            data_port=data_port,
            use_multicast=multicast,
        )
        self.markers, self.R, self.stamp = markers, axis_rotation(up_axis), stamp
        self.up_axis = up_axis
        self.retry_s, self.silence_s, self.now_ns = retry_s, silence_s, now_ns
        self.descriptions = None
        self.server: dict = {}
        self.clock: ClockMap | None = None
        self._q: queue.Queue = queue.Queue(maxsize=1024)
        self._bad: queue.SimpleQueue = queue.SimpleQueue()
        self._last_stamp_ns = 0
        self.status: dict = {
            "kind": "natnet",
            "server": f"{server}:{command_port}",
            "mode": "multicast" if multicast else "unicast",
            "up_axis": up_axis,
            "connected": False,
            "error": "",
            "last_error": "",
            "frames": 0,
            "reconnects": 0,
            "bad_packets": 0,
            "dropped_stamp_back": 0,
            "natnet": "",
            "clock_hz": 0,
            "latency_ms": None,
            "drift_ppm": 0.0,
        }

    # --- callbacks from the library's receive threads -------------------------------------------------

    def _on_frame(self, df) -> None:
        try:
            self._q.put_nowait((self.now_ns(), df))
        except queue.Full:
            pass

    def _on_desc(self, desc) -> None:
        self.descriptions = desc

    def _on_server_info(self, info: dict) -> None:
        self.server = info

    def _on_bad_packet(self, error: str) -> None:
        self._bad.put(error)

    # --- conversion ---------------------------------------------------------------------------------

    def names(self) -> tuple[dict[int, str], list[tuple[str, tuple[str, ...]]]]:
        d = self.descriptions
        if d is None:
            return {}, []
        rbs = {rb.id_num: (rb.name or f"rb{rb.id_num}") for rb in d.rigid_bodies}
        return rbs, [(ms.name, tuple(ms.marker_names)) for ms in d.marker_sets]

    def rigid_body_markers(self, name_or_id: str) -> tuple[list[str | None], np.ndarray] | None:
        """A rigid body's own marker layout (names, (N, 3) in its frame, our axes), from the model definitions."""
        d = self.descriptions
        for rb in d.rigid_bodies if d is not None else ():
            if name_or_id in (rb.name, str(rb.id_num)):
                p = np.array([m.pos for m in rb.markers], dtype=float).reshape(-1, 3) @ self.R.T
                return [m.name for m in rb.markers], p
        return None

    def _ticks(self, df) -> tuple[int, int, int] | None:
        s = df.suffix
        mid, tx = getattr(s, "stamp_camera_mid_exposure", None), getattr(s, "stamp_transmit", None)
        clock_hz = self.server.get("clock_hz")
        if self.stamp != "server" or not clock_hz or not mid or not tx:
            return None
        return int(clock_hz), int(mid), int(tx)

    def clock_sample(self, df, received_ns: int) -> None:
        """Feed the clock map's estimate with a frame's transmit tick and arrival time."""
        t = self._ticks(df)
        if t is None:
            return
        clock_hz, mid, tx = t
        if self.clock is None or self.clock.clock_hz != clock_hz:
            self.clock = ClockMap(clock_hz)
        self.clock.observe(tx, received_ns)
        self.status["latency_ms"] = round((tx - mid) * 1e3 / clock_hz, 3)
        self.status["drift_ppm"] = round(self.clock.drift_ppm, 2)

    def stamp_frame(self, df, received_ns: int) -> int:
        """The frame's mid-exposure time on our system clock (ns), once ``clock_sample`` has seen it;
        the received time without a clock."""
        t = self._ticks(df)
        if t is None or self.clock is None:
            return received_ns
        try:
            self.clock.advance(t[1])
        except ValueError:
            return received_ns
        return self.clock.to_system_ns(t[1])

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
            p = unlabelled_points(df)
        p[np.all(p == 0.0, axis=1)] = np.nan  # Motive sends occluded markers at the origin
        p = p @ self.R.T
        M = np.eye(4)
        M[:3, :3] = self.R
        bodies, errors, ids = {}, {}, {}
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
            ids[int(rb.id_num)] = name
        stamp = self.stamp_frame(df, received_ns)
        return SourceFrame(stamp, int(df.prefix.frame_number), p, labels, bodies, errors, ids)

    # --- the receive loop ---------------------------------------------------------------------------

    def _connect(self):
        while True:  # bad packets of a connection already given up are not this one's
            try:
                self._bad.get_nowait()
            except queue.Empty:
                break
        client = _client_class()(**self.kw)
        client.on_data_frame_received_event.handlers.append(self._on_frame)
        client.on_data_description_received_event.handlers.append(self._on_desc)
        client.sa_on_server_info = self._on_server_info
        client.sa_on_bad_packet = self._on_bad_packet
        try:
            client.connect(timeout=self.retry_s)
            info = self.server
            check_version(
                tuple(info.get("natnet_version", ())), info.get("app", ""), tuple(info.get("server_version", ()))
            )
            client.sa_decode = True
            client.request_modeldef()
            client.run_async()
        except BaseException:
            client.shutdown()
            raise
        return client

    def _fail(self, error: str, stop: threading.Event) -> None:
        self.status.update(connected=False, error=error, last_error=error)
        self.status["reconnects"] += 1
        log.warning("natnet %s: %s; reconnecting in %.1f s", self.status["server"], error, self.retry_s)
        stop.wait(self.retry_s)

    def _emit(self, batch: list) -> Iterator[SourceFrame]:
        """Stamp and convert frames whose clock samples were all taken; drop those stamped back."""
        for received, df in batch:
            self.status["frames"] += 1
            try:
                f = self.convert(df, received)
            except (ValueError, TypeError, AttributeError) as e:
                self.status["bad_packets"] += 1
                self.status["error"] = f"bad frame: {e}"
                continue
            if f.stamp_ns <= self._last_stamp_ns:  # a clock step back: the tracker needs increasing stamps
                self.status["dropped_stamp_back"] += 1
                continue
            self._last_stamp_ns = f.stamp_ns
            yield f

    def frames(self, stop: threading.Event) -> Iterator[SourceFrame]:
        """Frames until ``stop`` is set; connects, and reconnects after failure, garbage or silence."""
        while not stop.is_set():
            try:
                client = self._connect()
            except NatNetVersionError as e:
                self._fail(str(e), stop)
                continue
            except Exception as e:  # the library raises several kinds (TimeoutError, socket errors)
                self._fail(f"cannot connect: {type(e).__name__} {e}".strip(), stop)
                continue
            v = self.server.get("natnet_version", ())
            self.status.update(
                connected=True, error="", natnet=".".join(map(str, v)), clock_hz=int(self.server.get("clock_hz") or 0)
            )
            last = time.monotonic()
            error = ""
            pending: list = []
            held_since = time.monotonic()
            try:
                while not stop.is_set():
                    try:
                        bad = self._bad.get_nowait()
                    except queue.Empty:
                        bad = None
                    if bad is not None:
                        self.status["bad_packets"] += 1
                        error = f"bad packet ({bad}): receive path restarted"
                        break
                    if not client.sa_threads_alive():
                        error = "the natnet receive thread died: receive path restarted"
                        break
                    try:
                        received, df = self._q.get(timeout=0.1)
                    except queue.Empty:
                        if pending and time.monotonic() - held_since >= HOLD_MAX_S:
                            batch, pending = pending, []
                            yield from self._emit(batch)
                        if time.monotonic() - last > self.silence_s:
                            error = f"no frame for {self.silence_s:g} s (server silent)"
                            break
                        continue
                    last = time.monotonic()
                    if not pending:
                        held_since = last
                    if self.descriptions is None:
                        client.request_modeldef()
                    # every frame already waiting goes through the clock map first: after a stall (a
                    # backlog in the socket) the last one waited least, and the offset is the lower envelope
                    batch = [(received, df)]
                    while True:
                        try:
                            batch.append(self._q.get_nowait())
                        except queue.Empty:
                            break
                    for received, df in batch:
                        try:
                            self.clock_sample(df, received)
                        except (ValueError, TypeError, AttributeError):
                            pass
                    pending.extend(batch)
                    if (
                        self.clock is not None
                        and not self.clock.settled()
                        and time.monotonic() - held_since < HOLD_MAX_S
                    ):
                        continue  # the first 0.25 s: held until the offset estimate has seen them all
                    batch, pending = pending, []
                    yield from self._emit(batch)
            finally:
                client.shutdown()
            if error:
                self._fail(error, stop)
            else:
                self.status["reconnects"] += 1


def _client_class():
    """``natnet.NatNetClient`` hardened for real packets.

    - Its unicast data socket binds on ``local_ip_address``: natnet 0.3 binds it on 0.0.0.0 (all
      interfaces) in unicast mode, where frames come back on the command socket anyway, so it would
      accept packets from any host (found by tests/test_security_loopback.py). Multicast keeps the
      library's own binding.
    - A packet that does not decode (the library raises, e.g. UnicodeDecodeError, and its receive
      thread would die) is reported through ``sa_on_bad_packet`` and dropped.
    - The server info's clock frequency (which the library does not read) goes to ``sa_on_server_info``.
    - Frames are decoded only once the NatNet version is known to be supported (``sa_decode``).
    - Unicast keep-alives go at most every ``KEEPALIVE_S``, not one before each packet received.
    """
    from natnet import NatNetClient

    class LocalNatNetClient(NatNetClient):
        sa_decode = False
        sa_next_keepalive_s = 0.0
        sa_on_server_info: Callable[[dict], None] | None = None
        sa_on_bad_packet: Callable[[str], None] | None = None

        def _NatNetClient__create_data_socket(self, port):  # the library's private methods, name-mangled
            if self._NatNetClient__use_multicast:
                return super()._NatNetClient__create_data_socket(port)
            return self._NatNetClient__create_socket(self._NatNetClient__local_ip_address, 0)

        def _NatNetClient__process_message(self, buffer) -> None:
            data = buffer.data
            try:
                message_id = struct.unpack_from("<H", data)[0]
                if message_id == NAT_SERVERINFO and self.sa_on_server_info is not None:
                    self.sa_on_server_info(parse_server_info_extra(bytes(data)))
                if message_id == NAT_FRAMEOFDATA and not self.sa_decode:
                    return
                super()._NatNetClient__process_message(buffer)
            except Exception as e:  # noqa: BLE001 - whatever the decoder raises, the thread must live
                if self.sa_on_bad_packet is not None:
                    self.sa_on_bad_packet(f"{type(e).__name__}: {e}"[:200])

        def _NatNetClient__process_socket(self, in_socket, recv_buffer_size=64 * 1024, send_keep_alive=False):
            if send_keep_alive:  # the library's keep-alive, spaced by KEEPALIVE_S instead of one a packet
                now = time.monotonic()
                send_keep_alive = now >= self.sa_next_keepalive_s
                if send_keep_alive:
                    self.sa_next_keepalive_s = now + KEEPALIVE_S
            return super()._NatNetClient__process_socket(in_socket, recv_buffer_size, send_keep_alive)

        def sa_threads_alive(self) -> bool:
            threads = (self._NatNetClient__data_thread, self._NatNetClient__command_thread)
            return all(t is None or t.is_alive() for t in threads)

    return LocalNatNetClient
