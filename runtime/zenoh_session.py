"""Zenoh sessions: loopback only and multicast scouting off by default.

Zenoh keeps its own runtime threads; the router keeps Zenoh's default runtimes. A router's accepted
links are driven by its acceptor runtime's reactor (acc-0 wakes for every sample in), its receive
runtime (rx, two workers) routes and its transmit one (tx) writes: about 2100 wake-ups a second for
the face_to_face flows. All three on one runtime (``ZENOH_RUNTIME="(rx: (handover: acc), tx:
(handover: acc))"``) routed the same flows for 3.4 and 3.8 % of a core against 5.0 and 5.8 %
(alternated, a router and clients replaying those flows), but a sample fragmented through it (1.8 MB
with shared memory off) never arrived, 0 of 5, as with ``acc`` handed to ``rx`` or two workers: the
receive task waits for a free batch on the thread that would send one. With Zenoh's default runtimes
5 of 5 arrived; one receive worker, or tx handed to rx or acc, saved nothing measurable.

On one machine the launcher runs a router on a Unix socket in the user's private directory
(runtime/live_launches.py: no other local user can reach it). A component whose router runs on this
machine (that socket, or TCP on loopback) joins as a *peer* (as rmw_zenoh's nodes do with their
host's router): it listens on a socket of its own in the same directory, learns the other peers from
the router (gossip, one hop) and sends each subscriber its samples directly. The router then brokers
discovery and liveliness only; a sample no longer pays a routed hop (about 50 us of the router's
processor each: the launcher's share of the face_to_face bill fell from 10.2 to 0.8 % of a core,
``bench bill`` alternated). The neck's downsampling moves with the samples: the publishing peer
applies it on its own egress. Any other endpoint (a router across the network) keeps components as
clients. A session gives up connecting after ``connect_timeout_s`` (``zenoh.open`` raises) instead
of retrying for ever. ``--zenoh-config FILE`` replaces all of this by a standard Zenoh JSON5 file
(e.g. a client of a ``zenohd`` router on the network, with TLS: docs/DEPLOYMENT.md).
"""

from __future__ import annotations

import json
import os
import re
import socket

import zenoh
from shared_attention.interfaces import keys, knobs
from shared_attention.runtime.live_launches import new_peer_endpoint

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"


def router_endpoint() -> str:
    return knobs.value("SA_ROUTER") or DEFAULT_ROUTER


#: how long a component waits for its router (the launcher starts the router first)
COMPONENT_CONNECT_S = 10.0


class ZenohConfigError(ValueError):
    """A ``--zenoh-config`` file that is missing or not valid JSON5: one line, file named."""


class RouterUnreachable(ConnectionError):
    """No router answered at the endpoint within the connect timeout."""


def load_config_file(path: str) -> zenoh.Config:
    if not os.path.isfile(path):
        raise ZenohConfigError(f"--zenoh-config {path}: no such file")
    try:
        return zenoh.Config.from_file(path)
    except Exception as e:  # zenoh raises ZError with a multi-line parser message
        raise ZenohConfigError(f"--zenoh-config {path}: not a valid Zenoh configuration: {_one_line(e)}") from None


def _one_line(e: BaseException) -> str:
    """Zenoh's error text without the source location; a parser's ``--> line:col`` and ``= why``
    kept."""
    text = re.sub(r" at /\S+\.rs:\d+\.?", "", str(e))
    lines = [x.strip() for x in text.splitlines() if x.strip()]
    where = next((x[3:].strip() for x in lines if x.startswith("-->")), "")
    why = next((x[1:].strip() for x in lines if x.startswith("=")), lines[0] if lines else type(e).__name__)
    return f"line {where.replace(':', ', column ')}: {why}"[:200] if where else why[:200]


def client_config(
    endpoint: str | None = None, config_file: str | None = None, connect_timeout_s: float = COMPONENT_CONNECT_S
) -> zenoh.Config:
    if config_file:
        return load_config_file(config_file)
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([endpoint or router_endpoint()]))
    c.insert_json5("connect/timeout_ms", json.dumps({"client": int(connect_timeout_s * 1000)}))
    c.insert_json5("connect/exit_on_failure", '{"client": true}')
    _local_only(c)
    return c


#: a router on this machine: its Unix socket, or TCP on loopback or on every interface
_LOCAL_ROUTER = re.compile(r"unixsock-stream/.+|tcp/(127(\.\d{1,3}){3}|localhost|\[::1?\]|0\.0\.0\.0):\d{1,5}")


def joins_as_peer(endpoint: str | None, config_file: str | None = None) -> bool:
    """Whether a component of this router is a peer: the router runs on this machine (its Unix
    socket, or TCP on loopback, as with ``--router tcp/127.0.0.1:7447`` for ROS 2 nodes) and no
    ``--zenoh-config`` file decides instead."""
    return config_file is None and _LOCAL_ROUTER.fullmatch(endpoint or router_endpoint()) is not None


#: the longest path of a Unix socket (``sun_path``, with its terminating zero)
SUN_PATH_MAX = 107


def peer_config(endpoint: str, listen: str, connect_timeout_s: float = COMPONENT_CONNECT_S) -> zenoh.Config:
    """A peer of the local router ``endpoint``: it listens on ``listen`` (its own socket in the
    private directory) and links directly to the peers the router tells it of (never to routers:
    a deployment's router is the local router's business)."""
    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    c.insert_json5("connect/timeout_ms", json.dumps({"peer": int(connect_timeout_s * 1000)}))
    c.insert_json5("connect/exit_on_failure", '{"peer": true}')
    c.insert_json5("listen/endpoints", json.dumps([listen]))
    c.insert_json5("downsampling", json.dumps(downsampling_rules()))
    _local_only(c)
    c.insert_json5("scouting/gossip/enabled", "true")
    c.insert_json5("scouting/gossip/multihop", "false")
    c.insert_json5("scouting/gossip/autoconnect", '{"peer": ["peer"]}')
    return c


def component_config(
    endpoint: str | None = None, config_file: str | None = None, connect_timeout_s: float = COMPONENT_CONNECT_S
) -> zenoh.Config:
    """A component's session: a peer of a local router, else a client (``joins_as_peer``; also a
    client where the private directory is too deep for a socket's path)."""
    if joins_as_peer(endpoint, config_file):
        listen = new_peer_endpoint()
        if len(listen) - len("unixsock-stream/") <= SUN_PATH_MAX:
            return peer_config(endpoint or router_endpoint(), listen, connect_timeout_s)
    return client_config(endpoint, config_file, connect_timeout_s)


#: the simulator's neck joint states reach each subscriber at half their 100 Hz: what its consumers
#: need (head_ctrl's 100 Hz tick reads the newest; viman and geo interpolate the neck between two
#: states, or extrapolate past the newest, off by at most ~0.1 deg at the neck's peak acceleration
#: of 8 rad/s^2 where 100 Hz was off by ~0.02 deg), at half the receiving cost in every
#: consumer and in the router. The router's downsampling passes a sample once 1/freq has passed
#: since the last one it passed: 55 Hz passes every other sample of a 100 Hz stream with jitter.
JOINT_STATE_DOWNSAMPLE_HZ = 55.0


def downsampling_rules() -> list[dict]:
    """The neck's downsampling (Zenoh's ``downsampling`` configuration), on the router's and on
    every peer's egress puts: the joint states from the simulator, or from head_ctrl where it
    relays a robot's ``/joint_states`` (``--robot ros2``). Egress rules do not apply to
    subscribers on the same session (the launch's watchers on the router's get every sample)."""
    rules = [
        {"key_expr": keys.port_key(source, "joint_state"), "freq": JOINT_STATE_DOWNSAMPLE_HZ}
        for source in ("sim", "head_ctrl")
    ]
    return [{"messages": ["put"], "flows": ["egress"], "rules": rules}]


def router_config(endpoint: str | None = None, config_file: str | None = None) -> zenoh.Config:
    if config_file:
        return load_config_file(config_file)
    c = zenoh.Config()
    c.insert_json5("mode", '"router"')
    c.insert_json5("listen/endpoints", json.dumps([endpoint or router_endpoint()]))
    c.insert_json5("downsampling", json.dumps(downsampling_rules()))
    _local_only(c)
    brokers_local_peers(c)
    return c


def _local_only(c: zenoh.Config) -> None:
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    c.insert_json5("adminspace/enabled", "false")


def brokers_local_peers(c: zenoh.Config) -> None:
    """A router that tells its peers of each other (gossip, one hop, to peers only: another
    router never learns the local sockets) and brokers between two that did not link."""
    c.insert_json5("scouting/gossip/enabled", "true")
    c.insert_json5("scouting/gossip/multihop", "false")
    c.insert_json5("scouting/gossip/target", '{"router": ["peer"]}')
    c.insert_json5("routing/router/peers_failover_brokering", "true")


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def open_client(
    endpoint: str | None = None, config_file: str | None = None, connect_timeout_s: float = COMPONENT_CONNECT_S
) -> zenoh.Session:
    """A client session; ``RouterUnreachable`` when no router answers within the timeout."""
    return _open(client_config(endpoint, config_file, connect_timeout_s), endpoint, config_file, connect_timeout_s)


def open_component(
    endpoint: str | None = None, config_file: str | None = None, connect_timeout_s: float = COMPONENT_CONNECT_S
) -> zenoh.Session:
    """A component's session (``component_config``); ``RouterUnreachable`` as ``open_client``."""
    return _open(component_config(endpoint, config_file, connect_timeout_s), endpoint, config_file, connect_timeout_s)


def _open(config: zenoh.Config, endpoint: str | None, config_file: str | None, connect_timeout_s: float):
    try:
        return zenoh.open(config)
    except zenoh.ZError as e:
        where = config_file or endpoint or router_endpoint()
        raise RouterUnreachable(
            f"no Zenoh router reachable at {where} within {connect_timeout_s:g} s ({_one_line(e)})"
        ) from None
