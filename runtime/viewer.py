"""A live rerun viewer for a session (``launch --viewer``, ``--web``; ``play --viewer``).

``--viewer`` spawns the native viewer, which also serves gRPC on a free loopback port; ``--web``
spawns a headless gRPC server with the browser viewer (``rerun --serve-web``). Every process of the
session then streams to ``rerun+http://127.0.0.1:<port>/proxy`` as well as to its file
(runtime/recording.py), and the launcher sends the default blueprint (runtime/rerun_blueprint.py).
Both bind to 127.0.0.1 only.
"""

from __future__ import annotations

import socket
import subprocess
import time
from dataclasses import dataclass

from shared_attention.runtime.recording import rerun_cli
from shared_attention.runtime.zenoh_session import free_tcp_port

KINDS = ("native", "web")
SETTLE_S = 1.5


@dataclass
class Viewer:
    kind: str
    proc: subprocess.Popen
    grpc_port: int
    web_port: int = 0

    @property
    def url(self) -> str:
        return f"rerun+http://127.0.0.1:{self.grpc_port}/proxy"

    @property
    def web_url(self) -> str:
        return f"http://127.0.0.1:{self.web_port}/?url={self.url}" if self.web_port else ""

    def stop(self) -> None:
        """Stop a web server; a native viewer window stays open for the user to close."""
        if self.kind == "web" and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


def start_viewer(kind: str, timeout_s: float = 15.0) -> Viewer:
    """Spawn the viewer and wait until its gRPC port accepts connections."""
    if kind not in KINDS:
        raise ValueError(f"viewer must be one of {KINDS}, got {kind!r}")
    grpc_port = free_tcp_port()
    argv = [rerun_cli(), "--bind", "127.0.0.1", "--port", str(grpc_port)]
    web_port = 0
    if kind == "web":
        web_port = free_tcp_port()
        argv += ["--serve-web", "--web-viewer-port", str(web_port)]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    hint = " (no display here? --web serves the viewer to a browser)" if kind == "native" else ""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError(f"rerun viewer exited with {proc.returncode} ({' '.join(argv)}){hint}")
        try:
            with socket.create_connection(("127.0.0.1", grpc_port), timeout=0.2):
                pass
        except OSError:
            time.sleep(0.1)
            continue
        try:  # a native viewer listens before it opens its window, and may die there
            proc.wait(SETTLE_S)
        except subprocess.TimeoutExpired:
            return Viewer(kind, proc, grpc_port, web_port)
        raise RuntimeError(f"rerun viewer exited with {proc.returncode} ({' '.join(argv)}){hint}")
    proc.kill()
    proc.wait(5)
    raise RuntimeError(f"rerun viewer did not listen on 127.0.0.1:{grpc_port} within {timeout_s:g} s")
