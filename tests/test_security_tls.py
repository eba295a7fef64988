"""The documented TLS deployment (docs/DEPLOYMENT.md) refuses peers without the certificate.

Certificates are made at test time by deploy/make_certs.sh; a router runs in this process with
deploy/zenoh/router-tls.json5 (only its paths and listen address replaced: tls/127.0.0.1:free
port), and each client is a separate process opened with deploy/zenoh/client-tls.json5 (paths,
endpoint and a finite connect timeout replaced). Checked, over real TLS sockets:

- a client with a certificate of the deployment's CA whose name the access control knows can
  put, query and get replies on ``sa/**``, and is denied any other key;
- a client with no certificate, or with one from another CA, cannot open a session;
- a client with a valid certificate whose common name is not in the access control's subjects
  opens a session but exchanges nothing (deny by default).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh
from shared_attention.runtime.zenoh_session import free_tcp_port

ROOT = Path(__file__).resolve().parents[1]
DEPLOY = ROOT / "deploy"
CLIENT_TIMEOUT_S = 40

pytestmark = [
    pytest.mark.system,
    pytest.mark.skipif(
        shutil.which("openssl") is None or shutil.which("bash") is None,
        reason="deploy/make_certs.sh needs bash and openssl",
    ),
]


def make_certs(out: Path, *clients: str) -> Path:
    subprocess.run(
        ["bash", str(DEPLOY / "make_certs.sh"), str(out), "DNS:localhost,IP:127.0.0.1", *clients],
        check=True,
        capture_output=True,
        timeout=30,
    )
    return out


def router_config(certs: Path, port: int) -> zenoh.Config:
    c = zenoh.Config.from_file(str(DEPLOY / "zenoh" / "router-tls.json5"))
    c.insert_json5("listen/endpoints", json.dumps([f"tls/127.0.0.1:{port}"]))
    c.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(certs / "ca.pem")))
    c.insert_json5("transport/link/tls/listen_private_key", json.dumps(str(certs / "router.key")))
    c.insert_json5("transport/link/tls/listen_certificate", json.dumps(str(certs / "router.pem")))
    return c


def client_config(port: int, ca: Path, cert: Path | None, key: Path | None, host: str = "localhost") -> str:
    """The documented client file with this test's paths: a JSON text for the client process."""
    c = zenoh.Config.from_file(str(DEPLOY / "zenoh" / "client-tls.json5"))
    c.insert_json5("connect/endpoints", json.dumps([f"tls/{host}:{port}"]))
    c.insert_json5("connect/timeout_ms", '{"client": 4000}')
    c.insert_json5("connect/exit_on_failure", '{"client": true}')
    c.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(ca)))
    if cert is not None and key is not None:
        c.insert_json5("transport/link/tls/connect_certificate", json.dumps(str(cert)))
        c.insert_json5("transport/link/tls/connect_private_key", json.dumps(str(key)))
    else:  # no certificate at all: drop the documented paths
        c.insert_json5("transport/link/tls/enable_mtls", "false")
        c.insert_json5("transport/link/tls/connect_certificate", "null")
        c.insert_json5("transport/link/tls/connect_private_key", "null")
    return str(c)


def client_main(config_path: str, name: str) -> int:
    """In the client process: open, put on sa/ and elsewhere, query sa/; print what happened."""
    out = {"opened": False, "error": "", "reply": None}
    try:
        session = zenoh.open(zenoh.Config.from_file(config_path))
    except Exception as e:
        out["error"] = f"{type(e).__name__}: {e}"[:500]
        print(json.dumps(out), flush=True)
        return 0
    out["opened"] = True
    time.sleep(0.3)  # let the router see the client's face before the first message
    for _ in range(5):
        session.put(f"sa/test/{name}", b"from-client")
        session.put(f"other/test/{name}", b"from-client")
        replies = [r for r in session.get("sa/test/echo", payload=b"ping", timeout=1.0) if r.ok is not None]
        if replies:
            out["reply"] = replies[0].ok.payload.to_bytes().decode()
            break
    time.sleep(0.3)
    session.close()
    print(json.dumps(out), flush=True)
    return 0


class Router:
    """The TLS router in this process, with a subscriber and a queryable as the system's side."""

    def __init__(self, certs: Path, access_control: bool = True):
        self.port = free_tcp_port()
        config = router_config(certs, self.port)
        if not access_control:
            config.insert_json5("access_control/enabled", "false")
        self.session = zenoh.open(config)
        self.received: list[str] = []
        self._lock = threading.Lock()
        self._subs = [self.session.declare_subscriber(k, self._on_put) for k in ("sa/test/**", "other/**")]
        self._qbl = self.session.declare_queryable("sa/test/echo", lambda q: q.reply(q.key_expr, b"pong"))

    def _on_put(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.received.append(str(sample.key_expr))

    def take(self) -> list[str]:
        with self._lock:
            got, self.received = self.received, []
        return got

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self._qbl.undeclare()
        self.session.close()


@pytest.fixture(scope="module")
def pki(tmp_path_factory):
    base = tmp_path_factory.mktemp("pki")
    good = make_certs(base / "good", "client", "intruder")
    rogue = make_certs(base / "rogue", "client")
    return good, rogue


@pytest.fixture(scope="module")
def router(pki):
    r = Router(pki[0])
    yield r
    r.close()


def run_clients(tmp_path: Path, configs: dict[str, str]) -> dict[str, dict]:
    """One client process per config, all at once (a refused one waits for its connect timeout)."""
    procs = {}
    for name, text in configs.items():
        path = tmp_path / f"client-{name}.json5"
        path.write_text(text)
        procs[name] = subprocess.Popen(
            [sys.executable, "-m", "tests.test_security_tls", str(path), name],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
    outs = {}
    for name, proc in procs.items():
        try:
            stdout, stderr = proc.communicate(timeout=CLIENT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            stdout, stderr = proc.communicate()
        lines = [ln for ln in stdout.splitlines() if ln.startswith("{")]
        assert lines, f"client {name} printed nothing (rc {proc.returncode}): {stderr[-1500:]}"
        outs[name] = json.loads(lines[-1])
    return outs


@pytest.fixture(scope="module")
def outcomes(router, pki, tmp_path_factory) -> dict[str, dict]:
    good, rogue = pki
    p = router.port
    outs = run_clients(
        tmp_path_factory.mktemp("clients"),
        {
            "valid": client_config(p, good / "ca.pem", good / "client.pem", good / "client.key"),
            "nocert": client_config(p, good / "ca.pem", None, None),
            "otherca": client_config(p, good / "ca.pem", rogue / "client.pem", rogue / "client.key"),
            "distrust": client_config(p, rogue / "ca.pem", rogue / "client.pem", rogue / "client.key"),
            "intruder": client_config(p, good / "ca.pem", good / "intruder.pem", good / "intruder.key"),
        },
    )
    seen = router.take()
    for name, out in outs.items():
        out["router_got"] = sorted(k for k in seen if k.endswith(f"/test/{name}"))
    return outs


def test_router_listens_on_tls_only(router):
    import socket

    with socket.create_connection(("127.0.0.1", router.port), timeout=2) as s:
        s.sendall(b"\x00" * 64)  # not a TLS ClientHello: the router drops the link
        s.settimeout(1.5)
        try:
            data = s.recv(100)
        except (ConnectionResetError, TimeoutError):
            data = b""
        assert not data.startswith(b"\x16\x03")  # no TLS handshake answered to garbage


def test_client_with_the_deployment_certificate_exchanges_data(outcomes):
    out = outcomes["valid"]
    assert out["opened"], out["error"]
    assert out["reply"] == "pong"
    assert "sa/test/valid" in out["router_got"]
    assert "other/test/valid" not in out["router_got"], "access control let a key outside sa/** through"


def test_client_without_a_certificate_is_refused(outcomes):
    out = outcomes["nocert"]
    assert not out["opened"] and out["reply"] is None and out["router_got"] == []


def test_client_with_a_certificate_of_another_ca_is_refused(outcomes):
    out = outcomes["otherca"]
    assert not out["opened"] and out["reply"] is None and out["router_got"] == []


def test_client_that_does_not_trust_the_router_does_not_connect(outcomes):
    # the client's own CA did not sign the router's certificate: the client refuses the router
    out = outcomes["distrust"]
    assert not out["opened"] and out["router_got"] == []


def test_valid_certificate_unknown_to_access_control_exchanges_nothing(outcomes):
    out = outcomes["intruder"]
    assert out["opened"], out["error"]  # TLS accepts it: it is the access control that refuses it
    assert out["reply"] is None and out["router_got"] == []


def test_without_access_control_the_same_checks_would_fail(pki, tmp_path):
    # the control experiment: the assertions above can fail
    good, _ = pki
    r = Router(good, access_control=False)
    try:
        out = run_clients(
            tmp_path, {"intruder": client_config(r.port, good / "ca.pem", good / "intruder.pem", good / "intruder.key")}
        )["intruder"]
        assert out["reply"] == "pong"
        assert {"sa/test/intruder", "other/test/intruder"} <= set(r.take())
    finally:
        r.close()


if __name__ == "__main__":
    sys.exit(client_main(sys.argv[1], sys.argv[2]))
