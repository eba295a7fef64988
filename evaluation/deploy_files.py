"""The files of a two-host deployment made from the templates in deploy/ (for ``eval --hosts 2``
and its tests): certificates by deploy/make_certs.sh, Zenoh files from deploy/zenoh/*.json5 with
only the certificate paths and the endpoints replaced, and the deployment file."""

from __future__ import annotations

import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
TEMPLATES = REPO / "deploy" / "zenoh"
ROBOT = ("sim", "viman", "head_ctrl")
WORKSTATION = ("mocap_client", "geo")
_CERTS = "/etc/shared-attention/certs/"


def make_certs(out: Path, san: str, clients: tuple[str, ...] = ("robot", "workstation")) -> Path:
    subprocess.run(
        ["bash", str(REPO / "deploy" / "make_certs.sh"), str(out), san, *clients],
        check=True,
        capture_output=True,
        timeout=60,
    )
    return out


def router_file(certs: Path, listen: str) -> str:
    text = (TEMPLATES / "router-tls.json5").read_text().replace(_CERTS, f"{certs}/")
    return text.replace('"tls/192.168.1.10:7447"', f'"{listen}"')


def client_file(certs: Path, name: str, connect: str) -> str:
    text = (TEMPLATES / "client-tls.json5").read_text().replace(_CERTS, f"{certs}/")
    text = text.replace(f"{certs}/client.key", f"{certs}/{name}.key").replace(
        f"{certs}/client.pem", f"{certs}/{name}.pem"
    )
    return text.replace('"tls/192.168.1.10:7447"', f'"{connect}"')


def write_deployment(
    out: Path,
    router_endpoint: str,
    workstation_connect: str,
    san: str,
    lease_ms: int = 2000,
    bound_ms: float = 2.0,
) -> Path:
    """``out/deployment.yaml`` and its files: the robot runs the router, sim, viman and head_ctrl,
    the workstation mocap_client and geo and reaches the router at ``workstation_connect``."""
    out.mkdir(parents=True, exist_ok=True)
    certs = make_certs(out / "certs", san)
    (out / "router.json5").write_text(router_file(certs, router_endpoint))
    (out / "robot.json5").write_text(client_file(certs, "robot", router_endpoint))
    (out / "workstation.json5").write_text(client_file(certs, "workstation", workstation_connect))
    path = out / "deployment.yaml"
    path.write_text(
        "# made by evaluation/deploy_files.py\n"
        f"router:\n  host: robot\n  endpoint: {router_endpoint}\n  zenoh: router.json5\n"
        f"lease_ms: {lease_ms}\n"
        f"clock:\n  bound_ms: {bound_ms}\n"
        "hosts:\n"
        f"  robot:\n    components: [{', '.join(ROBOT)}]\n    zenoh: robot.json5\n"
        f"  workstation:\n    components: [{', '.join(WORKSTATION)}]\n    zenoh: workstation.json5\n"
    )
    return path
