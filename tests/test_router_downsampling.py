"""The launcher's router passes every other sample of the simulator's 100 Hz joint states to each
subscriber, and every sample of any other key. The launch's watchers subscribe on the router's own
session: they get every sample without a link, and closing them leaves the router open."""

import shutil
import tempfile
import time

import pytest
import zenoh
from shared_attention.interfaces import keys
from shared_attention.runtime import zenoh_session as zs


def _put_at_100_hz(pubs, count: int = 50) -> int:
    """Put a sample on each publisher ``count`` times at 100 Hz (0.5 s), with a settle before and
    after; returns ``count``."""
    time.sleep(0.2)
    next_t = time.perf_counter()
    for _ in range(count):
        for p in pubs:
            p.put(b"x" * 100)
        next_t += 0.01
        time.sleep(max(0.0, next_t - time.perf_counter()))
    time.sleep(0.2)
    return count


@pytest.mark.system  # opens Zenoh sessions (in this process, ~1 s; no launch)
def test_the_router_halves_the_joint_states_to_each_subscriber_and_nothing_else():
    endpoint = f"tcp/127.0.0.1:{zs.free_tcp_port()}"
    joint_key, other_key = keys.port_key("sim", "joint_state"), keys.port_key("sim", "markers")
    with zenoh.open(zs.router_config(endpoint)) as _router, zenoh.open(zs.client_config(endpoint)) as pub_s:
        subs_s = [zenoh.open(zs.client_config(endpoint)) for _ in range(2)]
        got = {(i, k): 0 for i in range(2) for k in (joint_key, other_key)}

        def counter(i):
            def on_sample(sample):
                got[(i, str(sample.key_expr))] += 1

            return on_sample

        subs = [s.declare_subscriber(f"{keys.namespace()}/sim/*", counter(i)) for i, s in enumerate(subs_s)]
        pubs = [pub_s.declare_publisher(joint_key), pub_s.declare_publisher(other_key)]
        sent = _put_at_100_hz(pubs)
        for s in subs:
            s.undeclare()
        for s in subs_s:
            s.close()
    for i in range(2):
        assert got[(i, other_key)] == sent
        assert 0.4 * sent <= got[(i, joint_key)] <= 0.6 * sent, got


@pytest.mark.system  # opens Zenoh sessions (in this process, ~1 s; no launch)
def test_a_client_on_the_routers_own_session_gets_the_samples_and_leaves_the_session_open():
    from shared_attention.interfaces.codec import encode
    from shared_attention.interfaces.messages import HeadTarget
    from shared_attention.runtime.client import Client

    endpoint = f"tcp/127.0.0.1:{zs.free_tcp_port()}"
    with zenoh.open(zs.router_config(endpoint)) as router, zenoh.open(zs.client_config(endpoint)) as geo:
        watcher = Client(session=router)
        got: list[HeadTarget] = []
        watcher.subscribe("geo", "head_target", HeadTarget, got.append, only_publisher=True)
        pub = geo.declare_publisher(keys.port_key("geo", "head_target"))
        time.sleep(0.2)
        for seq in range(1, 21):
            ht = HeadTarget(
                stamp_ns=time.time_ns(),
                seq=seq,
                source="geo",
                person="alice",
                element_id=1,
                name="cup",
                p_world=(1, 0, 1),
            )
            pub.put(encode(ht), attachment=b"geo")
            pub.put(encode(ht), attachment=b"flood")  # not geo's own: never decoded
            time.sleep(0.005)
        time.sleep(0.3)
        watcher.close()
        assert [m.seq for m in got] == list(range(1, 21))
        assert not router.is_closed()  # the launcher's router goes on


@pytest.mark.system  # opens Zenoh sessions (in this process, ~1 s; no launch)
def test_peers_of_a_local_router_link_directly_and_the_publisher_halves_the_joint_states(monkeypatch):
    """A component of a local (Unix-socket) router is a peer: it links to the other peers the
    router tells it of, and its own egress downsamples the neck's joint states, since the router
    no longer carries the samples."""
    from shared_attention.runtime.live_launches import new_router_endpoint

    short = tempfile.mkdtemp(prefix="sa-", dir="/tmp")  # a socket's path holds 108 bytes: not pytest's tmp_path
    monkeypatch.setenv("XDG_RUNTIME_DIR", short)
    try:
        _peers_link_directly_and_halve_the_joint_states(new_router_endpoint())
    finally:
        shutil.rmtree(short, ignore_errors=True)


def _peers_link_directly_and_halve_the_joint_states(endpoint: str) -> None:
    assert zs.joins_as_peer(endpoint) and zs.joins_as_peer("tcp/127.0.0.1:7447")
    assert not zs.joins_as_peer("tcp/192.0.2.1:7447") and not zs.joins_as_peer("tls/127.0.0.1:7447")
    assert not zs.joins_as_peer(endpoint, config_file="zenoh.json5")
    joint_key, other_key = keys.port_key("sim", "joint_state"), keys.port_key("sim", "markers")
    with zenoh.open(zs.router_config(endpoint)) as router, zs.open_component(endpoint) as pub_s:
        sub_s = zs.open_component(endpoint)
        got = {joint_key: 0, other_key: 0}
        sub = sub_s.declare_subscriber(
            f"{keys.namespace()}/sim/*", lambda s: got.__setitem__(str(s.key_expr), got[str(s.key_expr)] + 1)
        )
        pubs = [pub_s.declare_publisher(joint_key), pub_s.declare_publisher(other_key)]
        deadline = time.monotonic() + 5.0
        while str(sub_s.info.zid()) not in {str(z) for z in pub_s.info.peers_zid()} and time.monotonic() < deadline:
            time.sleep(0.05)
        assert str(sub_s.info.zid()) in {str(z) for z in pub_s.info.peers_zid()}  # a direct link
        assert len(list(router.info.peers_zid())) == 2  # both peers of the router too
        sent = _put_at_100_hz(pubs)
        sub.undeclare()
        sub_s.close()
    assert got[other_key] == sent
    assert 0.4 * sent <= got[joint_key] <= 0.6 * sent, got


def test_a_component_joins_as_a_client_where_its_socket_path_would_be_too_long(monkeypatch, tmp_path):
    deep = tmp_path / ("d" * 90)
    deep.mkdir()
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(deep))
    endpoint = "tcp/127.0.0.1:7447"
    assert zs.joins_as_peer(endpoint)
    assert zs.component_config(endpoint).get_json("mode") == '"client"'
    short = tempfile.mkdtemp(prefix="sa-", dir="/tmp")
    monkeypatch.setenv("XDG_RUNTIME_DIR", short)
    try:
        assert zs.component_config(endpoint).get_json("mode") == '"peer"'
    finally:
        shutil.rmtree(short, ignore_errors=True)
