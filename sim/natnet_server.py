"""A NatNet 3.0 server on UDP (unicast), standing in for OptiTrack Motive.

Clients send requests to the command port: a connect gets the server info, a model-definition
request the marker sets and rigid bodies, a frame request the latest frame. Frames go to every
client heard from in the last ``client_timeout_s`` (connect or keep-alive), to the address its
requests came from (the client's command socket, as Motive does in unicast mode).
``drop(duration_s)`` makes the server go silent (fault injection). Encoding: sim/natnet_packets.py.

As Motive does, the server has its own high-resolution clock (``clock``, ``nn.SIM_CLOCK_HZ``, counted
from the server's start on ``now_ns``, the system clock), announces its frequency in the server info
and stamps each frame's transmit tick when it sends it.
"""

from __future__ import annotations

import logging
import socket
import threading
import time

from shared_attention.sim import natnet_packets as nn

log = logging.getLogger(__name__)


class NatNetServer:
    def __init__(
        self,
        host: str = "127.0.0.1",
        command_port: int = 1510,
        client_timeout_s: float = 10.0,
        model_definitions: bytes | None = None,
        clock: nn.TickClock | None = None,
        now_ns=time.time_ns,
    ):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        self.sock.bind((host, command_port))
        self.sock.settimeout(0.1)
        self.port = self.sock.getsockname()[1]
        self.client_timeout_s = client_timeout_s
        self.model_definitions = model_definitions or nn.model_definitions([], [])
        self.now_ns = now_ns
        self.clock = clock or nn.TickClock(nn.SIM_CLOCK_HZ, now_ns())
        self.clients: dict[tuple[str, int], float] = {}
        self.last_frame: bytes | None = None
        self.frames_sent = 0
        self.requests = 0
        self.bad_requests = 0
        self._silent_until = 0.0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="natnet-server", daemon=True)

    def start(self) -> NatNetServer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=1.0)
        self.sock.close()

    def drop(self, duration_s: float) -> None:
        """Go silent (no replies, no frames) for ``duration_s``."""
        self._silent_until = time.monotonic() + duration_s

    @property
    def silent(self) -> bool:
        return time.monotonic() < self._silent_until

    def send_frame(self, frame: bytes) -> int:
        """Send an encoded frame of data to every live client, stamped with its transmit tick; returns
        how many got it."""
        frame = nn.with_transmit_ticks(frame, self.clock.ticks(self.now_ns()))
        self.last_frame = frame
        if self.silent:
            return 0
        now = time.monotonic()
        with self._lock:
            for addr in [a for a, t in self.clients.items() if now - t > self.client_timeout_s]:
                del self.clients[addr]
            clients = list(self.clients)
        for addr in clients:
            try:
                self.sock.sendto(frame, addr)
                self.frames_sent += 1
            except OSError as e:  # a client that went away: forget it
                log.warning("NatNet: cannot send to %s: %s", addr, e)
                with self._lock:
                    self.clients.pop(addr, None)
        return len(clients)

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(65536)
            except (TimeoutError, BlockingIOError):
                continue
            except OSError:
                if self._stop.is_set():
                    return
                continue
            if self.silent:
                continue
            self._handle(data, addr)

    def _handle(self, data: bytes, addr: tuple[str, int]) -> None:
        req = nn.parse_request(data)
        if req is None:
            self.bad_requests += 1
            return
        self.requests += 1
        message_id, text = req
        reply: bytes | None = None
        if message_id in (nn.NAT_CONNECT, nn.NAT_KEEPALIVE):
            with self._lock:
                self.clients[addr] = time.monotonic()
            if message_id == nn.NAT_CONNECT:
                reply = nn.server_info(clock_hz=self.clock.hz)
        elif message_id == nn.NAT_DISCONNECT:
            with self._lock:
                self.clients.pop(addr, None)
        elif message_id == nn.NAT_REQUEST_MODELDEF:
            reply = self.model_definitions
        elif message_id == nn.NAT_REQUEST_FRAMEOFDATA:
            reply = self.last_frame
        else:
            self.bad_requests += 1
            reply = nn.packet(nn.NAT_UNRECOGNIZED_REQUEST, b"")
            log.info("NatNet: unsupported request %d %r from %s", message_id, text, addr)
        if reply is not None:
            try:
                self.sock.sendto(reply, addr)
            except OSError as e:
                log.warning("NatNet: cannot reply to %s: %s", addr, e)
