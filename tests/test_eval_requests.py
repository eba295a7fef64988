"""The evaluation's robot requests without Zenoh: verdicts against expect, the truth's check of a
suggested spot, the request tallies, and random scenes that carry a request."""

from __future__ import annotations

from shared_attention.evaluation.requests import suggestion_seen, verdict
from shared_attention.evaluation.run import format_requests, judge
from shared_attention.sim.random_scene import random_scenario
from shared_attention.sim.scenario_spec import parse_random, scenario_name
from shared_attention.sim.world import load_scenario, parse_scenario


def test_verdict_against_expect_and_hidden_by():
    (r,) = load_scenario("direct_hidden").world.requests
    assert verdict(r, {"outcome": "not_visible", "hidden_by": "toolbox"}) == (True, "")
    ok, why = verdict(r, {"outcome": "not_visible", "hidden_by": "laptop"})
    assert not ok and "hidden_by laptop" in why
    ok, why = verdict(r, {"outcome": "timeout", "reason": "no attention"})
    assert not ok and "timeout != expected not_visible" in why
    assert verdict(r, {"error": "unavailable: no reply"}) == (False, "unavailable: no reply")


def test_the_truth_checks_a_suggested_spot():
    sc = load_scenario("direct_hidden")
    (r,) = sc.world.requests
    assert suggestion_seen(sc, r, [0.56, 0.02, 0.775]) is False  # where it is: behind the toolbox
    assert suggestion_seen(sc, r, [0.50, -0.25, 0.775]) is True  # beside it
    assert suggestion_seen(sc, r, None) is None


def test_requests_fail_the_run_and_are_tallied():
    rows = [
        {
            "scenario": "direct_visible",
            "phases": 2,
            "phase_accuracy": 1.0,
            "frame_agreement": 1.0,
            "expect_agreement": 1.0,
            "spurious_events": 0,
            "latency_median_ms": 10,
            "latency_p95_ms": 20,
            "reaction_p95_s": 0.5,
            "reactions": 1,
            "reactions_due": 1,
            "requests": [
                {
                    "request": "direct_attention person=alice object=cup",
                    "at_s": 5,
                    "outcome": "timeout",
                    "reason": "no attention",
                    "expect": "succeeded",
                    "ok": False,
                    "why": "outcome timeout",
                    "time_to_joint_attention_s": None,
                }
            ],
        }
    ]
    judge(rows)
    assert not rows[0]["passed"] and any("request direct_attention" in f for f in rows[0]["failures"])
    text = format_requests(rows)
    assert "visible: 0/1 succeeded" in text and "FAIL" in text


def test_random_scene_with_a_request():
    assert parse_random("random+requests:3:4") == (3, 4) and scenario_name("random+requests:3") == "random-3-4-requests"
    plain, sc = parse_scenario(random_scenario(1, 4)), parse_scenario(random_scenario(1, 4, requests=True))
    assert plain.world.T_world_objects.keys() == sc.world.T_world_objects.keys()  # the same scene
    assert all((plain.world.T_world_objects[n] == T).all() for n, T in sc.world.T_world_objects.items())
    assert plain.world.gazes == sc.world.gazes
    (r,) = sc.world.requests
    assert sc.world.responds_to_gaze is not None and r.expect in ("succeeded", "not_visible")
    assert r.at_s > max(g.at_s + g.hold_s for g in sc.world.gazes) and sc.world.duration_s > r.at_s + r.timeout_s
