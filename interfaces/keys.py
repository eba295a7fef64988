"""Every Zenoh key expression of the system, in one place.

``<ns>/<component>/<port>`` for ports, ``<ns>/<component>/srv/<service>`` for services,
``<ns>/alive/<component>`` for liveliness tokens. ``ns`` defaults to ``sa`` and can be changed
(``SA_NAMESPACE``) so that several systems share one Zenoh network.
"""

from __future__ import annotations

import re

from shared_attention.interfaces import knobs

DEFAULT_NAMESPACE = "sa"

#: One chunk of a key: no wildcard (``*``, ``$*``), no ``?#`` and no empty chunk.
_CHUNK = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*")


def namespace() -> str:
    return knobs.value("SA_NAMESPACE") or DEFAULT_NAMESPACE


def port_key(component: str, port: str, ns: str | None = None) -> str:
    return f"{ns or namespace()}/{component}/{port}"


def service_key(component: str, service: str, ns: str | None = None) -> str:
    return f"{ns or namespace()}/{component}/srv/{service}"


def alive_key(component: str, ns: str | None = None) -> str:
    return f"{ns or namespace()}/alive/{component}"


def alive_prefix(ns: str | None = None) -> str:
    return f"{ns or namespace()}/alive/**"


def state_key(component: str, ns: str | None = None) -> str:
    return port_key(component, "state", ns)


def parse_source(source: str) -> tuple[str, str]:
    """An in port's source, ``component/port`` (the port may have several chunks), as
    ``(component, port)``; ``ValueError`` saying what is wrong with it otherwise."""
    if not isinstance(source, str) or not source:
        raise ValueError(f"source must be 'component/port', got {source!r}")
    chunks = source.split("/")
    if len(chunks) < 2:
        raise ValueError(f"source must be 'component/port', got {source!r}")
    for chunk in chunks:
        if not _CHUNK.fullmatch(chunk):
            what = "an empty part" if not chunk else f"{chunk!r}, not a plain name (letters, digits, _ . -)"
            raise ValueError(f"source {source!r} has {what}: it must be 'component/port'")
    return chunks[0], "/".join(chunks[1:])


def time_key(ns: str | None = None) -> str:
    """The router host's time service (runtime/timesync_zenoh.py)."""
    return f"{ns or namespace()}/_time"


def launch_info_key(ns: str | None = None) -> str:
    """The router host's launch: its recording id and run directory, for the other hosts."""
    return f"{ns or namespace()}/_launch"
