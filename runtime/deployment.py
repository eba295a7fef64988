"""A deployment file: which host runs which component, where the router is, how each host links.

    router:
      host: robot                          # the host whose launcher runs the router
      endpoint: tls/192.168.1.10:7447      # where it listens (overrides the file's listen)
      zenoh: zenoh/router-tls.json5        # its Zenoh configuration (TLS, access control)
    lease_ms: 2000                         # how soon a lost link is noticed (Zenoh's lease)
    clock:
      bound_ms: 2                          # uncertainty above which outputs are flagged
    hosts:
      robot:
        components: [sim, viman, head_ctrl]
        zenoh: zenoh/robot-client.json5    # this host's link to the router (TLS client files)
      workstation:
        components: [mocap_client, geo]
        zenoh: zenoh/workstation-client.json5

Relative paths are relative to the file. Errors name the file, the line and the key, like a
scenario's (scene/yamlread.py). Each host's launcher runs its own local router (the Unix socket of
one machine, runtime/live_launches.py) and links it to the deployment's router with the host's
Zenoh file, so that a host's own components keep talking to each other when the link is down,
and every component is a peer of its host's router (runtime/zenoh_session.py).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import zenoh
from shared_attention.runtime.registry import COMPONENTS
from shared_attention.runtime.timesync import DEFAULT_BOUND_MS
from shared_attention.runtime.zenoh_session import _local_only, brokers_local_peers, load_config_file
from shared_attention.scene.yamlread import Node, ScenarioError, load_yaml

_ENDPOINT = re.compile(r"(tls|tcp|quic)/[^\s/]+:\d{1,5}")
_HOST = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,62}")
#: how often a lost link is tried again (ms)
RETRY_MS = 250


@dataclass(frozen=True)
class Host:
    name: str
    components: tuple[str, ...]
    zenoh_file: Path


@dataclass(frozen=True)
class Deployment:
    file: Path
    router_host: str
    router_endpoint: str
    router_file: Path
    hosts: dict[str, Host]
    lease_ms: int = 2000
    bound_ms: float = DEFAULT_BOUND_MS

    def host(self, name: str) -> Host:
        if name not in self.hosts:
            raise ValueError(f"{self.file}: no host {name!r} (hosts: {', '.join(self.hosts)})")
        return self.hosts[name]

    def host_of(self, component: str) -> str | None:
        return next((h.name for h in self.hosts.values() if component in h.components), None)

    def all_components(self) -> list[str]:
        return [c for h in self.hosts.values() for c in h.components]

    def router_config(self, local_endpoint: str | None = None) -> zenoh.Config:
        """The deployment's router (on ``router_host``): its file, listening on ``router_endpoint``
        and, with ``local_endpoint``, on the host's own Unix socket too (one router on the router
        host: its own components are its clients, as on one machine). The access control, when the
        file has it on, then also allows ``sa/**`` over the Unix socket, which only this user can
        open (runtime/live_launches.py)."""
        c = load_config_file(str(self.router_file))
        c.insert_json5("mode", '"router"')
        listen = [self.router_endpoint, *([local_endpoint] if local_endpoint else [])]
        c.insert_json5("listen/endpoints", json.dumps(listen))
        if local_endpoint:
            protocols = json.loads(c.get_json("transport/link/protocols") or "null")
            if protocols:
                c.insert_json5("transport/link/protocols", json.dumps(sorted({*protocols, "unixsock-stream"})))
            if "true" in (c.get_json("access_control/enabled") or ""):
                _allow_local(c)
            brokers_local_peers(c)
        self._lease(c)
        return c

    def local_router_config(self, host: str, local_endpoint: str) -> zenoh.Config:
        """A host's own router: it listens on ``local_endpoint`` (its Unix socket) and links to the
        deployment's router with the host's file, retrying every ``RETRY_MS`` while it is lost."""
        h = self.host(host)
        c = load_config_file(str(h.zenoh_file))
        connect = json.loads(c.get_json("connect/endpoints") or "[]") or [self.router_endpoint]
        c.insert_json5("mode", '"router"')
        c.insert_json5("listen/endpoints", json.dumps([local_endpoint]))
        c.insert_json5("connect/endpoints", json.dumps(connect))
        c.insert_json5("connect/timeout_ms", '{"router": -1, "peer": -1, "client": 0}')
        c.insert_json5("connect/exit_on_failure", '{"router": false, "peer": false, "client": true}')
        retry = {"period_init_ms": RETRY_MS, "period_max_ms": RETRY_MS, "period_increase_factor": 1.0}
        c.insert_json5("connect/retry", json.dumps(retry))
        # the local link is a Unix socket: allow it beside the file's protocols (TLS)
        protocols = json.loads(c.get_json("transport/link/protocols") or "null")
        if protocols:
            c.insert_json5("transport/link/protocols", json.dumps(sorted({*protocols, "unixsock-stream"})))
        _local_only(c)
        brokers_local_peers(c)
        self._lease(c)
        return c

    def _lease(self, c: zenoh.Config) -> None:
        c.insert_json5("transport/link/tx/lease", str(self.lease_ms))
        c.insert_json5("transport/link/tx/keep_alive", "4")


def _allow_local(c: zenoh.Config) -> None:
    """Every rule of the file's policies also for the local Unix-socket clients."""
    subjects = json.loads(c.get_json("access_control/subjects") or "[]")
    policies = json.loads(c.get_json("access_control/policies") or "[]")
    subjects.append({"id": "sa_local_unixsock", "link_protocols": ["unixsock-stream"]})
    rules = sorted({r for p in policies for r in p.get("rules", [])})
    policies.append({"rules": rules, "subjects": ["sa_local_unixsock"]})
    c.insert_json5("access_control/subjects", json.dumps(subjects))
    c.insert_json5("access_control/policies", json.dumps(policies))


def load_deployment(path: str | Path) -> Deployment:
    """The deployment file, checked whole: ``ScenarioError`` (file:line: key: why) otherwise."""
    path = Path(path)
    root = load_yaml(path)
    root.check_keys({"router", "hosts", "lease_ms", "clock"})
    hosts_node = root.mapping("hosts")
    if not hosts_node.value:
        raise hosts_node.error("no hosts")
    hosts: dict[str, Host] = {}
    owner: dict[str, str] = {}
    for name in hosts_node.keys():
        if not isinstance(name, str) or not _HOST.fullmatch(name):
            raise hosts_node.error("a host name is letters, digits, _ . - (up to 63)", str(name))
        h = hosts_node.mapping(name)
        h.check_keys({"components", "zenoh"})
        comps = []
        for c in h.items("components"):
            if c.value not in COMPONENTS:
                raise c.error(f"unknown component {c.value!r} (known: {', '.join(COMPONENTS)})")
            if c.value in owner:
                raise c.error(f"{c.value} already runs on host {owner[c.value]}")
            owner[c.value] = name
            comps.append(c.value)
        if not comps:
            raise h.error("no components", "components")
        hosts[name] = Host(name, tuple(comps), _config_file(path, h, "zenoh"))
    r = root.mapping("router")
    r.check_keys({"host", "endpoint", "zenoh"})
    router_host = r.str("host")
    if router_host not in hosts:
        raise r.error(f"{router_host!r} is not one of the hosts ({', '.join(hosts)})", "host")
    endpoint = r.str("endpoint")
    if not _ENDPOINT.fullmatch(endpoint):
        raise r.error(f"{endpoint!r} is not PROTOCOL/ADDRESS:PORT (tls, tcp or quic)", "endpoint")
    clock = root.mapping("clock", required=False)
    bound = DEFAULT_BOUND_MS
    if clock is not None:
        clock.check_keys({"bound_ms"})
        bound = clock.num("bound_ms", DEFAULT_BOUND_MS, lo=0.001, hi=10_000)
    return Deployment(
        file=path,
        router_host=router_host,
        router_endpoint=endpoint,
        router_file=_config_file(path, r, "zenoh"),
        hosts=hosts,
        lease_ms=root.int("lease_ms", 2000, lo=100, hi=60_000),
        bound_ms=bound,
    )


def _config_file(deployment: Path, node: Node, key: str) -> Path:
    """A Zenoh file named under ``key``: it must exist and Zenoh must accept it."""
    p = Path(node.str(key))
    p = p if p.is_absolute() else deployment.parent / p
    try:
        load_config_file(str(p))
    except ValueError as e:
        raise node.error(str(e).replace("--zenoh-config ", ""), key) from None
    return p


def check_deployment_file(path: str | Path, host: str) -> Deployment:
    """``load_deployment`` plus ``host`` named in it (``ScenarioError`` on either)."""
    d = load_deployment(path)
    if host not in d.hosts:
        raise ScenarioError(str(path), None, "hosts", f"no host {host!r} (hosts: {', '.join(d.hosts)})")
    return d
