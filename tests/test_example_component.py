"""examples/minimal_component.py runs as its own process: its contract is served, its in port scales
into its out port, and its one service reads and sets the gain."""

from __future__ import annotations

import math

import pytest
from shared_attention.interfaces.codec import encode
from shared_attention.interfaces.keys import port_key
from shared_attention.interfaces.messages import JointState
from shared_attention.runtime.client import Client, ServiceCallError
from shared_attention.runtime.launcher import Launch
from shared_attention.runtime.session import component_specs

from tests.waiting import wait_until

EXAMPLE = "examples.minimal_component:Minimal"


def test_components_option_names_a_class_of_ones_own():
    names, spec = component_specs(f"sim,minimal={EXAMPLE},")
    assert names == ["sim", "minimal"]
    assert spec == {"minimal": EXAMPLE}


@pytest.mark.system
def test_the_minimal_component_answers(tmp_path):
    lc = Launch(["minimal"], tmp_path, spec={"minimal": EXAMPLE}, record_rrd=False, quiet=True, warm_spares=False)
    try:
        lc.start(timeout_s=40)
        with Client(lc.router) as client:
            assert client.call("minimal", "gain") == 1.0
            assert client.call("minimal", "gain", {"value": 2.5}) == 2.5
            with pytest.raises(ServiceCallError) as bad:
                client.call("minimal", "gain", {"value": -1.0})
            assert bad.value.kind == "invalid"

            scaled = client.collect("minimal", "scaled", JointState)
            joints = JointState(names=["pan", "tilt"], position_rad=[0.2, -0.1], velocity_rad_s=[0.0, 0.4])

            def sent_and_scaled() -> bool:
                joints.stamp_ns = lc.clock.now_ns()
                client.put_raw(port_key("sim", "joint_state"), encode(joints), source="sim")
                return bool(scaled)

            assert wait_until(sent_and_scaled, timeout_s=10.0), "no scaled joint state within 10 s"
            out = scaled[0]
            assert out.names == ["pan", "tilt"]
            assert all(math.isclose(a, 2.5 * b) for a, b in zip(out.position_rad, [0.2, -0.1], strict=True))
            assert math.isclose(out.velocity_rad_s[1], 1.0)
            assert out.source == "minimal"
    finally:
        lc.stop()
    log = (tmp_path / "logs" / "minimal.log").read_text()
    assert "Traceback" not in log, log[-3000:]
