"""The simulated person's responds_to_gaze without Zenoh: a referential gaze (eye contact, then an
object) is detected once, answered with the drawn latency when the object is visible, and the
player's plan then holds the object; the request entries of a timeline parse with clear errors."""

from __future__ import annotations

import numpy as np
import pytest
from shared_attention.scene.yamlread import ScenarioError
from shared_attention.sim.gaze_response import GazeResponder, visible_if_looked_at
from shared_attention.sim.player import WorldPlayer
from shared_attention.sim.truth import TruthOracle
from shared_attention.sim.world import RespondsToGaze, load_scenario, parse_scenario

EYES = np.array([1.6, 0.0, 1.2])
CUP = np.array([0.8, -0.3, 0.8])
ROBOT = np.array([-0.2, 0.0, 1.4])


def _axis(p):
    d = p - ROBOT
    return d / np.linalg.norm(d)


def test_referential_gaze_is_detected_once_with_the_latency():
    r = GazeResponder(RespondsToGaze(1.0, (0.4, 1.2), 3.0), seed=1)
    objs = {"cup": CUP}
    assert r.update(0.0, ROBOT, _axis(CUP), EYES, objs, lambda n: True) is None  # no eye contact before
    assert r.update(0.5, ROBOT, _axis(CUP), EYES, objs, lambda n: True) is None
    assert r.update(1.0, ROBOT, _axis(EYES), EYES, objs, lambda n: True) is None  # eye contact
    assert r.update(1.8, ROBOT, _axis(CUP), EYES, objs, lambda n: True) is None  # settling on the cup
    got = r.update(2.0, ROBOT, _axis(CUP), EYES, objs, lambda n: True)
    assert got is not None and got.target == "cup" and 2.4 <= got.start_s <= 3.2
    assert r.update(2.1, ROBOT, _axis(CUP), EYES, objs, lambda n: True) is None  # answered once


def test_not_visible_or_not_responding_keeps_the_script_or_looks_back():
    for prob, visible, otherwise, target in ((1.0, False, "script", ""), (0.0, True, "robot", "robot")):
        r = GazeResponder(RespondsToGaze(prob, (0.4, 1.2), 3.0, otherwise), seed=2)
        r.update(1.0, ROBOT, _axis(EYES), EYES, {"cup": CUP}, lambda n, v=visible: v)
        r.update(1.5, ROBOT, _axis(CUP), EYES, {"cup": CUP}, lambda n, v=visible: v)
        got = r.update(1.7, ROBOT, _axis(CUP), EYES, {"cup": CUP}, lambda n, v=visible: v)
        assert got is not None and got.target == target and got.visible == visible


def test_player_respond_holds_the_object_then_resumes():
    s = load_scenario("direct_visible")
    p = WorldPlayer(s.knowledge, s.world)
    assert p.state(7.0).looking_at == "robot"
    p.respond(6.0, "cup", 3.0, 1001)
    assert p.state(7.5).looking_at == "cup" and not p.state(7.5).shifting
    assert p.state(13.0).looking_at == "robot"


def test_truth_visibility_if_looked_at():
    s = load_scenario("direct_hidden")
    p = WorldPlayer(s.knowledge, s.world)
    st = p.state(5.0)
    oracle = TruthOracle(s.knowledge, 0.5)
    person = s.knowledge.person("alice")
    assert not visible_if_looked_at(oracle, person, st, "cup")  # behind the toolbox
    assert visible_if_looked_at(oracle, person, st, "small_box")


def test_request_entries_parse_and_bad_ones_say_where():
    s = load_scenario("direct_hidden")
    (r,) = s.world.requests
    assert (r.kind, r.person, r.object, r.expect, r.hidden_by) == (
        "direct_attention",
        "alice",
        "cup",
        "not_visible",
        "toolbox",
    )
    text = open(s.file).read()
    bad = text.replace("object: cup, timeout_s: 4.0", "object: mug, timeout_s: 4.0")
    with pytest.raises(ScenarioError, match="mug"):
        parse_scenario(bad, "x.yaml")
    bad = text.replace("expect: not_visible", "expect: maybe")
    with pytest.raises(ScenarioError, match="maybe"):
        parse_scenario(bad, "x.yaml")
