"""Every Zenoh key expression of the system, in one place.

``<ns>/<component>/<port>`` for ports, ``<ns>/<component>/srv/<service>`` for services,
``<ns>/alive/<component>`` for liveliness tokens. ``ns`` defaults to ``sa`` and can be changed
(``SA_NAMESPACE``) so that several systems share one Zenoh network.
"""

from __future__ import annotations

import os

DEFAULT_NAMESPACE = "sa"


def namespace() -> str:
    return os.environ.get("SA_NAMESPACE", DEFAULT_NAMESPACE)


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
