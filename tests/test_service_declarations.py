"""Services declare what they return, what they throw and what they interrupt, and the runtime holds
the code to it: a toy component over real Zenoh (a return of the wrong shape is a clear ``failed``
error for the caller, an undeclared throw is logged, a function waits for the activity it
interrupts), and every component's services called in a launched system, each reply its record."""

from __future__ import annotations

import argparse
import json
import logging
import threading
import time
from typing import Any

import msgspec
import pytest
import rerun as rr
import zenoh
from shared_attention.interfaces import keys
from shared_attention.interfaces import replies as r
from shared_attention.interfaces.components import ALL_COMPONENTS, HEAD_CTRL
from shared_attention.interfaces.declaration import (
    COMMON_SERVICES,
    ERROR_KINDS,
    Component,
    Float,
    ReturnError,
    Service,
    Throw,
    attribute,
    check_return,
    type_text,
)
from shared_attention.modules.head_ctrl.component import limits_dict
from shared_attention.runtime.clock import Clock
from shared_attention.runtime.component import ComponentShell, ServiceError
from shared_attention.runtime.zenoh_session import client_config, free_tcp_port, router_config
from shared_attention.scene.scenario import load_knowledge

from tests.waiting import wait_until

# --- the declarations -------------------------------------------------------------------------


def test_every_service_returns_a_type_not_a_word():
    for c in ALL_COMPONENTS.values():
        for s in (*c.services, *COMMON_SERVICES):
            assert not isinstance(s.returns, str), (c.name, s.name)
            assert s.returns is None or isinstance(s.returns, type) or type_text(s.returns).startswith("["), s.name
            assert all(t.kind in ERROR_KINDS and t.when for t in s.throws), (c.name, s.name)
    returns_dict = [s.name for c in ALL_COMPONENTS.values() for s in c.services if s.returns is dict]
    assert returns_dict == []


def test_head_ctrl_declares_that_stop_and_follow_supersede_look_at():
    assert HEAD_CTRL.service("stop").interrupts == ("look_at",)
    assert HEAD_CTRL.service("follow").interrupts == ("look_at",)
    text = HEAD_CTRL.describe()
    assert "  function  stop() -> HeadMode\n    interrupts look_at" in text
    assert "record HeadMode {mode: str, goal_deg?: [float, ...]?}" in text
    assert "    throws invalid: not settled within timeout_s" in text


def test_a_declaration_that_interrupts_no_activity_or_returns_a_word_is_refused():
    with pytest.raises(ValueError, match="interrupts 'walk', not an activity"):
        Component("c", "", services=(Service("stop", "function", interrupts=("walk",)),))
    with pytest.raises(TypeError, match="returns must be a type"):
        Service("s", "function", returns="dict")
    with pytest.raises(ValueError, match="unknown kind 'broken'"):
        Throw("broken", "never")


def test_check_return_takes_the_handlers_json_and_refuses_other_shapes():
    limits = HEAD_CTRL.service("limits")
    robot = load_knowledge("face_to_face").robot
    good = json.loads(json.dumps(limits_dict(robot.limits)))
    assert check_return(limits, good).velocity_rad_s == robot.limits.velocity_rad_s
    with pytest.raises(ReturnError, match=r"unknown field `extra`.*declared NeckLimits"):
        check_return(limits, good | {"extra": 1})
    with pytest.raises(ReturnError, match=r"Expected `float`, got `str` - at `\$.velocity_rad_s`"):
        check_return(limits, good | {"velocity_rad_s": "fast"})
    behaviour = ALL_COMPONENTS["attention_behaviour"].service("behaviour")
    switch = {"t_ns": 5, "from": None, "to": "follow", "phase": "", "reason": "start"}
    reply = {"behaviour": "follow", "reason": "", "phase": "", "target": "", "policy": "latest", "switches": [switch]}
    assert check_return(behaviour, reply).switches[0].from_ is None


# --- the runtime, on a toy component ------------------------------------------------------------

TOY = Component(
    name="contract_toy",
    doc="services that keep and break their declarations",
    services=(
        Service("good", "function", returns=r.HeadMode),
        Service("bad", "function", returns=r.HeadMode),
        Service("raises", "function", returns=r.HeadMode, throws=(Throw("unavailable", "never today"),)),
        Service("wait", "activity", returns=r.FollowLatency),
        Service("bad_result", "activity", returns=r.FollowLatency),
        Service("halt", "function", returns=r.HeadMode, interrupts=("wait",)),
        attribute("gain", Float(gt=0)),
    ),
)


class Toy(ComponentShell):
    declaration = TOY
    gain = 1.0

    def srv_good(self):
        return {"mode": "hold", "goal_deg": [1.0, 2.0]}

    def srv_bad(self):
        return {"mode": "hold", "goal_rad": [0.1]}

    def srv_raises(self):
        raise ServiceError("no such thing")  # kind invalid: not declared

    def act_wait(self, activity):
        activity.interrupted.wait(10.0)
        time.sleep(0.2)  # the halt waits for this
        return {"count": 0, "median_ms": None, "p95_ms": None}

    def act_bad_result(self, activity):
        return {"count": "three"}

    def srv_halt(self):
        return {"mode": "hold"}

    def srv_gain(self, value: float | None) -> float:
        if value is not None:
            self.gain = value
        return self.gain


@pytest.fixture
def toy():
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = zenoh.open(router_config(endpoint))
    me = zenoh.open(client_config(endpoint))
    shell = Toy(
        argparse.Namespace(),
        zenoh.open(client_config(endpoint)),
        None,
        Clock.from_env(),
        rr.RecordingStream("contract_toy", default_enabled=False),
    )
    thread = threading.Thread(target=shell.serve, daemon=True)
    thread.start()

    def call(service: str, **args: Any) -> tuple[str, Any]:
        key = keys.service_key(TOY.name, service)
        for reply in me.get(key, payload=json.dumps(args).encode(), timeout=5.0):
            if reply.ok is not None:
                return "ok", json.loads(reply.ok.payload.to_bytes())["result"]
            return "err", json.loads(reply.err.payload.to_bytes())
        raise AssertionError(f"no reply from {service}")

    assert wait_until(lambda: _gain_answers(call), 10.0), "the toy does not answer"
    yield shell, call
    shell.stopping.set()
    thread.join(5.0)
    shell.session.close()
    me.close()
    router.close()


def _gain_answers(call) -> bool:
    try:
        return call("gain")[0] == "ok"
    except AssertionError:
        return False


@pytest.mark.system
def test_replies_keep_the_handlers_json_and_a_wrong_shape_is_a_failed_call(toy, caplog):
    shell, call = toy
    assert call("good") == ("ok", {"mode": "hold", "goal_deg": [1.0, 2.0]})
    assert call("halt") == ("ok", {"mode": "hold"})  # an absent optional key stays absent
    assert call("gain", value=2) == ("ok", 2)
    with caplog.at_level(logging.ERROR, logger=TOY.name):
        kind, err = call("bad")
    assert kind == "err" and err["error"] == "failed"
    assert "contract_toy bad: contract: bad returned" in err["message"]
    assert "unknown field `goal_rad`" in err["message"] and "declared HeadMode" in err["message"]
    assert any("contract: contract_toy bad returned" in rec.getMessage() for rec in caplog.records)


@pytest.mark.system
def test_an_undeclared_throw_reaches_the_caller_and_is_logged(toy, caplog):
    shell, call = toy
    with caplog.at_level(logging.ERROR, logger=TOY.name):
        kind, err = call("raises")
    assert (kind, err["error"], err["message"]) == ("err", "invalid", "no such thing")
    said = [rec.getMessage() for rec in caplog.records]
    assert any("raised invalid (no such thing), not a declared throw (unavailable)" in m for m in said), said


@pytest.mark.system
def test_a_function_ends_the_activities_it_interrupts_before_its_handler(toy):
    shell, call = toy
    _, started = call("wait")
    assert msgspec.convert(started, r.ActivityStarted).activity == "wait"
    t0 = time.monotonic()
    assert call("halt") == ("ok", {"mode": "hold"})
    assert time.monotonic() - t0 >= 0.2  # it waited for the activity to end
    _, st = call("activity_status", activity_id=started["activity_id"])
    assert st["status"] == "interrupted" and st["result"]["count"] == 0


@pytest.mark.system
def test_an_activity_result_of_the_wrong_shape_fails_the_activity(toy):
    shell, call = toy
    _, started = call("bad_result")
    assert wait_until(
        lambda: call("activity_status", activity_id=started["activity_id"])[1]["status"] != "running", 5.0
    )
    _, st = call("activity_status", activity_id=started["activity_id"])
    assert st["status"] == "failed"
    assert st["error"].startswith("failed: contract_toy bad_result: contract: bad_result returned")
    assert "Expected `int`, got `str` - at `$.count`" in st["error"]


# --- every component, launched ------------------------------------------------------------------

#: The calls that read or change nothing lasting, with their arguments (faults, start and kill left out).
READS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("sim", "scenario", {}),
    ("mocap_client", "source", {}),
    ("mocap_client", "filter_cutoff_hz", {}),
    ("viman", "detector", {}),
    ("viman", "objects", {}),
    ("geo", "mu", {}),
    ("geo", "cone_deg", {}),
    ("geo", "dwell_s", {}),
    ("geo", "fixed_obstacles", {}),
    ("geo", "what_does_agent_see", {"agent": "alice"}),
    ("geo", "visible_to", {"person": "alice", "object": "cup", "suggest": True}),
    ("attention_behaviour", "follow", {}),
    ("attention_behaviour", "behaviour", {}),
    ("head_ctrl", "follow_latency", {}),
    ("head_ctrl", "limits", {}),
    ("head_ctrl", "stop", {}),
    ("head_ctrl", "follow", {}),
    ("ros2", "ros2", {}),
)


@pytest.mark.system
def test_every_component_answers_with_its_declared_record(tmp_path):
    """A launched face_to_face session: each service's reply converts to its declared type, and no
    component logs a contract error (the runtime checks each reply before it sends it)."""
    from shared_attention.runtime.client import Client
    from shared_attention.runtime.launcher import Launch

    names = list(ALL_COMPONENTS)
    lc = Launch(names, tmp_path, record_rrd=False, quiet=True, extra_args={"ros2": []})
    try:
        lc.start(timeout_s=90)
        client = Client(lc.router)
        try:
            assert wait_until(lambda: _answers(client, "geo", "what_does_agent_see", {"agent": "alice"}), 30.0)
            # GEO answers for an object once ViMan has seen it
            cup = {"person": "alice", "object": "cup", "suggest": True}
            assert wait_until(lambda: _answers(client, "geo", "visible_to", cup), 30.0), "GEO never saw the cup"
            for component, service, args in READS:
                decl = ALL_COMPONENTS[component].service(service)
                result = client.call(component, service, args, timeout_s=15.0)
                check_return(decl, result)
            started = client.call("head_ctrl", "look_at", {"point": [0.8, 0.0, 0.8]})
            st = client.wait_activity("head_ctrl", started["activity_id"], 15.0)
            assert st["status"] in ("done", "interrupted"), st
            check_return(HEAD_CTRL.service("look_at"), st["result"])
            client.call("head_ctrl", "follow")
        finally:
            client.close()
    finally:
        lc.stop()
    for name in names:
        log = (tmp_path / "logs" / f"{name}.log").read_text()
        assert "contract:" not in log and "Traceback" not in log, log[-3000:]


def _answers(client, component: str, service: str, args: dict[str, Any]) -> bool:
    try:
        client.call(component, service, args)
        return True
    except Exception:
        return False
