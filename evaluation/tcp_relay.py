"""A userspace TCP relay that delays each direction by a fixed time (the kernel's netem is not
available on the test machines): ``python -m evaluation.tcp_relay --listen 127.0.0.1:7448
--to 10.77.0.1:7447 --delay-ms 5``.

Every chunk read from one side is written to the other ``delay`` after it was read, in order; a
connection closed on one side is closed on the other. One connection upstream per connection
accepted (Zenoh opens one TCP link per session), so a reconnect goes through as well.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import socket
import sys
import time


def _addr(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT")
    return host, int(port)


async def _pump(reader: asyncio.StreamReader, writer: asyncio.StreamWriter, delay_s: float) -> None:
    queue: asyncio.Queue = asyncio.Queue()

    async def read() -> None:
        try:
            while data := await reader.read(65536):
                queue.put_nowait((time.monotonic() + delay_s, data))
        except (ConnectionError, OSError):
            pass
        queue.put_nowait((time.monotonic() + delay_s, b""))

    async def write() -> None:
        try:
            while True:
                due, data = await queue.get()
                wait = due - time.monotonic()
                if wait > 0:
                    await asyncio.sleep(wait)
                if not data:
                    break
                writer.write(data)
                await writer.drain()
        except (ConnectionError, OSError):
            pass
        finally:
            writer.close()

    await asyncio.gather(read(), write())


async def serve(listen: tuple[str, int], to: tuple[str, int], delay_s: float) -> None:
    async def handle(r_in: asyncio.StreamReader, w_in: asyncio.StreamWriter) -> None:
        try:
            r_out, w_out = await asyncio.wait_for(asyncio.open_connection(*to), 5.0)
        except (TimeoutError, OSError):
            w_in.close()
            return
        for w in (w_in, w_out):
            sock = w.get_extra_info("socket")
            if sock is not None:
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            await asyncio.gather(_pump(r_in, w_out, delay_s), _pump(r_out, w_in, delay_s))
        except asyncio.CancelledError:  # the relay stops
            for w in (w_in, w_out):
                w.close()

    server = await asyncio.start_server(handle, *listen)
    print(f"relay {listen[0]}:{listen[1]} -> {to[0]}:{to[1]} delay {delay_s * 1e3:g} ms each way", flush=True)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    async with server:
        await stop.wait()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m evaluation.tcp_relay")
    p.add_argument("--listen", type=_addr, required=True)
    p.add_argument("--to", type=_addr, required=True)
    p.add_argument("--delay-ms", type=float, default=0.0)
    a = p.parse_args(argv)
    if not 0 <= a.delay_ms <= 10_000:
        print("error: --delay-ms must be in [0, 10000]", file=sys.stderr)
        return 2
    asyncio.run(serve(a.listen, a.to, a.delay_ms / 1e3))
    return 0


if __name__ == "__main__":
    sys.exit(main())
