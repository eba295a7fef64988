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
(runtime/live_launches.py: no other local user can reach it) and every component is a client of
it. A client gives up connecting after ``connect_timeout_s`` (``zenoh.open`` raises) instead of
retrying for ever. ``--zenoh-config FILE`` replaces all of this by a standard Zenoh JSON5 file (e.g. a
client of a ``zenohd`` router on the network, with TLS: docs/DEPLOYMENT.md).
"""

from __future__ import annotations

import json
import os
import re
import socket

import zenoh
from shared_attention.interfaces import keys, knobs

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


#: the simulator's neck joint states reach each subscriber at half their 100 Hz: what its consumers
#: need (head_ctrl's 100 Hz tick reads the newest; viman and geo interpolate the neck between two
#: states, or extrapolate past the newest, off by at most ~0.1 deg at the neck's peak acceleration
#: of 8 rad/s^2 where 100 Hz was off by ~0.02 deg), at half the receiving cost in every
#: consumer and in the router. The router's downsampling passes a sample once 1/freq has passed
#: since the last one it passed: 55 Hz passes every other sample of a 100 Hz stream with jitter.
JOINT_STATE_DOWNSAMPLE_HZ = 55.0


def downsampling_rules() -> list[dict]:
    """The router's downsampling (Zenoh's ``downsampling`` configuration): egress puts only. The
    neck's joint states, from the simulator, or from head_ctrl where it relays a robot's
    ``/joint_states`` (``--robot ros2``). Egress rules do not apply to subscribers on the router's
    own session (the launch's watchers get every sample). The same rules on ingress cost the
    launcher more, not less (bench bill face_to_face, alternated: 7.4, 8.0, 6.2, 8.0 % of a core)."""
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
    return c


def _local_only(c: zenoh.Config) -> None:
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    c.insert_json5("adminspace/enabled", "false")


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def open_client(
    endpoint: str | None = None, config_file: str | None = None, connect_timeout_s: float = COMPONENT_CONNECT_S
) -> zenoh.Session:
    """A client session; ``RouterUnreachable`` when no router answers within the timeout."""
    config = client_config(endpoint, config_file, connect_timeout_s)
    try:
        return zenoh.open(config)
    except zenoh.ZError as e:
        where = config_file or endpoint or router_endpoint()
        raise RouterUnreachable(
            f"no Zenoh router reachable at {where} within {connect_timeout_s:g} s ({_one_line(e)})"
        ) from None
