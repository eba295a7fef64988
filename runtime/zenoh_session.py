"""Zenoh sessions: loopback only and multicast scouting off by default.

On one machine the launcher runs a router on ``tcp/127.0.0.1:PORT`` and every component is a
client of it. ``--zenoh-config FILE`` replaces all of this by a standard Zenoh JSON5 file (e.g. a
client of a ``zenohd`` router on the network, with TLS: docs/DEPLOYMENT.md).
"""

from __future__ import annotations

import json
import os
import socket

import zenoh

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"


def router_endpoint() -> str:
    return os.environ.get("SA_ROUTER", DEFAULT_ROUTER)


def client_config(endpoint: str | None = None, config_file: str | None = None) -> zenoh.Config:
    if config_file:
        return zenoh.Config.from_file(config_file)
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([endpoint or router_endpoint()]))
    c.insert_json5("connect/timeout_ms", '{"client": -1}')
    c.insert_json5("connect/exit_on_failure", '{"client": false}')
    _local_only(c)
    return c


def router_config(endpoint: str | None = None, config_file: str | None = None) -> zenoh.Config:
    if config_file:
        return zenoh.Config.from_file(config_file)
    c = zenoh.Config()
    c.insert_json5("mode", '"router"')
    c.insert_json5("listen/endpoints", json.dumps([endpoint or router_endpoint()]))
    _local_only(c)
    return c


def _local_only(c: zenoh.Config) -> None:
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    c.insert_json5("adminspace/enabled", "false")


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def open_client(endpoint: str | None = None, config_file: str | None = None) -> zenoh.Session:
    return zenoh.open(client_config(endpoint, config_file))
