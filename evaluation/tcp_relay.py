"""A userspace TCP relay that delays each direction by a fixed time (the kernel's netem is not
available on the test machines): ``python -m evaluation.tcp_relay --listen 127.0.0.1:7448
--to 10.77.0.1:7447 --delay-ms 5``.

Every chunk read from one side is written to the other ``delay`` after it was read, in order (a
thread per direction: its sleep keeps the delay to about 0.1 ms, where an event loop's timers
round up to the millisecond and make the two ways differ, the very asymmetry a clock exchange
cannot see); a connection closed on one side is closed on the other. One connection upstream per connection
accepted (Zenoh opens one TCP link per session), so a reconnect goes through as well.

The relay stands for the network, which takes no processor time from the hosts it joins (netem
delays in the kernel's softirq, above every process): it runs at ``--niceness`` (default -10,
above the loop's ``LOOP_NICENESS``) where allowed, so that on two shared cores the loop's
processes do not queue the link behind them and the delay stays the one asked for.
"""

from __future__ import annotations

import argparse
import os
import queue
import socket
import sys
import threading
import time

from shared_attention.runtime.stop_signals import stop_on_signals

#: above the loop's processes (runtime/priority.py LOOP_NICENESS = -5): the link is not on the hosts' cores
RELAY_NICENESS = -10


def _addr(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT")
    return host, int(port)


def _shut(sock: socket.socket, how: int) -> None:
    try:
        sock.shutdown(how)  # also wakes a recv blocked on it in another thread
    except OSError:
        pass


def _pump(src: socket.socket, dst: socket.socket, delay_s: float) -> None:
    """``src`` -> ``dst``, each chunk written ``delay_s`` after it was read, in order. At the end
    ``dst`` is shut both ways (the other direction reads its end there, flushes what it holds into
    ``src`` and ends) and ``src`` for reading (this direction's reader ends)."""
    chunks: queue.SimpleQueue[tuple[float, bytes]] = queue.SimpleQueue()

    def read() -> None:
        try:
            while data := src.recv(65536):
                chunks.put((time.monotonic() + delay_s, data))
        except OSError:
            pass
        chunks.put((time.monotonic() + delay_s, b""))

    threading.Thread(target=read, name="relay-read", daemon=True).start()
    try:
        while True:
            due, data = chunks.get()
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)  # a thread's sleep: to ~0.1 ms, where an event loop rounds up to 1 ms
            if not data:
                break
            dst.sendall(data)
    except OSError:
        pass
    finally:
        _shut(dst, socket.SHUT_RDWR)
        _shut(src, socket.SHUT_RD)


class Relay:
    """Accepts on ``listen``; each connection gets one upstream to ``to`` and a pump each way."""

    def __init__(self, listen: tuple[str, int], to: tuple[str, int], delay_s: float):
        self.to, self.delay_s = to, delay_s
        self.server = socket.create_server(listen, reuse_port=False)
        self.server.settimeout(0.2)
        self.stop = threading.Event()
        self._live: set[socket.socket] = set()
        self._lock = threading.Lock()

    def serve(self) -> None:
        while not self.stop.is_set():
            try:
                conn, _ = self.server.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            threading.Thread(target=self._handle, args=(conn,), name="relay-conn", daemon=True).start()
        self.server.close()
        with self._lock:
            for sock in self._live:
                try:
                    sock.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass

    def _handle(self, conn: socket.socket) -> None:
        try:
            up = socket.create_connection(self.to, timeout=5.0)
        except OSError:
            conn.close()
            return
        up.settimeout(None)
        conn.settimeout(None)
        for sock in (conn, up):
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        with self._lock:
            self._live |= {conn, up}
        back = threading.Thread(target=_pump, args=(up, conn, self.delay_s), name="relay-back", daemon=True)
        back.start()
        _pump(conn, up, self.delay_s)
        back.join()
        with self._lock:
            self._live -= {conn, up}
        conn.close()
        up.close()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m evaluation.tcp_relay")
    p.add_argument("--listen", type=_addr, required=True)
    p.add_argument("--to", type=_addr, required=True)
    p.add_argument("--delay-ms", type=float, default=0.0)
    p.add_argument("--niceness", type=int, default=RELAY_NICENESS, help="the relay's niceness, where allowed")
    a = p.parse_args(argv)
    if not 0 <= a.delay_ms <= 10_000:
        print("error: --delay-ms must be in [0, 10000]", file=sys.stderr)
        return 2
    if not -20 <= a.niceness <= 19:
        print("error: --niceness must be in [-20, 19]", file=sys.stderr)
        return 2
    try:
        os.setpriority(os.PRIO_PROCESS, 0, a.niceness)
    except OSError as e:
        print(f"relay: niceness {a.niceness} not allowed ({e.strerror}); running at {os.nice(0)}", file=sys.stderr)
    try:
        relay = Relay(a.listen, a.to, a.delay_ms / 1e3)
    except OSError as e:
        print(f"error: cannot listen on {a.listen[0]}:{a.listen[1]}: {e.strerror}", file=sys.stderr)
        return 1
    stop_on_signals(relay.stop)
    print(f"relay {a.listen[0]}:{a.listen[1]} -> {a.to[0]}:{a.to[1]} delay {a.delay_ms:g} ms each way", flush=True)
    relay.serve()
    return 0


if __name__ == "__main__":
    sys.exit(main())
