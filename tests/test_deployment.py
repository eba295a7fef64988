"""The deployment file (runtime/deployment.py): checked whole, errors with file:line: key."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from shared_attention.evaluation.deploy_files import write_deployment
from shared_attention.runtime.deployment import check_deployment_file, load_deployment
from shared_attention.scene.yamlread import ScenarioError


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dep")
    return write_deployment(out, "tls/10.0.0.1:7447", "tls/127.0.0.1:7448", "IP:10.0.0.1,IP:127.0.0.1")


def test_the_made_deployment_loads(good: Path):
    d = load_deployment(good)
    assert d.router_host == "robot" and d.router_endpoint == "tls/10.0.0.1:7447"
    assert d.hosts["workstation"].components == ("mocap_client", "geo")
    assert d.host_of("geo") == "workstation" and d.host_of("sim") == "robot"
    assert sorted(d.all_components()) == ["geo", "head_ctrl", "mocap_client", "sim", "viman"]
    c = d.local_router_config("workstation", "unixsock-stream//tmp/x.sock")
    assert '"router"' in c.get_json("mode")
    assert "tls/127.0.0.1:7448" in c.get_json("connect/endpoints")  # the host's own file says where
    assert "unixsock-stream" in c.get_json("transport/link/protocols")
    assert c.get_json("transport/link/tx/lease") == "2000"
    r = d.router_config()
    assert "tls/10.0.0.1:7447" in r.get_json("listen/endpoints")
    assert "true" in r.get_json("access_control/enabled")


def _bad(good: Path, tmp_path: Path, old: str, new: str) -> str:
    text = good.read_text()
    assert old in text
    p = good.parent / f"bad-{abs(hash((old, new)))}.yaml"
    p.write_text(text.replace(old, new))
    with pytest.raises(ScenarioError) as e:
        load_deployment(p)
    return str(e.value)


@pytest.mark.parametrize(
    "old, new, where",
    [
        (
            "components: [mocap_client, geo]",
            "components: [mocap_client, geo, sim]",
            ":14: hosts.workstation.components[2]: sim already runs on",
        ),
        (
            "components: [mocap_client, geo]",
            "components: [mocap, geo]",
            ":14: hosts.workstation.components[0]: unknown component",
        ),
        ("  host: robot", "  host: lab", ":3: router.host: 'lab' is not one of the hosts"),
        ("endpoint: tls/10.0.0.1:7447", "endpoint: 10.0.0.1", ":4: router.endpoint: '10.0.0.1' is not PROTOCOL/"),
        ("zenoh: workstation.json5", "zenoh: missing.json5", ":15: hosts.workstation.zenoh: "),
        ("lease_ms: 2000", "lease_ms: 5", ":6: lease_ms: 5 is outside"),
        ("lease_ms: 2000", "lease_ms: 2000\nrouters: 2", "routers: unknown key"),
        ("  bound_ms: 2.0", "  bound_ms: -1", ":8: clock.bound_ms: -1 is outside"),
    ],
)
def test_errors_name_file_line_key(good: Path, tmp_path: Path, old: str, new: str, where: str):
    msg = _bad(good, tmp_path, old, new)
    assert where in msg, msg
    assert ".yaml" in msg


def test_a_zenoh_file_zenoh_refuses_is_named(good: Path):
    broken = good.parent / "broken.json5"
    broken.write_text("{ mode: 'router', nonsense_key: { a: 1 } }")
    p = good.parent / "bad-zenoh.yaml"
    p.write_text(good.read_text().replace("zenoh: robot.json5", f"zenoh: {broken}"))
    with pytest.raises(ScenarioError, match=r"hosts\.robot\.zenoh: .*not a valid Zenoh configuration"):
        load_deployment(p)


def test_the_host_must_be_in_the_file(good: Path):
    with pytest.raises(ScenarioError, match="no host 'kitchen'"):
        check_deployment_file(good, "kitchen")


def test_the_example_in_deploy_loads():
    d = load_deployment(Path(__file__).resolve().parent.parent / "deploy" / "deployment.yaml")
    assert d.router_host == "robot" and set(d.hosts) == {"robot", "workstation"}
    assert d.bound_ms == 2.0 and d.lease_ms == 2000


def test_ps_clock_cell_and_one_row_per_component():
    from shared_attention.runtime.cli import _clock_cell, _dedupe

    ok = {"clock_offset_ms": "-249.985", "clock_uncertainty_ms": "0.124", "clock_ok": "true"}
    assert _clock_cell(ok) == "-249.985   0.124"
    assert _clock_cell({**ok, "clock_ok": "false"}).startswith("! ")  # over the bound: flagged
    assert _clock_cell({}) == "-"  # one machine: no clock column value
    rows = [{"host": "ws", "component": "geo", "pid": 7, "run_dir": d} for d in ("a", "b")]
    assert len(_dedupe(rows)) == 1  # two launches of one deployment see the same component


def test_the_router_host_has_one_router_that_lets_its_own_unix_socket_in(good: Path):
    d = load_deployment(good)
    c = d.router_config("unixsock-stream//tmp/sa-x.sock")
    assert json.loads(c.get_json("listen/endpoints")) == ["tls/10.0.0.1:7447", "unixsock-stream//tmp/sa-x.sock"]
    subjects = json.loads(c.get_json("access_control/subjects"))
    local = [x for x in subjects if x.get("link_protocols") == ["unixsock-stream"]]
    assert len(local) == 1
    policies = json.loads(c.get_json("access_control/policies"))
    assert any(p["rules"] == ["sa_keys"] and p["subjects"] == [local[0]["id"]] for p in policies)
    assert json.loads(d.router_config().get_json("listen/endpoints")) == ["tls/10.0.0.1:7447"]
